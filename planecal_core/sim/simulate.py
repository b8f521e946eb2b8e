"""Sampling the simulated cell without the real-time loop: the same plan and readings, at once.

`simulate_samples` plans the poses (random, or given ones) as a sampling run
does, puts the simulated robot at rest on each one and takes the same stable
read without waiting, for fast tests and demos (``planecal simulate``). It
lives with the simulator, not in `planecal_core.sampling`, so that sampling
never depends on the simulated cell. Nothing is taken from a real cell, so
the sample file is written whole at the end (`planecal_core.files.atomic_write`):
a failed run leaves no half file, and an existing file is replaced only
when asked.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from ..errors import InputError
from ..files import atomic_write
from ..samples import JointUnit, format_row, format_touch_row, header_line, touch_header_line
from ..sampling.laser_read import stable_read
from ..sampling.planner import Plan, PlanKind, RobotPosition, calibration_counts, distance_bias_mm, plan_path
from ..truth import CellTruth, save_truth
from .cell import SimCell
from .touch import REPORTED_DECIMALS, touch_joints
from .truth import make_truth

if TYPE_CHECKING:
    from ..profile import Profile


@dataclass(frozen=True)
class SimulationResult:
    """What `simulate_samples` wrote.

    Attributes
    ----------
    samples, bad_reads : int
        Readings written, good and bad.
    rejected, unreachable : int
        Poses left out by the collision check and the joint limits.
    truth : CellTruth
    plan : Plan
    """

    samples: int
    bad_reads: int
    rejected: int
    unreachable: int
    truth: CellTruth
    plan: Plan


def simulate_samples(profile: Profile, count: int, out: str | Path, truth_path: str | Path | None = None,
                     seed: int = 0, fixed_distance_mm: float = 0.0, random_orientation: bool = True,
                     planes: list[int] | None = None, on_sample: Callable[[int, int], None] | None = None,
                     poses: tuple[NDArray[np.int64], NDArray[np.int64]] | None = None,
                     overwrite: bool = False) -> SimulationResult:
    """Sample a simulated cell from its calibration position, without timing.

    Parameters
    ----------
    profile : Profile
    count : int
        Samples per plane (ignored with `poses`).
    out : str or Path
        New sample file.
    truth_path : str or Path, optional
        Where to write the hidden truth (JSON, `save_truth`).
    seed : int
        Seeds the truth, the noise and the poses.
    fixed_distance_mm, random_orientation, planes
        As `plan_path`.
    on_sample : callable (int done, int total), optional
    poses : tuple (counts (n, 6), planes (n,)), optional
        Given poses to sample in order instead of random ones, as
        `plan_path`'s; those on `planes` are visited.
    overwrite : bool
        Replace an existing sample or truth file; without it either is an error.

    Returns
    -------
    SimulationResult

    Raises
    ------
    InputError
        A file that exists (without `overwrite`) or cannot be written; for a
        probe's profile, given poses or a fixed distance.
    """
    truth = make_truth(profile, seed)
    if not profile.measurement_kind.reads_distance:
        if poses is not None or fixed_distance_mm:
            raise InputError(f"{profile.path or profile.name}: a probe's simulated touches are drawn on the plates: "
                             "given poses and a fixed distance are a laser's")
        return _simulate_touches(profile, truth, count, out, truth_path, seed, planes, random_orientation, overwrite)
    start = calibration_counts(profile)
    cell = SimCell(profile, truth=truth, seed=seed, start_counts=start)
    s = profile.sampling
    at_start = stable_read(cell.laser_reading, 0.0, s.buffer_size, s.stable_spread_mm, s.max_out_of_range)
    bias = distance_bias_mm(profile, cell.current_counts(), at_start.distance_mm)
    plan = plan_path(profile, RobotPosition(cell.reference, cell.delta), "samples" if poses is None else "poses", count,
                     fixed_distance_mm, random_orientation, planes, seed=seed, distance_bias_mm=bias, poses=poses)
    is_csv = Path(out).suffix.lower() == ".csv"
    lines = [header_line(is_csv), f"# simulated cell, seed {seed}\n"]
    good = bad = 0
    for i, target in enumerate(plan.targets):
        assert target.plane is not None  # a plan of samples or poses: a plane for every target
        cell.place(target.counts)
        result = stable_read(cell.laser_reading, 0.0, s.buffer_size, s.stable_spread_mm, s.max_out_of_range)
        lines.append(format_row(cell.current_counts(), result.distance_mm, target.plane + 1, is_csv))
        good, bad = (good, bad + 1) if result.bad else (good + 1, bad)
        if on_sample is not None:
            on_sample(i + 1, len(plan))
    if truth_path is not None:
        save_truth(truth, truth_path, overwrite=overwrite)
    atomic_write(out, "".join(lines), what="sample file", overwrite=overwrite)
    return SimulationResult(good, bad, plan.rejected, plan.unreachable, truth, plan)


def _simulate_touches(profile: Profile, truth: CellTruth, count: int, out: str | Path, truth_path: str | Path | None,
                      seed: int, planes: list[int] | None, random_orientation: bool,
                      overwrite: bool) -> SimulationResult:
    """A probe's samples: `count` touches of each plate (`touch.touch_joints`), joint angles in degrees.

    A probe has no reading to wait for and no laser path to plan: the run is
    a list of touches, written as a probe's sample file. Without
    `random_orientation` the probe stays square to each plate.
    """
    planes = list(range(len(profile.planes))) if planes is None else planes
    cone = profile.sampling.cone_deg if random_orientation else 0.0
    joints_deg, touched, unreachable = touch_joints(profile, truth, count, planes, np.random.default_rng([seed, 3]),
                                                    cone)
    is_csv = Path(out).suffix.lower() == ".csv"
    lines = [touch_header_line(JointUnit.DEGREES, is_csv), f"# simulated probe cell, seed {seed}\n"]
    lines += [format_touch_row(q, k + 1, REPORTED_DECIMALS, is_csv) for q, k in zip(joints_deg, touched)]
    if truth_path is not None:
        save_truth(truth, truth_path, overwrite=overwrite)
    atomic_write(out, "".join(lines), what="sample file", overwrite=overwrite)
    zeros = np.zeros(6, dtype=np.int64)
    plan = Plan(PlanKind.SAMPLES, zeros, zeros, [], [], unreachable=unreachable)
    return SimulationResult(len(touched), 0, 0, unreachable, truth, plan)
