"""The step generator of seed 7.1.2: joint-space paths in encoder counts.

A path is a matrix of absolute deltas, one row per 10 ms message. The joint
with the largest change sets the number of via points (eq. 7.1, rounded up
so that no step exceeds the limit); each joint moves by an equal share per
via point (eq. 7.2), rounded to whole counts so that the path ends exactly
on the target.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..hal.rt_protocol import MAX_STEP

DWELL_CYCLES = 5


def via_point_count(start: ArrayLike, target: ArrayLike, max_step: int = MAX_STEP) -> int:
    """Number of via points from `start` to `target` (seed eq. 7.1).

    Parameters
    ----------
    start, target : array-like, shape (6,), int
        Deltas, counts.

    Returns
    -------
    int
    """
    change = int(np.max(np.abs(np.asarray(target, np.int64) - np.asarray(start, np.int64))))
    return -(-change // max_step)


def step_rows(start: ArrayLike, target: ArrayLike, max_step: int = MAX_STEP) -> NDArray[np.int64]:
    """The path from `start` to `target` (seed eq. 7.1, 7.2).

    Row k is ``start + floor(k * change / n + 1/2)``, in integer arithmetic:
    consecutive rows differ by at most ``ceil(change / n) <= max_step`` and
    row n is `target`.

    Parameters
    ----------
    start, target : array-like, shape (6,), int
    max_step : int

    Returns
    -------
    ndarray, shape (n_via, 6), int64
        Empty when `start` equals `target`.
    """
    start = np.asarray(start, dtype=np.int64)
    change = np.asarray(target, dtype=np.int64) - start
    n = via_point_count(start, start + change, max_step)
    k = np.arange(1, n + 1, dtype=np.int64)[:, None]
    return start + (2 * k * change + n) // (2 * n) if n else np.empty((0, 6), dtype=np.int64)


def with_dwell(rows: NDArray[np.int64], end: ArrayLike, cycles: int = DWELL_CYCLES) -> NDArray[np.int64]:
    """`rows` followed by `cycles` repeats of `end` (the dwell before a read, 7.1.2).

    Parameters
    ----------
    rows : ndarray, shape (n_rows, 6), int64
    end : array-like, shape (6,), int

    Returns
    -------
    ndarray, shape (n_rows + cycles, 6), int64
    """
    return np.vstack([rows, np.repeat(np.asarray(end, np.int64)[None, :], cycles, axis=0)])
