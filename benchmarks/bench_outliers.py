"""Benchmark: recovery with 1%, 5% and 10% gross outliers.

Each run: a seeded truth of the MC70 with one plate, 150 clean samples and
their fit; then the same samples with a share of the rows made gross
outliers (half the reading off by 10-1,000 mm, half one joint's count off
by 1,000-100,000 counts; `tests.support.outliers.plant_outliers`), fitted
with the profile's options. A run passes when the fit is accepted
(converged, through its quality gates) and each calibrated joint offset
lies within 3 reported sigma of the clean fit's. Prints one row per run
and the largest |deviation| / sigma per level; exits 1 if any run fails.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from planecal_core import calibrate, load_profile
from planecal_core.errors import FitError
from tests.support.outliers import plant_outliers
from tests.support.paths import MC70
from tests.support.synthetic import make_samples, make_truth

SHARES = (0.01, 0.05, 0.10)
SEEDS = tuple(range(10))
N_SAMPLES = 150
LIMIT_SIGMA = 3.0


def deviation(profile, samples, clean, seed, share):
    """|recovered - clean| / reported sigma, largest over the joints, and the fit (None for a FitError)."""
    planted = plant_outliers(samples, share, np.random.default_rng(10_000 + seed))
    try:
        result = calibrate(profile, planted.samples)
    except FitError as exc:
        return float("inf"), None, planted, str(exc)
    joints = [result.names.index(f"joint{j}") for j in result.joints]
    dev = np.abs(result.parameters[joints] - clean.parameters[joints]) / result.std[joints]
    return float(np.max(dev)), result, planted, ""


def main() -> int:
    profile = load_profile(MC70)
    print(f"MC70, one plate, {N_SAMPLES} samples, {len(SEEDS)} seeds per level; outliers: half Dm off 10-1000 mm, "
          "half one count off 1e3-1e5")
    print(f"{'share':>6}{'seed':>6}{'planted':>9}{'range':>7}{'elim.':>7}{'missed':>8}{'iters':>7}{'ms':>8}"
          f"{'max|dev|/sigma':>16}  verdict")
    failures = 0
    for share in SHARES:
        worst = 0.0
        for seed in SEEDS:
            rng = np.random.default_rng(seed)
            truth = make_truth(profile, rng)
            samples = make_samples(profile, truth, rng, N_SAMPLES)
            clean = calibrate(profile, samples)
            t0 = time.perf_counter()
            dev, result, planted, error = deviation(profile, samples, clean, seed, share)
            ms = (time.perf_counter() - t0) * 1e3
            bad = set(planted.distance_rows + 1) | set(planted.count_rows + 1)
            if result is None:
                ok, rejected, eliminated, missed, iterations = False, 0, 0, len(bad), 0
            else:
                rejected = len(result.out_of_range_rows)
                dropped = set(result.out_of_range_rows) | set(result.outlier_rows)
                eliminated = len(result.outlier_rows)
                missed = len(bad - dropped)
                iterations = result.iterations
                ok = result.accepted and dev < LIMIT_SIGMA
            worst = max(worst, dev)
            failures += not ok
            verdict = "ok" if ok else f"FAILED {error or result.reason}"
            print(f"{share:>6.0%}{seed:>6}{len(bad):>9}{rejected:>7}{eliminated:>7}{missed:>8}{iterations:>7}"
                  f"{ms:>8.1f}{dev:>16.3f}  {verdict}")
        print(f"{share:>6.0%}  max |dev|/sigma over {len(SEEDS)} runs: {worst:.3f}")
    print("all runs within 3 sigma of the clean fit" if not failures else f"{failures} RUN(S) FAILED")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
