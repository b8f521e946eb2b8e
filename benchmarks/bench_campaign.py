"""Benchmark: robot time of a calibration campaign, planned and ordered poses against random ones.

On the simulated three-plate MC70 (`nachi_mc70_3planes`, the simulated cell
of `planecal simulate` with its hidden truth, servo jitter and laser noise),
how long must the robot run until the calibration reports joint 2's offset
to 0.15 mrad (1 sigma) and joints 3-5 to 0.05 mrad?

* Baseline, random poses in generation order: the run `planecal sample
  --count C` makes (plate by plate from the calibration position), simulated,
  for the smallest C per plate whose calibration meets the targets.
* Planned and ordered: from a pool of the generator's random poses (another
  seed, 600 per plate), `planecal plan --target-mrad`'s choice
  (`workflows.plan_candidates`: the fewest poses of the greedy design whose
  predicted precision meets the targets, then the order that moves the robot
  least), sampled on the simulated cell.

Both are sized on the predicted precision (`analysis.identifiability`) at
the reading noise the simulated cell shows in the same run (the residual RMS
of the whole random run), then confirmed by calibrating the simulated
readings: every joint's reported std within its target, and its zero
reference within `Z_LIMIT` reported sigma of the truth (4: the benchmark
makes 24 such checks on fits of few degrees of freedom, where a 3-sigma limit
would fail one run in five by chance). A design the calibration does not
confirm grows: the random run by a tenth of its count, the plan's targets
tighten by a tenth.

Robot time is the sampling run's own estimate (`Plan.duration_s`: the
step-limited moves at 50 counts per 10 ms cycle, the dwells and the reads).
Target: at least 3x less robot time in every seeded run. Exits 1 when missed.
"""

from __future__ import annotations

import sys
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from planecal_core import calibrate, load_profile, load_samples
from planecal_core.analysis.identifiability import identifiability
from planecal_core.profile import Profile
from planecal_core.samples import SampleSet
from planecal_core.sampling import PlanKind, RobotPosition, calibration_counts, plan_path
from planecal_core.sim.simulate import simulate_samples
from planecal_core.truth import CellTruth
from planecal_core.workflows import PlanRequest, plan_candidates
from tests.support.paths import MC70_3PLANES

TARGET_MRAD = {2: 0.15, 3: 0.05, 4: 0.05, 5: 0.05}
JOINTS = tuple(TARGET_MRAD)
#: Random poses per plate: the longest random run, and the planning pool.
RANDOM_PER_PLATE = 500
POOL_PER_PLATE = 600
TARGET_RATIO = 3.0
Z_LIMIT = 4.0
SEEDS = (1, 2, 3)


@dataclass(frozen=True)
class Campaign:
    poses: int
    robot_s: float
    std_mrad: dict[int, float]


def n_params(profile: Profile) -> int:
    """Parameters of the fit: the joints, the sensor's origin and two angles, three per plate."""
    return len(JOINTS) + 5 + 3 * len(profile.planes)


def predicted(profile: Profile, counts: NDArray[np.int64], planes: NDArray[np.intp], noise: float) -> bool:
    """Whether the predicted 1-sigma of every joint meets its target, with the samples the quality gates ask."""
    if len(counts) < 2 * n_params(profile):
        return False
    summary = identifiability(profile, counts, planes, JOINTS, noise=noise)
    return all(j.std_rad is not None and j.std_rad * 1e3 <= TARGET_MRAD[j.joint] for j in summary.joints)


def smallest(lo: int, hi: int, ok: Callable[[int], bool]) -> int | None:
    """Smallest n in lo..hi with ok(n), for an ok that, once true, stays true."""
    if not ok(hi):
        return None
    while lo < hi:
        mid = (lo + hi) // 2
        lo, hi = (lo, mid) if ok(mid) else (mid + 1, hi)
    return lo


def confirmed(profile: Profile, truth: CellTruth, samples: SampleSet) -> dict[int, float] | None:
    """Reported std of each joint (mrad) when the calibration meets every target and recovers the truth."""
    result = calibrate(profile, samples, JOINTS)
    if not result.converged:
        return None
    std = {j: abs(result.encoder_zero_std[j - 1] / profile.gain[j - 1]) * 1e3 for j in JOINTS}
    for j in JOINTS:
        error = abs(result.encoder_zero[j - 1] - truth.encoder_zero[j - 1])
        if error > Z_LIMIT * result.encoder_zero_std[j - 1]:
            raise SystemExit(f"joint {j}: zero reference {error:.1f} counts from the truth, "
                             f"{error / result.encoder_zero_std[j - 1]:.1f} reported sigma")
    return std if all(std[j] <= TARGET_MRAD[j] for j in JOINTS) else None


