"""Transports: move bytes to and from a device, nothing more.

`UdpTransport` is a bound UDP socket with one remote peer (the RT system);
`SerialTransport` a pyserial port (the laser controller), opened with
``serial.serial_for_url`` so pyserial's URL handlers (``loop://``,
``socket://``, ``rfc2217://``) work too.
"""

from __future__ import annotations

import contextlib
import ipaddress
import os
import re
import select
import socket
import termios
from typing import cast

import serial

from ..errors import DeviceError
from .faults import ConnectionLost


def is_loopback_host(host: str) -> bool:
    """True for a host on this machine: ``localhost`` or a loopback address.

    The one rule for "the peer is an emulator on this machine", under which
    a motion loop may run cycles shorter than the RT system's 10 ms. A name
    other than ``localhost`` is not resolved (no DNS in the way) and counts
    as remote.
    """
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def local_address_for(host: str, port: int) -> str:
    """The address of this machine's interface that reaches `host` (an IPv4 address).

    The loopback address for a host on loopback; otherwise the address the
    routing table picks, found by connecting a UDP socket (which sends
    nothing) and reading its name.

    Raises
    ------
    DeviceError
        No route to `host`.
    """
    if is_loopback_host(host):
        return "127.0.0.1"
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        try:
            probe.connect((host, port))
        except OSError as exc:
            raise DeviceError(f"udp://{host}:{port}: no route to the host: {exc.strerror or exc}") from None
        return str(probe.getsockname()[0])


class UdpTransport:
    """A UDP socket bound to a local port, exchanging datagrams with one peer.

    Parameters
    ----------
    host : str
        The peer's host name or address.
    port : int
        The peer's port.
    local_port : int
        Port to receive on; 0 picks a free one.
    local_host : str, optional
        Address to bind; by default that of the interface that reaches the
        peer (`local_address_for`), so the PC listens on no other network;
        "" for every interface.
    """

    def __init__(self, host: str, port: int, local_port: int = 0, local_host: str | None = None) -> None:
        try:
            infos = socket.getaddrinfo(host, port, socket.AF_INET, socket.SOCK_DGRAM)
        except OSError as exc:
            raise DeviceError(f"udp://{host}:{port}: cannot resolve {host!r}: {exc}") from None
        # An AF_INET address: (host, port).
        self.remote = cast("tuple[str, int]", infos[0][4])
        if local_host is None:
            local_host = local_address_for(*self.remote)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind((local_host, local_port))
        except OSError as exc:
            self.sock.close()
            raise DeviceError(f"udp: cannot listen on local port {local_port}: {exc.strerror or exc}") from None
        self.sock.setblocking(False)

    @property
    def local_port(self) -> int:
        """The port this socket receives on."""
        return self.sock.getsockname()[1]

    @property
    def local_host(self) -> str:
        """The address this socket is bound to ("0.0.0.0" for every interface)."""
        return str(self.sock.getsockname()[0])

    @property
    def is_loopback(self) -> bool:
        """The peer's resolved address is on this machine (`is_loopback_host`)."""
        return is_loopback_host(self.remote[0])

    def send(self, data: bytes) -> None:
        try:
            self.sock.sendto(data, self.remote)
        except OSError as exc:
            # A refused port (ICMP) or a downed interface: the RT system is gone.
            raise DeviceError(f"udp://{self.remote[0]}:{self.remote[1]}: cannot send: {exc.strerror or exc}") from None

    def receive(self, timeout: float) -> bytes | None:
        """One datagram from the peer, or None when none arrives within `timeout` s."""
        while True:
            try:
                data, sender = self.sock.recvfrom(4096)
            except BlockingIOError:
                if timeout <= 0 or not select.select([self.sock], [], [], timeout)[0]:
                    return None
                timeout = 0
                continue
            except ConnectionRefusedError:
                continue
            if sender[0] == self.remote[0]:
                return data

    def close(self) -> None:
        self.sock.close()


#: What a serial port raises when its device is gone (a pty closed: EIO; a USB adapter unplugged):
#: pyserial's own errors, the OS's, and termios's (``tcflush`` of a closed pty).
_PORT_ERRORS: tuple[type[Exception], ...] = (serial.SerialException, OSError, termios.error)


class SerialTransport:
    """A serial port, 8N1 by default.

    Every failure of the port once open (the device gone, a pty closed) is
    `ConnectionLost`, naming the port.

    Parameters
    ----------
    url : str
        A device path (``/dev/ttyUSB0``, ``COM3``) or a pyserial URL.
    baudrate : int
    timeout : float
        Read timeout, s.
    """

    def __init__(self, url: str, baudrate: int = 115200, timeout: float = 0.1, bytesize: int = 8, parity: str = "N",
                 stopbits: int = 1) -> None:
        self.url = url
        self.timeout = timeout
        try:
            self.port = serial.serial_for_url(url, baudrate=baudrate, bytesize=bytesize, parity=parity,
                                              stopbits=stopbits, timeout=timeout, write_timeout=timeout)
        except (serial.SerialException, ValueError) as exc:
            raise DeviceError(f"{url}: cannot open serial port: {exc}") from None

    def _lost(self, exc: Exception) -> ConnectionLost:
        # The OS's reason when there is one (pyserial puts it in its message as "[Errno 5] ...").
        code = getattr(exc, "errno", None)
        if isinstance(exc, termios.error) and exc.args:
            code = exc.args[0]
        found = re.search(r"\[Errno (\d+)\]", str(exc))
        if code is None and found:
            code = int(found.group(1))
        reason = os.strerror(code) if isinstance(code, int) else "device disconnected"
        return ConnectionLost(f"{self.url}: connection lost ({reason})")

    def write(self, data: bytes) -> bool:
        """Send `data`; False when the port would not take it within the timeout (a stalled device)."""
        try:
            self.port.write(data)
        except serial.SerialTimeoutException:
            return False
        except _PORT_ERRORS as exc:
            raise self._lost(exc) from None
        return True

    def read_until(self, terminator: bytes, size: int) -> bytes:
        """Bytes up to and including `terminator`, at most `size`; fewer on timeout."""
        try:
            return self.port.read_until(terminator, size)
        except _PORT_ERRORS as exc:
            raise self._lost(exc) from None

    def drain(self, quiet: float) -> bytes:
        """Every byte that arrives until none has for `quiet` s; what was read."""
        got = b""
        try:
            self.port.timeout = quiet
            while chunk := self.port.read(4096):
                got += chunk
            self.port.timeout = self.timeout
        except _PORT_ERRORS as exc:
            raise self._lost(exc) from None
        return got

    def discard_input(self) -> None:
        try:
            self.port.reset_input_buffer()
        except _PORT_ERRORS as exc:
            raise self._lost(exc) from None

    def close(self) -> None:
        # A port whose device is gone may fail to close too: it is closed all the same.
        with contextlib.suppress(*_PORT_ERRORS):
            self.port.close()
