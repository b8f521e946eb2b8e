"""In-process simulated devices with the interface of the real drivers.

`SimRobot` and `SimLaser` call a `SimCell` directly, so a run on ``--sim``
takes the same code path as one on the real cell except for the bytes.
"""

from __future__ import annotations

import time
from collections import deque

from ..hal.drivers import RobotStatus
from ..hal.faults import LaserSilent


class SimRobot:
    """The robot of a `SimCell`, as `RtRobot` behaves."""

    is_loopback = True

    def __init__(self, cell):
        self.cell = cell
        self.name = "simulated robot"
        self._answers = deque(maxlen=16)

    def send(self, delta):
        answer = self.cell.command(delta)
        if answer is not None:
            self._answers.append(RobotStatus(answer[0], answer[1], time.monotonic()))

    def receive(self, timeout):
        if self._answers:
            return self._answers.popleft()
        if timeout > 0:
            time.sleep(timeout)
        return None

    def close(self):
        self._answers.clear()


class SimLaser:
    """The laser of a `SimCell`, as `ZsLaser` behaves.

    Parameters
    ----------
    cell : SimCell
    timeout : float
        How long a silent laser keeps `read` waiting, s.
    """

    def __init__(self, cell, timeout=0.1):
        self.cell = cell
        self.timeout = timeout
        self.name = "simulated laser"

    def read(self):
        if self.cell.laser_silent:
            time.sleep(self.timeout)
            raise LaserSilent(f"laser {self.name}: no answer to a measurement request")
        return self.cell.laser_reading()

    def close(self):
        pass
