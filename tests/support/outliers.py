"""Gross outliers planted in synthetic samples: readings and encoder counts far off."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from planecal_core.samples import SampleSet

#: How far off a bad reading is, m, and a bad count, counts (either sign).
DISTANCE_OFF = (10e-3, 1000e-3)
COUNTS_OFF = (1_000, 100_000)


@dataclass(frozen=True)
class Planted:
    """Samples with outliers, and where they are.

    Attributes
    ----------
    samples : SampleSet
    distance_rows, count_rows : ndarray of int
        0-based samples whose reading, or one of whose joint counts, is off.
    """

    samples: SampleSet
    distance_rows: NDArray[np.intp]
    count_rows: NDArray[np.intp]


def plant_outliers(samples: SampleSet, share: float, rng: np.random.Generator) -> Planted:
    """A copy of `samples` with `share` of its rows made gross outliers, half in the reading, half in a count.

    A bad reading is off by 10-1,000 mm, a bad count (one random joint) by
    1,000-100,000 counts, each of random sign, uniformly in the log of the size.
    """
    n = len(samples)
    bad = rng.choice(n, max(1, round(share * n)), replace=False)
    distance_rows, count_rows = np.sort(bad[: len(bad) // 2]), np.sort(bad[len(bad) // 2:])
    distances = samples.distances.copy()
    counts = samples.counts.copy()
    sign = rng.choice([-1.0, 1.0], len(distance_rows))
    distances[distance_rows] += sign * np.exp(rng.uniform(*np.log(DISTANCE_OFF), len(distance_rows)))
    joints = rng.integers(0, 6, len(count_rows))
    off = rng.choice([-1, 1], len(count_rows)) * np.rint(np.exp(rng.uniform(*np.log(COUNTS_OFF), len(count_rows))))
    counts[count_rows, joints] += off.astype(np.int64)
    planted = SampleSet(counts, distances, samples.planes.copy(), samples.rows.copy(), path=samples.path)
    return Planted(planted, distance_rows, count_rows)
