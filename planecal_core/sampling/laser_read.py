"""The stable laser read of seed 7.1.3.

Readings at 100 Hz go into a 100-reading circular buffer (out-of-range
readings are not stored); the read is accepted when the buffer is full and
its spread is under 0.005 mm, and is a bad read after 400 out-of-range
readings in a row. The spread is the buffer's standard deviation: with the
ZS's noise of about 2 um, the range (max - min) of 100 readings is about
five standard deviations and would never fall under 5 um at rest. The
accepted distance is the buffer's mean.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from ..hal.motion import CYCLE

#: Readings after which a read that never settles is given up as bad.
MAX_READS = 6000


class ReadReason(StrEnum):
    """How a stable read ended."""

    STABLE = "stable"
    OUT_OF_RANGE = "out of range"
    UNSETTLED = "unsettled"
    STOPPED = "stopped"


@dataclass(frozen=True)
class LaserRead:
    """The outcome of one stable read.

    Attributes
    ----------
    distance_mm : float or None
        The buffer's mean; None for a bad read.
    reads : int
        Readings taken.
    spread_mm : float or None
        Standard deviation of the accepted buffer.
    reason : ReadReason
    """

    distance_mm: float | None
    reads: int
    spread_mm: float | None
    reason: ReadReason

    @property
    def bad(self) -> bool:
        """No distance: the read is written as ``Dm = 0``."""
        return self.distance_mm is None


def stable_read(read: Callable[[], float | None], period: float = CYCLE, buffer_size: int = 100,
                spread_mm: float = 0.005, max_out_of_range: int = 400, max_reads: int = MAX_READS,
                should_stop: Callable[[], bool] | None = None,
                on_reading: Callable[[float | None], None] | None = None) -> LaserRead:
    """Read the laser until the reading is stable (seed 7.1.3, figure 48).

    Parameters
    ----------
    read : callable () -> float or None
        One laser reading, mm; may raise DeviceError.
    period : float
        s between readings (0 reads back to back, for runs without timing).
    buffer_size, spread_mm, max_out_of_range, max_reads
        The acceptance rule.
    should_stop : callable () -> bool, optional
        Checked before every reading; True ends the read as `ReadReason.STOPPED`.
    on_reading : callable (float or None), optional
        Called with every reading.

    Returns
    -------
    LaserRead
    """
    buffer: deque[float] = deque(maxlen=buffer_size)
    out_of_range = 0
    deadline = time.monotonic()
    for n in range(1, max_reads + 1):
        if should_stop is not None and should_stop():
            return LaserRead(None, n - 1, None, ReadReason.STOPPED)
        value = read()
        if on_reading is not None:
            on_reading(value)
        if value is None:
            out_of_range += 1
            if out_of_range >= max_out_of_range:
                return LaserRead(None, n, None, ReadReason.OUT_OF_RANGE)
        else:
            out_of_range = 0
            buffer.append(value)
            if len(buffer) == buffer_size:
                spread = float(np.std(buffer))
                if spread < spread_mm:
                    return LaserRead(float(np.mean(buffer)), n, spread, ReadReason.STABLE)
        if period > 0:
            deadline += period
            pause = deadline - time.monotonic()
            if pause > 0:
                time.sleep(pause)
            else:
                deadline = time.monotonic()
    return LaserRead(None, max_reads, None, ReadReason.UNSETTLED)
