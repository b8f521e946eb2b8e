"""The real devices: the RT system over UDP and the Omron ZS over a serial port.

Both follow the device interface (`Robot`, `Laser`) that the simulated
devices also follow:

* robot: ``send(delta)`` one command message; ``receive(timeout)`` the next
  `RobotStatus` or None; ``close()``;
* laser: ``read()`` one distance in mm or None for out of range, raising
  `LaserSilent` when the controller does not answer; ``close()``.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from ..errors import DeviceError
from . import rt_protocol, zs_protocol
from .faults import ConnectionLost, LaserSilent, ProtocolError
from .specs import SerialSpec, UdpSpec
from .transports import SerialTransport, UdpTransport

#: Requests a lost or garbled laser answer is asked again.
RETRIES = 3
#: The longest run of bytes read as one laser answer: a longer one is garbage before a terminator.
MAX_FRAME = 64


@dataclass(frozen=True)
class RobotStatus:
    """One answer of the RT system.

    Attributes
    ----------
    reference : ndarray, shape (6,), int64
        FD11 reference counts (the position when the session started).
    current : ndarray, shape (6,), int64
        Current encoder counts.
    time : float
        ``time.monotonic()`` when it arrived, s.
    """

    reference: NDArray[np.int64]
    current: NDArray[np.int64]
    time: float


class Robot(Protocol):
    """What the motion loop drives: the RT system, or a simulated robot.

    Attributes
    ----------
    name : str
        How messages name it.
    is_loopback : bool
        On this machine (an emulator or a simulation): cycles under 10 ms allowed.
    """

    name: str

    @property
    def is_loopback(self) -> bool: ...

    def send(self, delta: NDArray[np.int64]) -> None:
        """One command message: `delta`, shape (6,), counts added to the reference."""

    def receive(self, timeout: float) -> RobotStatus | None:
        """The next answer, or None when none comes within `timeout` s."""

    def close(self) -> None: ...


class Laser(Protocol):
    """What the sampling reads: the ZS controller, or a simulated laser."""

    name: str

    def read(self) -> float | None:
        """One distance, mm, or None when out of range; `LaserSilent` when it does not answer."""

    def close(self) -> None: ...


class RtRobot:
    """The RT system of seed appendix C over a `UdpTransport`."""

    def __init__(self, transport: UdpTransport) -> None:
        self.transport = transport
        self.name = f"udp://{transport.remote[0]}:{transport.remote[1]}"

    @classmethod
    def open(cls, spec: UdpSpec) -> RtRobot:
        """The RT system `spec` names, its socket bound to the spec's local port.

        Raises
        ------
        DeviceError
            The host cannot be resolved or the local port is taken.
        """
        return cls(UdpTransport(spec.host, spec.port, spec.local_port))

    @property
    def is_loopback(self) -> bool:
        return self.transport.is_loopback

    def send(self, delta: NDArray[np.int64]) -> None:
        self.transport.send(rt_protocol.encode_command(delta))

    def receive(self, timeout: float) -> RobotStatus | None:
        data = self.transport.receive(timeout)
        if data is None:
            return None
        reference, current = rt_protocol.decode_status(data)
        return RobotStatus(reference, current, time.monotonic())

    def close(self) -> None:
        self.transport.close()


class ZsLaser:
    """The Omron ZS controller of seed 7.1.3 over a `SerialTransport`.

    One lost or garbled answer does not end a run: the driver asks again, up
    to `retries` times, before it declares the laser silent (or garbled).
    Before asking again it resynchronises: it reads and drops whatever still
    comes until the line has been quiet for the port's timeout, so that a
    late answer to the earlier request (or the rest of a partial one) is
    never taken for the answer to the new one; an answer to a retry that is
    followed by more bytes is dropped too, for the same reason. A port that
    fails (the device gone) is `ConnectionLost` at once.

    Parameters
    ----------
    transport : SerialTransport
        Its read timeout is how long a silent controller is waited for.
    retries : int
        Requests after the first one that failed.

    Attributes
    ----------
    retried : int
        Requests asked again so far (lost or garbled answers), for tests and diagnostics.
    """

    def __init__(self, transport: SerialTransport, retries: int = RETRIES) -> None:
        self.transport = transport
        self.name = transport.url
        self.retries = retries
        self.retried = 0
        self._lock = threading.Lock()

    @classmethod
    def open(cls, spec: SerialSpec) -> ZsLaser:
        """The controller on the port `spec` names.

        Raises
        ------
        DeviceError
            The port cannot be opened.
        """
        return cls(SerialTransport(spec.device, spec.baud, spec.timeout))

    def read(self) -> float | None:
        """One measurement, mm, or None when out of range.

        Raises
        ------
        LaserSilent
            No complete answer to any of the ``1 + retries`` requests.
        ProtocolError
            Answers that are not ZS measurements, to every request.
        ConnectionLost
            The port failed: ``laser DEVICE: connection lost``.
        """
        with self._lock:
            try:
                return self._read()
            except ConnectionLost as exc:
                raise ConnectionLost(f"laser {exc}") from None

    def _read(self) -> float | None:
        transport = self.transport
        failure: DeviceError | None = None
        for attempt in range(1 + self.retries):
            if attempt:
                self.retried += 1
                transport.drain(transport.timeout)
            else:
                transport.discard_input()
            if not transport.write(zs_protocol.encode_request()):
                failure = LaserSilent(f"laser {self.name}: does not take a measurement request "
                                      f"({attempt + 1} tries)")
                continue
            frame = transport.read_until(zs_protocol.TERMINATOR, MAX_FRAME)
            if not frame:
                failure = LaserSilent(f"laser {self.name}: no answer to {attempt + 1} measurement requests")
                continue
            try:
                value = zs_protocol.decode_reading(frame)
            except ProtocolError:
                what = "incomplete" if not frame.endswith(zs_protocol.TERMINATOR) else "garbled"
                failure = ProtocolError(f"laser {self.name}: {what} answer {frame!r} to {attempt + 1} "
                                        "measurement requests")
                continue
            if attempt and transport.drain(transport.timeout):
                # More came after it: this answer may be the late one to an earlier request.
                failure = ProtocolError(f"laser {self.name}: answers out of step with the requests")
                continue
            return value
        assert failure is not None
        raise failure

    def close(self) -> None:
        self.transport.close()
