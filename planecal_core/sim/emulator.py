"""Emulators: a `SimCell` served over the real transports.

`RtEmulator` answers the RT system's UDP protocol on loopback; `LaserEmulator`
answers the ZS serial protocol on a pseudo-terminal whose slave path the real
`ZsLaser` driver opens as a serial port. One process may run both on one
cell (``planecal emulate rt laser``).
"""

from __future__ import annotations

import math
import os
import select
import socket
import threading
import time
import tty
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from ..errors import InputError
from ..hal import rt_protocol, zs_protocol
from ..hal.faults import ProtocolError
from ..hal.specs import SerialSpec, UdpSpec

if TYPE_CHECKING:
    from .cell import SimCell

#: s without a command after which the next zero delta starts a new session: fifty of the PC's
#: 10 ms cycles, more than any session pauses; and a session that paused that long at a zero
#: delta has its robot at rest on the reference, which the new one keeps (within a count).
SESSION_GAP = 0.5


class RtEmulator:
    """The RT system on a UDP port.

    Each valid 48-byte command is one servo cycle of the cell; the answer goes
    to the sender's address, or to ``(sender host, reply_port)`` when given
    (the real RT system answers to the PC's fixed port 5556).

    It serves one session after another, as the RT system serves one run of
    the PC's application after another: a zero delta from a new sender, or
    after `session_gap` s without a command, starts a new session
    (`SimCell.start_session`: the reference is where the last session left
    the robot). A PC's session always begins with a zero delta; one that
    merely paused mid-path goes on with the delta it held, and stays in its
    session.

    Parameters
    ----------
    cell : SimCell
    host : str
    port : int
        0 picks a free port (see `port`).
    reply_port : int, optional
        1 to 65535.
    session_gap : float
        s of silence that end a session.
    clock : callable () -> float
        Monotonic time, s (tests pass their own).

    Attributes
    ----------
    sessions : int
        Sessions served so far.

    Raises
    ------
    InputError
        A port out of range (before a thread could die of it at the first datagram).
    """

    def __init__(self, cell: SimCell, host: str = "127.0.0.1", port: int = 0, reply_port: int | None = None,
                 session_gap: float = SESSION_GAP, clock: Callable[[], float] = time.monotonic) -> None:
        if not 0 <= port <= 65535:
            raise InputError(f"rt port: expected 0 (any free one) to 65535, got {port}")
        if reply_port is not None and not 0 < reply_port <= 65535:
            raise InputError(f"reply port: expected 1 to 65535, got {reply_port}")
        self.cell = cell
        self.reply_port = reply_port
        self.session_gap = session_gap
        self.clock = clock
        self.sessions = 0
        self._peer: tuple[str, int] | None = None
        self._last_command = -math.inf
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        # The largest buffer the system grants: an emulator held up by the rest of its process must not
        # drop commands the real RT system would have received (a dropped one reads as a bit-jump).
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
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
            self._session(sender, delta)
            answer = self.cell.command(delta)
            if answer is None:
                continue
            target = sender if self.reply_port is None else (sender[0], self.reply_port)
            try:
                self.sock.sendto(rt_protocol.encode_status(*answer), target)
            except OSError:
                pass

    def _session(self, sender: tuple[str, int], delta: NDArray[np.int64]) -> None:
        """Start a new session when this command opens one."""
        now = self.clock()
        new = sender != self._peer or now - self._last_command > self.session_gap
        self._last_command = now
        if new and not np.any(delta):
            self._peer = sender
            self.sessions += 1
            self.cell.start_session()

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join()
        self.sock.close()


class LaserEmulator:
    """The Omron ZS controller on a pseudo-terminal.

    Answers every ``M\\r`` with the cell's laser reading; stays silent while
    the cell's `laser_silent` is set; `unplug` ends its side of the pty.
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
                self.answer()

    def answer(self) -> None:
        """Answer one measurement request: the cell's reading, or nothing while it is `laser_silent`.

        Tests of the driver's error paths answer otherwise (late, partial or garbled frames).
        """
        if not self.cell.laser_silent:
            os.write(self.master, zs_protocol.encode_reading(self.cell.laser_reading()))

    def unplug(self) -> None:
        """Fault injection: end the controller's side of the pty, so the driver's port fails (EIO) as an
        unplugged adapter's does. Safe to call twice."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join()
        if self.master >= 0:
            os.close(self.master)
            self.master = -1

    def close(self) -> None:
        self.unplug()
        if self._slave >= 0:
            os.close(self._slave)
            self._slave = -1
