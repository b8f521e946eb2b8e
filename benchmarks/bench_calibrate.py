"""Benchmark: calibrating 150 samples on three planes, and 10,000 samples.

Baseline, in the same run and on the same data: scipy.optimize.least_squares
(trust-region reflective) with its finite-difference Jacobian, from the same
initial parameters. Prints both times, their ratio and both final costs.
Targets: under 10 ms for 150 samples, at least 10x faster than the baseline at
an equal or lower cost; 10,000 samples in under a second.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np
from scipy.optimize import least_squares

from planecal_core import calibrate, load_profile
from planecal_core.calibration import solver_options
from planecal_core.model import SystemModel, actuators_from_samples
from tests.support.paths import MC70_3PLANES
from tests.support.synthetic import make_samples, make_truth


def best_of(fn, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def main():
    profile = load_profile(MC70_3PLANES)
    rng = np.random.default_rng(150)
    truth = make_truth(profile, rng)
    samples = make_samples(profile, truth, rng, 150)
    no_outliers = replace(solver_options(profile), eliminate_outliers=False)

    ours_s, result = best_of(lambda: calibrate(profile, samples, options=no_outliers), 50)
    ours_cost = 0.5 * float(np.sum(result.residuals**2))

    model = SystemModel.from_profile(profile)
    a = actuators_from_samples(samples, profile)
    x0 = model.initial_parameters(profile)
    fun = lambda x: model.distances(x, a, samples.planes) - samples.distances  # noqa: E731
    base_s, base = best_of(lambda: least_squares(fun, x0, method="trf", xtol=1e-12, ftol=1e-12, gtol=1e-12), 15)

    print(f"150 samples, 3 planes, {model.layout.size} parameters")
    print(f"  planecal calibrate : {ours_s * 1e3:8.2f} ms  cost {ours_cost:.6e}  iterations {result.iterations}")
    print(f"  scipy least_squares: {base_s * 1e3:8.2f} ms  cost {base.cost:.6e}  evaluations {base.nfev}")
    print(f"  speed-up {base_s / ours_s:.1f}x; cost ratio ours/baseline {ours_cost / base.cost:.6f}")

    big = make_samples(profile, truth, np.random.default_rng(10_000), 10_000)
    big_s, big_result = best_of(lambda: calibrate(profile, big), 3)
    print(f"10,000 samples: {big_s * 1e3:.1f} ms ({big_result.iterations} iterations, {big_result.reason})")
    ok = ours_s < 0.010 and base_s / ours_s >= 10 and ours_cost <= base.cost * (1 + 1e-9) and big_s < 1.0
    print("targets met" if ok else "TARGETS MISSED")


if __name__ == "__main__":
    main()
