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
from dataclasses import dataclass

import numpy as np

from ..hal.motion import CYCLE

#: Readings after which a read that never settles is given up as bad.
MAX_READS = 6000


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
    reason : str
        ``"stable"``, ``"out of range"``, ``"unsettled"`` or ``"stopped"``.
    """

    distance_mm: float | None
    reads: int
    spread_mm: float | None
    reason: str

    @property
    def bad(self):
        return self.distance_mm is None


def stable_read(read, period=CYCLE, buffer_size=100, spread_mm=0.005, max_out_of_range=400, max_reads=MAX_READS,
                should_stop=None, on_reading=None):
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
        Checked before every reading; True ends the read as ``"stopped"``.
    on_reading : callable (float or None), optional
        Called with every reading.

    Returns
    -------
    LaserRead
    """
    buffer = deque(maxlen=buffer_size)
    out_of_range = 0
    deadline = time.monotonic()
    for n in range(1, max_reads + 1):
        if should_stop is not None and should_stop():
            return LaserRead(None, n - 1, None, "stopped")
        value = read()
        if on_reading is not None:
            on_reading(value)
        if value is None:
            out_of_range += 1
            if out_of_range >= max_out_of_range:
                return LaserRead(None, n, None, "out of range")
        else:
            out_of_range = 0
            buffer.append(value)
            if len(buffer) == buffer_size:
                spread = float(np.std(buffer))
                if spread < spread_mm:
                    return LaserRead(float(np.mean(buffer)), n, spread, "stable")
        if period > 0:
            deadline += period
            pause = deadline - time.monotonic()
            if pause > 0:
                time.sleep(pause)
            else:
                deadline = time.monotonic()
    return LaserRead(None, max_reads, None, "unsettled")
