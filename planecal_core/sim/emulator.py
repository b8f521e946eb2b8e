"""Emulators: a `SimCell` served over the real transports.

`RtEmulator` answers the RT system's UDP protocol on loopback; `LaserEmulator`
answers the ZS serial protocol on a pseudo-terminal whose slave path the real
`ZsLaser` driver opens as a serial port. One process may run both on one
cell (``planecal emulate rt laser``).
"""

from __future__ import annotations

import os
import select
import socket
import threading
import tty
from typing import TYPE_CHECKING

from ..hal import rt_protocol, zs_protocol
from ..hal.faults import ProtocolError
from ..hal.specs import SerialSpec, UdpSpec

if TYPE_CHECKING:
    from .cell import SimCell


class RtEmulator:
    """The RT system on a UDP port.

    Each valid 48-byte command is one servo cycle of the cell; the answer goes
    to the sender's address, or to ``(sender host, reply_port)`` when given
    (the real RT system answers to the PC's fixed port 5556).

    Parameters
    ----------
    cell : SimCell
    host : str
    port : int
        0 picks a free port (see `port`).
    reply_port : int, optional
    """

    def __init__(self, cell: SimCell, host: str = "127.0.0.1", port: int = 0, reply_port: int | None = None) -> None:
        self.cell = cell
        self.reply_port = reply_port
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((host, port))
        self.malformed = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, name="rt-emulator", daemon=True)

    @property
    def address(self) -> tuple[str, int]:
        return self.sock.getsockname()

    @property
    def port(self) -> int:
        return self.address[1]

    @property
    def spec(self) -> UdpSpec:
        """Where the RT system's driver finds it (the PC's default local port)."""
        host, port = self.address
        return UdpSpec(host, port)

    def start(self) -> RtEmulator:
        self._thread.start()
        return self

    def _serve(self) -> None:
        while not self._stop.is_set():
            if not select.select([self.sock], [], [], 0.05)[0]:
                continue
            try:
                data, sender = self.sock.recvfrom(4096)
            except OSError:
                continue
            try:
                delta = rt_protocol.decode_command(data)
            except ProtocolError:
                self.malformed += 1
                continue
            answer = self.cell.command(delta)
            if answer is None:
                continue
            target = sender if self.reply_port is None else (sender[0], self.reply_port)
            try:
                self.sock.sendto(rt_protocol.encode_status(*answer), target)
            except OSError:
                pass

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join()
        self.sock.close()


class LaserEmulator:
    """The Omron ZS controller on a pseudo-terminal.

    Answers every ``M\\r`` with the cell's laser reading; stays silent while
    the cell's `laser_silent` is set.
    """

    def __init__(self, cell: SimCell) -> None:
        self.cell = cell
        self.master, self._slave = os.openpty()
        # Raw mode: no echo and no CR-to-NL translation before pyserial sets its own.
        tty.setraw(self._slave)
        self.path = os.ttyname(self._slave)
        self.requests = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, name="laser-emulator", daemon=True)

    @property
    def spec(self) -> SerialSpec:
        """Where the ZS driver finds it (115200 baud, as the real controller)."""
        return SerialSpec(self.path)

    def start(self) -> LaserEmulator:
        self._thread.start()
        return self

    def _serve(self) -> None:
        pending = b""
        while not self._stop.is_set():
            if not select.select([self.master], [], [], 0.05)[0]:
                continue
            try:
                pending += os.read(self.master, 1024)
            except OSError:
                continue
            *requests, pending = pending.split(zs_protocol.TERMINATOR)
            for request in requests:
                if request.strip() != zs_protocol.REQUEST.rstrip(zs_protocol.TERMINATOR):
                    continue
                self.requests += 1
                if self.cell.laser_silent:
                    continue
                os.write(self.master, zs_protocol.encode_reading(self.cell.laser_reading()))

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join()
        os.close(self.master)
        os.close(self._slave)
