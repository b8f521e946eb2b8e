"""The real devices: the RT system over UDP and the Omron ZS over a serial port.

Both follow the device interface that the simulated devices also follow:

* robot: ``send(delta)`` one command message; ``receive(timeout)`` the next
  `RobotStatus` or None; ``close()``;
* laser: ``read()`` one distance in mm or None for out of range, raising
  `LaserSilent` when the controller does not answer; ``close()``.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

import numpy as np

from . import rt_protocol, zs_protocol
from .faults import LaserSilent, ProtocolError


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

    reference: np.ndarray
    current: np.ndarray
    time: float


class RtRobot:
    """The RT system of seed appendix C over a `UdpTransport`."""

    def __init__(self, transport):
        self.transport = transport
        self.name = f"udp://{transport.remote[0]}:{transport.remote[1]}"

    @property
    def is_loopback(self):
        return self.transport.is_loopback

    def send(self, delta):
        self.transport.send(rt_protocol.encode_command(delta))

    def receive(self, timeout):
        data = self.transport.receive(timeout)
        if data is None:
            return None
        reference, current = rt_protocol.decode_status(data)
        return RobotStatus(reference, current, time.monotonic())

    def close(self):
        self.transport.close()


class ZsLaser:
    """The Omron ZS controller of seed 7.1.3 over a `SerialTransport`.

    Parameters
    ----------
    transport : SerialTransport
        Its read timeout is how long a silent controller is waited for.
    """

    def __init__(self, transport):
        self.transport = transport
        self.name = transport.url
        self._lock = threading.Lock()

    def read(self):
        """One measurement, mm, or None when out of range.

        Raises
        ------
        LaserSilent
            No complete answer within the port's timeout.
        ProtocolError
            An answer that is not a ZS measurement.
        """
        with self._lock:
            self.transport.discard_input()
            self.transport.write(zs_protocol.encode_request())
            frame = self.transport.read_until(zs_protocol.TERMINATOR, zs_protocol.REPLY_SIZE)
        if not frame:
            raise LaserSilent(f"laser {self.name}: no answer to a measurement request")
        if not frame.endswith(zs_protocol.TERMINATOR):
            raise ProtocolError(f"laser {self.name}: incomplete answer {frame!r}")
        return zs_protocol.decode_reading(frame)

    def close(self):
        self.transport.close()
