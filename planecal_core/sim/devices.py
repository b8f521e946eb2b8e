"""In-process simulated devices with the interface of the real drivers.

`SimRobot` and `SimLaser` call a `SimCell` directly, so a run on ``--sim``
takes the same code path as one on the real cell except for the bytes.
"""

from __future__ import annotations

import time
from collections import deque
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from ..hal.drivers import RobotStatus
from ..hal.faults import LaserSilent

if TYPE_CHECKING:
    from .cell import SimCell


class SimRobot:
    """The robot of a `SimCell`, as `RtRobot` behaves."""

    #: In this process: as near as an emulator on loopback.
    is_loopback = True

    def __init__(self, cell: SimCell) -> None:
        self.cell = cell
        self.name = "simulated robot"
        self._answers: deque[RobotStatus] = deque(maxlen=16)

    def send(self, delta: NDArray[np.int64]) -> None:
        answer = self.cell.command(delta)
        if answer is not None:
            self._answers.append(RobotStatus(answer[0], answer[1], time.monotonic()))

    def receive(self, timeout: float) -> RobotStatus | None:
        if self._answers:
            return self._answers.popleft()
        if timeout > 0:
            time.sleep(timeout)
        return None

    def close(self) -> None:
        self._answers.clear()


class SimLaser:
    """The laser of a `SimCell`, as `ZsLaser` behaves.

    Parameters
    ----------
    cell : SimCell
    timeout : float
        How long a silent laser keeps `read` waiting, s.
    """

    def __init__(self, cell: SimCell, timeout: float = 0.1) -> None:
        self.cell = cell
        self.timeout = timeout
        self.name = "simulated laser"

    def read(self) -> float | None:
        if self.cell.laser_silent:
            time.sleep(self.timeout)
            raise LaserSilent(f"laser {self.name}: no answer to a measurement request")
        return self.cell.laser_reading()

    def close(self) -> None:
        pass