def random_campaign(profile: Profile, folder: Path, seed: int) -> tuple[Campaign, float]:
    """The random campaign, and the reading noise (m) the simulated cell shows.

    One simulated run of `RANDOM_PER_PLATE` poses per plate stands for all
    shorter ones: ``sample --count C`` is taken as the first C poses of each
    plate, in generation order (its robot time planned as such a run plans it).
    """
    out = folder / f"random{seed}.txt"
    run = simulate_samples(profile, RANDOM_PER_PLATE, out, seed=seed)
    samples = load_samples(out, profile)
    noise = calibrate(profile, samples, JOINTS).residual_stats()[0] * 1e-3
    counts = np.array([t.counts for t in run.plan.targets])
    planes = np.array([t.plane for t in run.plan.targets])
    # Data row r of the file is the plan's pose r (a bad read keeps its row in the file, not in the set).
    rank = np.concatenate([np.arange(np.sum(planes == k)) for k in range(len(profile.planes))])

    def first(c: int) -> NDArray[np.bool_]:
        return rank < c

    c = smallest(1, RANDOM_PER_PLATE, lambda c: predicted(profile, counts[first(c)], planes[first(c)], noise))
    start = RobotPosition(calibration_counts(profile), np.zeros(6, dtype=np.int64))
    while c is not None:
        std = confirmed(profile, run.truth, samples.subset(first(c)[samples.rows - 1]))
        if std is not None:
            path = plan_path(profile, start, PlanKind.POSES, poses=(counts[first(c)], planes[first(c)]))
            return Campaign(len(path), path.duration_s, std), noise
        c = None if c == RANDOM_PER_PLATE else min(int(np.ceil(1.1 * c)), RANDOM_PER_PLATE)
    raise SystemExit(f"seed {seed}: {RANDOM_PER_PLATE} random poses per plate do not meet the targets; raise it")


def planned_campaign(profile: Profile, folder: Path, seed: int, noise: float) -> Campaign:
    start = RobotPosition(calibration_counts(profile), np.zeros(6, dtype=np.int64))
    pool = plan_path(profile, start, PlanKind.SAMPLES, count=POOL_PER_PLATE, seed=seed + 1000)
    counts = np.array([t.counts for t in pool.targets])
    planes = np.array([t.plane for t in pool.targets])
    # The planner's targets tighten by a tenth until the simulated calibration confirms them.
    for tighter in 0.9 ** np.arange(8):
        targets = {j: t * 1e-3 * tighter for j, t in TARGET_MRAD.items()}
        request = PlanRequest(len(counts), joints=JOINTS, noise=noise, targets=targets)
        path = plan_candidates(profile, counts, planes, request).ordered
        poses = (np.array([t.counts for t in path.targets]), np.array([t.plane for t in path.targets]))
        out = folder / f"planned{seed}-{len(path)}.txt"
        simulated = simulate_samples(profile, 0, out, seed=seed, poses=poses)
        std = confirmed(profile, simulated.truth, load_samples(out, profile))
        if std is not None:
            return Campaign(len(path), path.duration_s, std)
    raise SystemExit(f"seed {seed}: the planned poses do not meet the targets")


def minutes(seconds: float) -> str:
    m, s = divmod(int(round(seconds)), 60)
    return f"{m:3d} min {s:02d} s"


def main() -> int:
    profile = load_profile(MC70_3PLANES)
    targets = ", ".join(f"q{j} {t:g}" for j, t in TARGET_MRAD.items())
    print(f"nachi_mc70_3planes, simulated cell; targets (1 sigma, mrad): {targets}")
    ratios = []
    with tempfile.TemporaryDirectory() as tmp:
        for seed in SEEDS:
            random, noise = random_campaign(profile, Path(tmp), seed)
            planned = planned_campaign(profile, Path(tmp), seed, noise)
            ratios.append(random.robot_s / planned.robot_s)
            print(f"  seed {seed}: reading noise of the simulated cell {noise * 1e6:.1f} um")
            for name, c in (("random, generation order", random), ("planned and ordered", planned)):
                stds = " ".join(f"q{j} {c.std_mrad[j]:.3f}" for j in JOINTS)
                print(f"    {name:25s}: {c.poses:4d} poses, robot time {minutes(c.robot_s)} (reported {stds})")
            print(f"    {ratios[-1]:.1f}x less robot time planned and ordered")
    ok = min(ratios) >= TARGET_RATIO
    print(f"{min(ratios):.1f}x to {max(ratios):.1f}x less robot time (target {TARGET_RATIO:g}x):",
          "targets met" if ok else "TARGETS MISSED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
