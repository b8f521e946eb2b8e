"""Plans: the path matrix of a move or a sampling run (seed 7.1.2).

`plan_path` turns a kind of move (home, the calibration position, N random
samples on each chosen plane, or given poses such as ``planecal plan``'s)
into targets and their step-generator paths, each ending in the dwell. Every
sample pose is checked for collisions along its whole path from the previous
pose; a random pose that fails is replaced and counted in `Plan.rejected`;
a given pose that fails (or lies beyond the joint limits) has no replacement
and is left out, counted and named in `Plan.skipped`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from enum import StrEnum
from typing import TYPE_CHECKING, TypedDict

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..encoder import counts_from_joints, joints_from_counts
from ..errors import InputError, PlanningError
from ..hal.motion import CYCLE
from .collision import CollisionModel
from .poses import PoseGenerator
from .steps import step_rows, via_point_count, with_dwell

if TYPE_CHECKING:
    from ..profile import Profile


class PlanKind(StrEnum):
    """What a plan does: a move without readings, or a sampling run."""

    HOME = "home"
    CALIBRATION = "calibration"
    SAMPLES = "samples"
    POSES = "poses"


KINDS = tuple(PlanKind)
#: Attempts per wanted sample before a plan gives up.
ATTEMPTS_PER_SAMPLE = 60
#: Random poses one run plans at most, over all its plates. The whole path is planned before the robot
#: moves (about 14 KB of steps and 10 ms a pose): 10,000 poses are some 140 MB and 11 hours of sampling,
#: while --count 10**12 filled the memory (24 GB) after the move to the calibration position.
MAX_RANDOM_POSES = 10_000
#: Given poses: their counts, shape (n_poses, 6), int, and their 0-based planes, shape (n_poses,), int.
GivenPoses = tuple[ArrayLike, ArrayLike]


def _read_only(values: ArrayLike) -> NDArray[np.int64]:
    array = np.array(values, dtype=np.int64)
    array.flags.writeable = False
    return array


@dataclass(frozen=True)
class RobotPosition:
    """Where the robot is, as planning needs it (no cell: it travels to a planner's process).

    Attributes
    ----------
    reference : ndarray, shape (6,), int64
        The RT reference counts the deltas are relative to.
    delta : ndarray, shape (6,), int64
        The delta being sent now.
    period : float
        The motion loop's cycle, s (for the duration estimate).
    """

    reference: NDArray[np.int64]
    delta: NDArray[np.int64]
    period: float = CYCLE

    def __post_init__(self) -> None:
        object.__setattr__(self, "reference", _read_only(self.reference))
        object.__setattr__(self, "delta", _read_only(self.delta))

    @property
    def counts(self) -> NDArray[np.int64]:
        """The commanded encoder counts, ``reference + delta``, shape (6,)."""
        return self.reference + self.delta


@dataclass
class PlanTarget:
    """One pose of a plan.

    Attributes
    ----------
    counts : ndarray, shape (6,), int64
        Encoder counts to reach.
    delta : ndarray, shape (6,), int64
        ``counts - reference``.
    joints : ndarray, shape (6,)
        Nominal joint angles, rad.
    plane : int or None
        0-based plane of a sample; None for a move without a reading.
    distance_mm : float or None
        The planned distance.
    """

    counts: NDArray[np.int64]
    delta: NDArray[np.int64]
    joints: NDArray[np.float64]
    plane: int | None = None
    distance_mm: float | None = None


@dataclass(frozen=True)
class SkippedPose:
    """A given pose a ``"poses"`` plan leaves out.

    Attributes
    ----------
    index : int
        0-based position in the poses given to `plan_path`.
    reason : str
        Why: its path collides, or a joint is beyond its limits.
    """

    index: int
    reason: str


@dataclass
class Plan:
    """A path ready to run.

    Attributes
    ----------
    kind : PlanKind
    reference : ndarray, shape (6,), int64
        The RT reference the deltas are relative to.
    start_delta : ndarray, shape (6,), int64
        The delta the robot must be at when the plan starts.
    targets : list of PlanTarget
    segments : list of ndarray, shape (n_rows, 6), int64
        One path per target: the via points, then the dwell.
    rejected : int
        Poses replaced (skipped, for given poses) because their path collided.
    unreachable : int
        Poses replaced because inverse kinematics found no joints within the
        limits; given poses skipped because a joint is beyond its limits.
    period : float
        Cycle, s.
    read_s : float
        Estimated time of one stable laser read, s.
    collision_messages : list of str
        What each rejected pose's path hit.
    skipped : list of SkippedPose
        Given poses left out, in order (kind `PlanKind.POSES`).
    """

    kind: PlanKind
    reference: NDArray[np.int64]
    start_delta: NDArray[np.int64]
    targets: list[PlanTarget]
    segments: list[NDArray[np.int64]]
    rejected: int = 0
    unreachable: int = 0
    period: float = CYCLE
    read_s: float = 1.0
    collision_messages: list[str] = field(default_factory=list)
    skipped: list[SkippedPose] = field(default_factory=list)

    @property
    def reads_laser(self) -> bool:
        return self.kind in (PlanKind.SAMPLES, PlanKind.POSES)

    @property
    def via_points(self) -> int:
        """Messages of the whole path, dwells included."""
        return int(sum(len(s) for s in self.segments))

    @property
    def duration_s(self) -> float:
        """Estimated duration, s."""
        return self.via_points * self.period + (len(self.targets) * self.read_s if self.reads_laser else 0.0)

    def __len__(self) -> int:
        return len(self.targets)


def calibration_joints(profile: Profile, rng: np.random.Generator | None = None) -> NDArray[np.float64]:
    """The calibration position, rad: the profile's, or looking straight at plate 1.

    Returns
    -------
    ndarray, shape (6,)

    Raises
    ------
    PlanningError
        The profile has none, and no pose looking at plate 1 was found.
    """
    settings = profile.sampling
    if settings.calibration_position_deg is not None:
        return np.radians(settings.calibration_position_deg)
    poses = PoseGenerator(profile.in_robot_base(), rng or np.random.default_rng(0), 0.0)
    q = poses.view_pose(0, [np.zeros(6), np.array([0.8, 0.3, 0.3, 0.0, -0.8, 0.0])])
    if q is None:
        raise PlanningError(f"{profile.path or profile.name}: sampling.calibration_position_deg: missing, and no "
                            "pose looking at plane 1 was found; set it in the profile")
    return q


def calibration_counts(profile: Profile) -> NDArray[np.int64]:
    """The calibration position (`calibration_joints`) in whole encoder counts, shape (6,): where a run starts."""
    return _counts(profile, calibration_joints(profile))


def _counts(profile: Profile, q: NDArray[np.float64]) -> NDArray[np.int64]:
    return np.rint(counts_from_joints(q, profile.zero, profile.gain, profile.coupling)).astype(np.int64)


def _joints(profile: Profile, counts: ArrayLike) -> NDArray[np.float64]:
    return joints_from_counts(counts, profile.zero, profile.gain, profile.coupling)


def parse_planes(text: str | None, n_planes: int) -> list[int]:
    """0-based plane indices of ``all`` or ``1,2`` (CLI and TUI input).

    Raises
    ------
    InputError
    """
    if text in (None, "", "all"):
        return list(range(n_planes))
    try:
        planes = [int(t) for t in str(text).split(",")]
    except ValueError:
        planes = []
    if not planes or any(not 1 <= k <= n_planes for k in planes) or len(set(planes)) != len(planes):
        raise InputError(f"planes: expected 'all' or distinct plane numbers from 1 to {n_planes}, got {text!r}")
    return [k - 1 for k in planes]


def predicted_distances_mm(profile: Profile, counts: ArrayLike, planes: ArrayLike) -> NDArray[np.float64]:
    """The nominal model's distances at a batch of poses (seed eq. 6.14), mm; NaN where the beam misses.

    Parameters
    ----------
    counts : array-like, shape (n, 6), int
    planes : array-like, shape (n,), int
        0-based.

    Returns
    -------
    ndarray, shape (n,)
    """
    from ..model import SystemModel, actuators_from_counts

    model = SystemModel.from_profile(profile)
    x = model.initial_parameters(profile)
    counts = np.asarray(counts).reshape(-1, 6)
    d = model.distances(x, actuators_from_counts(counts, profile.zero, profile.gain), np.asarray(planes, dtype=int))
    return np.where(np.isfinite(d) & (d > 0), d * 1e3, np.nan)


def predicted_distance_mm(profile: Profile, counts: ArrayLike, plane: int = 0) -> float | None:
    """The nominal model's distance at `counts` (seed eq. 6.14), mm, or None when the beam misses.

    Parameters
    ----------
    counts : array-like, shape (6,), int
    """
    d = predicted_distances_mm(profile, np.asarray(counts)[None, :], [plane])[0]
    return None if np.isnan(d) else float(d)


def distance_bias_mm(profile: Profile, counts: ArrayLike, measured_mm: float | None, plane: int = 0) -> float:
    """Measured minus nominal distance at one pose, mm; 0 when either is unknown.

    A cell whose sensor mount or plate is off by millimetres reads every
    distance off by about as much; planning with this bias keeps the
    readings in the sensor's range.
    """
    predicted = predicted_distance_mm(profile, counts, plane)
    return 0.0 if measured_mm is None or predicted is None else float(measured_mm - predicted)


class PlanOptions(TypedDict, total=False):
    """`plan_path`'s keywords after its kind, for the functions that pass them on (`plan_for_cell`)."""

    count: int
    fixed_distance_mm: float
    random_orientation: bool
    planes: Sequence[int] | None
    seed: int | Sequence[int] | None
    skip: int
    distance_bias_mm: float
    poses: GivenPoses | None


def check_pose_count(count: int | None, n_planes: int) -> None:
    """A number of random samples per plate that one run can plan: at least 1, at most `MAX_RANDOM_POSES` in all.

    Raises
    ------
    InputError
    """
    if count is None or count < 1:
        raise InputError(f"count: expected a positive number of samples per plane, got {count}")
    if count * n_planes > MAX_RANDOM_POSES:
        plates, turn = (f" on each of {n_planes} plates", ", or the plates in turn (--planes)") if n_planes > 1 \
            else ("", "")
        raise InputError(f"count: {count} samples{plates} are more than the {MAX_RANDOM_POSES} random poses one run "
                         f"plans; sample fewer{turn}")


def check_fixed_distance(profile: Profile, fixed_distance_mm: float) -> None:
    """A fixed sampling distance is 0 (random) or within the sensor's range.

    Raises
    ------
    InputError
    """
    lo, hi = profile.sensor_range * 1e3
    if fixed_distance_mm and not lo <= fixed_distance_mm <= hi:
        raise InputError(f"fixed distance: expected 0 (random) or {lo:g} to {hi:g} mm, got {fixed_distance_mm:g}")


def plan_path(profile: Profile, position: RobotPosition, kind: PlanKind | str, count: int = 0,
              fixed_distance_mm: float = 0.0, random_orientation: bool = True, planes: Sequence[int] | None = None,
              seed: int | Sequence[int] | None = None, skip: int = 0, distance_bias_mm: float = 0.0,
              poses: GivenPoses | None = None) -> Plan:
    """Plan a move or a sampling run from where the robot is.

    Parameters
    ----------
    profile : Profile
    position : RobotPosition
        Where the robot is: the RT reference, the delta being sent, the cycle.
    kind : PlanKind or str
        ``"home"`` (the zero reference), ``"calibration"``, ``"samples"``
        (random poses) or ``"poses"`` (the given `poses`, in order).
    count : int
        Samples per plane (kind ``"samples"``).
    fixed_distance_mm : float
        0 for random distances.
    random_orientation : bool
        False keeps the beam perpendicular to the plate.
    planes : list of int, optional
        0-based planes visited in turn (default all); for kind ``"poses"``,
        the planes whose poses are visited.
    seed : int, sequence of int, or None
    skip : int
        Samples already taken (a resumed file): the first `skip` of the
        sequence plane by plane are left out, and the random poses of the
        rest are drawn from the seed and `skip` (not the poses the
        interrupted run took first, again); of given poses, the first
        `skip` that a run from the same start reaches (the poses it skipped
        do not count).
    distance_bias_mm : float
        Measured minus nominal distance (`distance_bias_mm`): random poses
        are placed so that the readings, not the nominal distances, fall
        where wanted; given poses' predicted readings include it.
    poses : tuple (counts, planes), optional
        For kind ``"poses"``: counts, ndarray, shape (n_poses, 6), int, and
        planes, ndarray, shape (n_poses,), int, 0-based (e.g. a `PoseSet`'s
        ``counts`` and ``planes``).

    Returns
    -------
    Plan

    Raises
    ------
    InputError
        Bad arguments (a kind, a count, a distance, planes no given pose is on).
    PlanningError
        A move whose path collides, too few poses found, or none of the given
        poses reachable.
    """
    if kind not in KINDS:
        raise InputError(f"path kind: expected one of {', '.join(KINDS)}, got {kind!r}")
    kind = PlanKind(kind)
    # Poses, inverse kinematics and the collision check work in the robot's own frame.
    profile = profile.in_robot_base()
    reference = position.reference
    start = position.delta
    period = position.period
    settings = profile.sampling
    dwell = settings.dwell_cycles
    rng = np.random.default_rng(seed)
    collisions = CollisionModel(profile)
    q_now = _joints(profile, reference + start)
    plan = Plan(kind, reference, start, [], [], period=period,
                read_s=settings.buffer_size * period + dwell * period)

    def add(q: NDArray[np.float64], plane: int | None = None, distance_mm: float | None = None,
            counts: NDArray[np.int64] | None = None) -> None:
        counts = _counts(profile, q) if counts is None else counts
        target = PlanTarget(counts, counts - reference, q, plane, distance_mm)
        previous = plan.targets[-1].delta if plan.targets else start
        plan.targets.append(target)
        plan.segments.append(with_dwell(step_rows(previous, target.delta), target.delta, dwell))

    q: NDArray[np.float64] | None  # None: the random plan's IK below found no joints
    if kind in (PlanKind.HOME, PlanKind.CALIBRATION):
        q = np.zeros(6) if kind == PlanKind.HOME else calibration_joints(profile, rng)
        if kind == PlanKind.HOME:
            counts = np.rint(profile.zero).astype(np.int64)
            q = _joints(profile, counts)
        hit = collisions.path_collision(q_now, q)
        if hit:
            raise PlanningError(f"the path to the {kind} position collides ({hit}); jog the robot clear first")
        add(q)
        return plan

    planes = list(range(len(profile.planes))) if planes is None else list(planes)
    if kind == PlanKind.POSES:
        if poses is None:
            raise InputError("poses: a plan of given poses needs the poses")
        _visit_poses(plan, profile, poses, planes, skip, q_now, collisions, add, distance_bias_mm)
        return plan
    check_pose_count(count, len(planes))
    check_fixed_distance(profile, fixed_distance_mm)
    if skip and seed is not None:
        # A resumed run draws from a stream of its own: the seed of the run it continues would choose that
        # run's first poses again, and the file would hold them twice.
        rng = np.random.default_rng([*([seed] if isinstance(seed, int) else seed), skip])
    cone = settings.cone_deg if random_orientation else 0.0
    generator = PoseGenerator(profile, rng, cone, fixed_distance_mm)
    sequence = [k for k in planes for _ in range(count)][skip:]
    try:
        home_seed = [calibration_joints(profile, rng)]
    except PlanningError:
        home_seed = []
    view: dict[int, NDArray[np.float64]] = {}
    q_prev = q_now
    for k in sequence:
        if k not in view:
            found = generator.view_pose(k, [q_prev] + home_seed)
            if found is None:
                raise PlanningError(f"plane {k + 1}: no pose looking at the plate was found within the joint limits")
            view[k] = found
        for _ in range(ATTEMPTS_PER_SAMPLE):
            target = generator.random_target(k)
            target = replace(target, distance=target.distance - distance_bias_mm * 1e-3)
            q = generator.solve(target, q_prev)
            if q is None:
                q = generator.solve(target, view[k])
            if q is None:
                plan.unreachable += 1
                continue
            hit = collisions.path_collision(q_prev, q) or collisions.collisions(q)[0]
            if hit:
                plan.rejected += 1
                plan.collision_messages.append(hit)
                continue
            add(q, k, target.distance * 1e3 + distance_bias_mm)
            q_prev = q
            break
        else:
            raise PlanningError(f"plane {k + 1}: no collision-free pose found in {ATTEMPTS_PER_SAMPLE} attempts "
                                f"({plan.rejected} collided, {plan.unreachable} unreachable); check the plate, "
                                "the boxes and the calibration position in the profile")
    return plan


def _visit_poses(plan: Plan, profile: Profile, poses: GivenPoses, planes: list[int], skip: int,
                 q_now: NDArray[np.float64], collisions: CollisionModel,
                 add: Callable[[NDArray[np.float64], int | None, float | None, NDArray[np.int64] | None], None],
                 distance_bias_mm: float) -> None:
    """Add the given poses on `planes` to `plan`, in order, leaving out the ones it cannot visit.

    Raises
    ------
    InputError
        No given pose is on `planes`.
    PlanningError
        None of them can be visited.
    """
    counts = np.asarray(poses[0], dtype=np.int64).reshape(-1, 6)
    pose_planes = np.asarray(poses[1], dtype=int)
    wanted = np.flatnonzero(np.isin(pose_planes, planes))
    if not len(wanted):
        raise InputError(f"planes: none of the {len(counts)} poses is on plane "
                         f"{', '.join(str(k + 1) for k in planes)}")
    qs = _joints(profile, counts)
    lo, hi = profile.joint_limits[:, 0], profile.joint_limits[:, 1]
    beyond = (qs < lo) | (qs > hi)
    readings = predicted_distances_mm(profile, counts, pose_planes) + distance_bias_mm
    # A resumed run replays the first run's choices from the same start to
    # find the `skip` poses it took; only then does the robot's own path count.
    q_prev = q_now
    taken = 0
    for i in wanted:
        live = taken >= skip
        if beyond[i].any():
            if live:
                j = int(np.flatnonzero(beyond[i])[0])
                plan.unreachable += 1
                plan.skipped.append(SkippedPose(int(i), (
                    f"q{j + 1} = {counts[i, j]} counts is {np.degrees(qs[i, j]):.2f} deg, beyond joint {j + 1}'s "
                    f"limits [{np.degrees(lo[j]):g}, {np.degrees(hi[j]):g}] deg")))
            continue
        hit = collisions.path_collision(q_prev, qs[i]) or collisions.collisions(qs[i])[0]
        if hit:
            if live:
                plan.rejected += 1
                plan.collision_messages.append(hit)
                plan.skipped.append(SkippedPose(int(i), f"the path collides ({hit})"))
            continue
        if not live:
            taken += 1
            q_prev = q_now if taken == skip else qs[i]
            continue
        reading = readings[i]
        add(qs[i], int(pose_planes[i]), None if np.isnan(reading) else float(reading), counts[i])
        q_prev = qs[i]
    if not plan.targets and plan.skipped:
        first = plan.skipped[0]
        raise PlanningError(f"none of the {len(plan.skipped)} poses left can be visited ({plan.rejected} collide, "
                            f"{plan.unreachable} beyond the joint limits); pose {first.index + 1}: {first.reason}")


__all__ = ["KINDS", "GivenPoses", "Plan", "PlanKind", "PlanOptions", "PlanTarget", "RobotPosition", "SkippedPose",
           "calibration_counts", "calibration_joints", "distance_bias_mm", "parse_planes", "plan_path",
           "predicted_distance_mm", "predicted_distances_mm", "via_point_count"]
