"""The order of given poses that keeps the robot moving least: an open travelling-salesman path.

Every move is a straight joint-space path at the step limit (seed eq. 7.1):
it takes as many cycles as the largest joint change divided by `MAX_STEP`
counts, rounded up. The move time between two poses is so a Chebyshev
distance in counts; the dwell and the read at each pose do not depend on the
order. The order is built by nearest neighbour from where the robot starts
and improved by 2-opt (reversing a stretch of the path whenever that
shortens it) until no reversal helps.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..hal.rt_protocol import MAX_STEP

#: 2-opt passes at the most: each pass tries every reversal once; a few suffice in practice.
MAX_PASSES = 50


def move_cycles(from_counts: ArrayLike, to_counts: ArrayLike, max_step: int = MAX_STEP) -> NDArray[np.int64]:
    """Cycles of the step-limited move between every pair of poses (seed eq. 7.1).

    Parameters
    ----------
    from_counts : array-like, shape (n, 6), int
    to_counts : array-like, shape (m, 6), int
    max_step : int
        Counts per joint per cycle at the most.

    Returns
    -------
    ndarray, shape (n, m), int64
        ``ceil(max_j |to_j - from_j| / max_step)``, as `steps.via_point_count`.
    """
    a = np.asarray(from_counts, dtype=np.int64)[:, None, :]
    b = np.asarray(to_counts, dtype=np.int64)[None, :, :]
    change = np.max(np.abs(b - a), axis=2)
    return np.asarray(-(-change // max_step), dtype=np.int64)


def travel_cycles(start: ArrayLike, counts: ArrayLike, order: ArrayLike | None = None,
                  max_step: int = MAX_STEP) -> int:
    """Cycles of moving from `start` through the poses in `order` (default: as given).

    Parameters
    ----------
    start : array-like, shape (6,), int
        Where the robot is, counts.
    counts : array-like, shape (n, 6), int
    order : array-like, shape (n,), int, optional
    max_step : int

    Returns
    -------
    int
    """
    counts = np.asarray(counts, dtype=np.int64)
    path = counts if order is None else counts[np.asarray(order, dtype=np.intp)]
    stops = np.vstack([np.asarray(start, dtype=np.int64)[None, :], path])
    change = np.max(np.abs(np.diff(stops, axis=0)), axis=1)
    return int(np.sum(-(-change // max_step)))


def order_poses(start: ArrayLike, counts: ArrayLike, max_step: int = MAX_STEP) -> NDArray[np.intp]:
    """An order of the poses that takes few move cycles from `start` (nearest neighbour, then 2-opt).

    Parameters
    ----------
    start : array-like, shape (6,), int
        Where the robot is, counts.
    counts : array-like, shape (n, 6), int
        The poses to visit, each once.
    max_step : int

    Returns
    -------
    ndarray, shape (n,), int
        A permutation of ``range(n)``; its `travel_cycles` is never more than
        the nearest-neighbour order's.
    """
    counts = np.asarray(counts, dtype=np.int64)
    n = len(counts)
    if n < 2:
        return np.arange(n, dtype=np.intp)
    # Stop 0 is the start; stops 1..n the poses.
    stops = np.vstack([np.asarray(start, dtype=np.int64)[None, :], counts])
    d = move_cycles(stops, stops, max_step)
    path = [0]
    left = np.ones(n + 1, dtype=bool)
    left[0] = False
    for _ in range(n):
        nearest = int(np.argmin(np.where(left, d[path[-1]], np.iinfo(np.int64).max)))
        path.append(nearest)
        left[nearest] = False
    route = np.array(path, dtype=np.intp)
    for _ in range(MAX_PASSES):
        if not _improve(route, d):
            break
    return route[1:] - 1


def _improve(route: NDArray[np.intp], d: NDArray[np.int64]) -> bool:
    """One 2-opt pass over an open path that starts at ``route[0]``, in place; whether it got shorter.

    Reversing ``route[i:j+1]`` replaces the moves ``(i-1, i)`` and ``(j, j+1)``
    by ``(i-1, j)`` and ``(i, j+1)``; at the open end there is no ``j+1``.
    """
    n = len(route)
    improved = False
    for i in range(1, n - 1):
        before, first = route[i - 1], route[i]
        j = np.arange(i + 1, n)
        last = route[j]
        after = np.append(route[j[:-1] + 1], -1)
        old = d[before, first] + np.where(after >= 0, d[last, np.maximum(after, 0)], 0)
        new = d[before, last] + np.where(after >= 0, d[first, np.maximum(after, 0)], 0)
        gain = old - new
        best = int(np.argmax(gain))
        if gain[best] > 0:
            route[i:j[best] + 1] = route[i:j[best] + 1][::-1].copy()
            improved = True
    return improved


__all__ = ["move_cycles", "order_poses", "travel_cycles"]
