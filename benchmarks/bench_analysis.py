"""Benchmark: the subset analysis's 400 calibrations (4 sizes x 100 repeats).

Pool: 750 simulated samples on the three-plate MC70 cell. Baseline, in the
same run on the same subsets: the plain loop a user would write, one
``calibrate`` per subset from the nominal profile (with outlier
elimination off, as in the analysis). Prints both times and their ratio,
and checks that both give the same corrections. Target: under 2 s for the
400 calibrations on the 2-core machine.
"""

from __future__ import annotations

import sys
import time
from dataclasses import replace

import numpy as np

from planecal_core import calibrate, load_profile
from planecal_core.analysis import subset_analysis
from planecal_core.calibration import solver_options
from tests.support.paths import MC70_3PLANES
from tests.support.synthetic import make_samples, make_truth

SIZES = (30, 50, 100, 150)
REPEATS = 100


def main():
    profile = load_profile(MC70_3PLANES)
    rng = np.random.default_rng(400)
    truth = make_truth(profile, rng)
    pool = make_samples(profile, truth, rng, 750)
    result = calibrate(profile, pool)
    no_outliers = replace(solver_options(profile), eliminate_outliers=False)

    t0 = time.perf_counter()
    analysis = subset_analysis(profile, pool, SIZES, REPEATS, np.random.default_rng(1), result=result)
    ours = time.perf_counter() - t0

    # The same subsets, drawn in the same order, through the plain `calibrate`.
    draw = np.random.default_rng(1)
    used = np.flatnonzero(result.used)
    t0 = time.perf_counter()
    means = []
    for size in SIZES:
        corrections = [calibrate(profile, pool.subset(used[draw.choice(len(used), size, replace=False)]),
                                 options=no_outliers).corrections for _ in range(REPEATS)]
        means.append(np.mean(corrections, axis=0))
    base = time.perf_counter() - t0

    n = len(SIZES) * REPEATS
    worst = max(np.max(np.abs(r.mean - m) / result.std) for r, m in zip(analysis.rows, means))
    print(f"subset analysis: {n} calibrations of {', '.join(map(str, SIZES))} samples from a pool of {len(pool)}")
    print(f"  planecal analyze (warm start) : {ours:7.3f} s  ({ours / n * 1e3:.2f} ms per calibration)")
    print(f"  plain calibrate loop          : {base:7.3f} s  ({base / n * 1e3:.2f} ms per calibration)")
    print(f"  speed-up {base / ours:.1f}x; largest difference of the mean corrections {worst:.2e} pool std")
    ok = ours < 2.0 and worst < 1e-2
    print("target met" if ok else "TARGET MISSED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
