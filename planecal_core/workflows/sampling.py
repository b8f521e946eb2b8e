"""Sampling the cell: ``planecal sample``, and the steps of the Sampling screen.

The whole sequence, from a `SamplingRequest`, in a thread of its own::

    session = start_sampling(SamplingRequest(profile, CellSpec.parse("sim:7"), Path("run.txt"),
                                             PoseRequest(count=30)))
    # InputError here, before anything opens or moves: the request is checked first
    while not session.join(0.1):
        session.snapshot()                       # SessionSnapshot: phase, and the run's RunSnapshot
        for event in drain(session.events): ...  # SessionEvent: PHASE, NOTICE, SKIPPED, SAMPLE, MOVED, ...
    session.outcome()                            # SamplingOutcome: samples, bad reads, error, ...
    session.stop()                               # any time: the motion freezes within one cycle

opens the cell, moves to the calibration position, reads the distance
bias there, plans the poses (random ones, or those of a pose file) and runs
them, then closes the cell. The same steps are here one by one for a front
end that lets the operator take them (the Sampling screen's Generate and
Move): `check_poses`, `plan_move`, `plan_samples` (both plain functions of
a profile and a `RobotPosition`, so they run in a planner's process too),
`planecal_core.sampling.measure_distance_bias` and `run_plan`.
"""

from __future__ import annotations

import math
import queue
import threading
from collections import Counter
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING, TypeVar

from ..errors import DeviceError, InputError
from ..hal import CYCLE, REPLY_TIMEOUT, Cell, CellSpec, open_cell
from ..samples import PoseSet, SampleWriter, load_poses, load_samples
from ..sampling import (
    Plan,
    PlanKind,
    RobotPosition,
    RunEventKind,
    RunSnapshot,
    SampleRow,
    SamplingRun,
    check_fixed_distance,
    check_pose_count,
    measure_distance_bias,
    parse_planes,
    plan_path,
    robot_position,
    run_plan,
)
from ..truth import CellTruth

if TYPE_CHECKING:
    from ..profile import Profile

#: Said before the robot first moves.
SAFETY = ("The robot moves now. The teach pendant's enabling switch is the safety device, not this program: "
          "release it to stop. Ctrl-C stops the path within one cycle.")
#: The longest motion cycle a request may ask for, s (the real cell's is `CYCLE`; shorter ones only
#: against a simulation, `Motion` checks).
MAX_PERIOD = 1.0
#: How often the session looks at a run it follows, s.
FOLLOW_PERIOD = 0.05

#: A random-pose seed: an integer, integers (numpy's seed sequence), or None for fresh entropy.
Seed = int | tuple[int, ...] | None

E = TypeVar("E")


def drain(events: queue.Queue[E]) -> Iterator[E]:
    """The events queued so far (a run's or a session's), oldest first, without waiting for more."""
    while True:
        try:
            yield events.get_nowait()
        except queue.Empty:
            return


@dataclass(frozen=True)
class PoseRequest:
    """Which poses to sample.

    Attributes
    ----------
    count : int, optional
        Random poses: samples per plane.
    poses : Path, optional
        Instead, the poses of a pose file (``q1 .. q6 plane``, e.g.
        ``planecal plan``'s), visited in order.
    fixed_distance_mm : float
        Random poses at this distance; 0 for a random one each.
    random_orientation : bool
        Random poses tilt the beam within the profile's cone; False keeps it
        perpendicular to the plate.
    planes : str
        ``all`` or plate numbers such as ``1,3``: visited in turn (of a pose
        file: whose poses are visited).
    seed : int or tuple of int, optional
        Of the random poses.
    """

    count: int | None = None
    poses: Path | None = None
    fixed_distance_mm: float = 0.0
    random_orientation: bool = True
    planes: str = "all"
    seed: Seed = None


@dataclass(frozen=True, eq=False)
class CheckedPoses:
    """A `PoseRequest` checked against a profile.

    Attributes
    ----------
    request : PoseRequest
    planes : tuple of int
        0-based plates visited.
    given : PoseSet or None
        The pose file's poses; None for random poses.
    """

    request: PoseRequest
    planes: tuple[int, ...]
    given: PoseSet | None = None

    @property
    def wanted(self) -> int:
        """Samples the request asks for in all."""
        if self.given is None:
            return (self.request.count or 0) * len(self.planes)
        return int(sum(k in self.planes for k in self.given.planes))

    @property
    def warnings(self) -> tuple[str, ...]:
        """The pose file's (rows it left out, each naming its line)."""
        return () if self.given is None else tuple(self.given.warnings)


def check_poses(profile: Profile, request: PoseRequest) -> CheckedPoses:
    """Check `request` against `profile` and load its pose file.

    Raises
    ------
    InputError
        Plates the profile lacks, random-pose options with a pose file, a pose
        file that cannot be read or has no pose on the plates, no count, or
        a fixed distance outside the sensor's range.
    """
    planes = parse_planes(request.planes, len(profile.planes))
    if request.poses is None:
        check_pose_count(request.count, len(planes))
        check_fixed_distance(profile, request.fixed_distance_mm)
        return CheckedPoses(request, tuple(planes))
    if request.seed is not None:
        raise InputError("--seed chooses random poses; it does not apply to --poses")
    if request.fixed_distance_mm or not request.random_orientation:
        raise InputError("--fixed-distance and --perpendicular shape random poses; they do not apply to --poses")
    given = load_poses(request.poses, profile)
    if not any(k in planes for k in given.planes):
        raise InputError(f"{request.poses}: no pose on plane {request.planes}")
    return CheckedPoses(request, tuple(planes), given)


def plan_move(profile: Profile, position: RobotPosition, kind: PlanKind, seed: Seed = None) -> Plan:
    """The path to the home or the calibration position (`planecal_core.sampling.plan_path`).

    Raises
    ------
    PlanningError
        The path collides.
    """
    return plan_path(profile, position, kind, seed=seed)


def plan_samples(profile: Profile, position: RobotPosition, poses: CheckedPoses, skip: int = 0,
                 bias_mm: float = 0.0) -> Plan:
    """The sampling path of `poses` from `position`.

    Parameters
    ----------
    profile : Profile
    position : RobotPosition
    poses : CheckedPoses
    skip : int
        Samples already in a resumed file.
    bias_mm : float
        Measured minus nominal distance at the calibration position
        (`planecal_core.sampling.measure_distance_bias`); 0 when not read.

    Raises
    ------
    InputError
        A distance outside the sensor's range.
    PlanningError
        Too few poses found, or none of the given ones reachable.
    """
    r = poses.request
    if poses.given is None:
        return plan_path(profile, position, PlanKind.SAMPLES, count=r.count or 0,
                         fixed_distance_mm=r.fixed_distance_mm, random_orientation=r.random_orientation,
                         planes=list(poses.planes), seed=r.seed, skip=skip, distance_bias_mm=bias_mm)
    return plan_path(profile, position, PlanKind.POSES, planes=list(poses.planes), skip=skip,
                     distance_bias_mm=bias_mm, poses=(poses.given.counts, poses.given.planes))


def skipped_poses(plan: Plan, poses: CheckedPoses) -> tuple[list[str], str]:
    """What a sampling plan left out.

    Returns
    -------
    lines : list of str
        One per given pose left out, naming its file line and why.
    summary : str
        The counts, as a phrase.
    """
    if poses.given is None:
        return [], f"{plan.rejected} poses rejected by the collision check"
    given = poses.given
    lines = [f"{given.where(s.index)}: pose skipped: {s.reason}" for s in plan.skipped]
    return lines, (f"{len(plan.skipped)} poses skipped ({plan.rejected} rejected by the collision check, "
                   f"{plan.unreachable} beyond the joint limits)")


#: A plate whose bad reads are more than this share of the poses planned on it is warned about: its
#: samples no longer spread as planned (the laser out of range there, a plate moved or dirty).
PLATE_LOSS_WARNING = 0.2


@dataclass(frozen=True)
class PlateTally:
    """A run's samples and bad reads on one plate, against the poses its plan has there.

    Attributes
    ----------
    plate : int
        1-based.
    planned : int
        Poses of the plan on the plate.
    samples, bad_reads : int
        Taken so far.
    """

    plate: int
    planned: int
    samples: int = 0
    bad_reads: int = 0

    @property
    def lossy(self) -> bool:
        """More than `PLATE_LOSS_WARNING` of the plate's planned poses were bad reads."""
        return self.bad_reads > PLATE_LOSS_WARNING * self.planned

    def warning(self) -> str:
        """One sentence on a `lossy` plate ("" otherwise)."""
        if not self.lossy:
            return ""
        return (f"plate {self.plate}: {self.bad_reads} of its {self.planned} poses bad reads (more than "
                f"{PLATE_LOSS_WARNING:.0%}): check the laser's range there")


def plate_tallies(plan: Plan, rows: Iterable[SampleRow]) -> tuple[PlateTally, ...]:
    """Samples and bad reads per plate of a sampling run's `rows`, one `PlateTally` per plate the plan visits.

    Parameters
    ----------
    plan : Plan
        The run's plan (its targets name their plates).
    rows : iterable of SampleRow
        The run's samples so far (its ``SAMPLE`` events' rows).

    Returns
    -------
    tuple of PlateTally
        By plate number.
    """
    planned = Counter(t.plane + 1 for t in plan.targets if t.plane is not None)
    samples: Counter[int] = Counter()
    bad: Counter[int] = Counter()
    for row in rows:
        (bad if row.distance_mm is None else samples)[row.plane] += 1
    return tuple(PlateTally(k, planned[k], samples[k], bad[k]) for k in sorted(planned))


def simulated_truth(cell: Cell) -> CellTruth | None:
    """The hidden truth of a simulated cell (None for a real one)."""
    truth = getattr(cell.sim, "truth", None)
    return truth if isinstance(truth, CellTruth) else None


@dataclass(frozen=True, eq=False)
class SamplingRequest:
    """A sampling run: which cell, which poses, which file.

    Attributes
    ----------
    profile : Profile
    cell : CellSpec
    out : Path
        The sample file (text, or ``.csv``).
    poses : PoseRequest
    resume : bool
        Continue an interrupted `out` up to the count per plane, or with the
        rest of the pose file.
    period : float
        The motion loop's cycle, s (10 ms; shorter only for a simulation).
    reply_timeout : float
        s of silence from the robot that stop the motion.
    comments : tuple of str
        Header comments of a new file.
    """

    profile: Profile
    cell: CellSpec
    out: Path
    poses: PoseRequest
    resume: bool = False
    period: float = CYCLE
    reply_timeout: float = REPLY_TIMEOUT
    comments: tuple[str, ...] = ()


@dataclass(frozen=True, eq=False)
class SamplingCheck:
    """A `SamplingRequest` checked, before anything moves.

    It holds the sample file open and locked (`writer`) until the session
    that runs it ends, or `close`: no other run can write into the file
    meanwhile.

    Attributes
    ----------
    request : SamplingRequest
    poses : CheckedPoses
    skip : int
        Samples (bad reads included) already in a resumed file, counted
        after a torn last line was cut.
    writer : SampleWriter or None
        The file, open and locked until `close` (a check runs once).
    """

    request: SamplingRequest
    poses: CheckedPoses
    skip: int = 0
    writer: SampleWriter | None = None

    @property
    def complete(self) -> bool:
        """The file already holds every sample asked for."""
        return self.skip >= self.poses.wanted

    @property
    def warnings(self) -> tuple[str, ...]:
        """The pose file's, and what resuming did to the file (a torn last line cut)."""
        return self.poses.warnings + tuple(self.writer.warnings if self.writer is not None else ())

    def close(self) -> None:
        """Release the file (a session does when it ends); safe to call twice."""
        if self.writer is not None:
            self.writer.close()

    def __enter__(self) -> SamplingCheck:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _check_seed(seed: Seed) -> None:
    values = seed if isinstance(seed, tuple) else (seed,)
    if any(v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < 0) for v in values):
        raise InputError(f"seed: expected a whole number >= 0, got {seed!r}")


def _check_timing(request: SamplingRequest) -> None:
    if not (math.isfinite(request.period) and 0 < request.period <= MAX_PERIOD):
        raise InputError(f"cycle: expected a period above 0 and at most {MAX_PERIOD * 1e3:g} ms, got "
                         f"{request.period * 1e3:g} ms")
    if not (math.isfinite(request.reply_timeout) and request.reply_timeout > 0):
        raise InputError(f"reply timeout: expected a positive number of seconds, got {request.reply_timeout!r}")


def check_sampling(request: SamplingRequest) -> SamplingCheck:
    """Check a request, all of it, before anything opens or moves.

    Its poses and seed, its timing, and its file: the folder exists, the file
    can be written, is new (or, resumed, is a sample file: a torn last line is
    cut) and no other run writes into it. The check holds the file locked:
    run it (`start_sampling`) or `SamplingCheck.close` it.

    Raises
    ------
    InputError
        A sensor that is not a laser, bad poses (`check_poses`), a negative seed, a cycle or reply timeout
        that is not a positive time, a missing folder, a file that cannot be
        written, an existing file without `resume`, a resumed file that is not
        a sample file or has planes the profile lacks, or a file another run
        is writing.
    """
    kind = request.profile.measurement_kind
    if not kind.reads_distance:
        raise InputError(f"{request.profile.path or request.profile.name}: sensor.kind: a sampling run reads a laser, "
                         f"the profile's sensor is a {kind.key}; record its touches as a probe's sample file "
                         "(q1_deg .. q6_deg plane), or simulate them with planecal simulate")
    _check_seed(request.poses.seed)
    _check_timing(request)
    poses = check_poses(request.profile, request.poses)
    writer = SampleWriter(request.out, resume=request.resume, comments=request.comments)
    try:
        if writer.rows_before:
            _check_planes(request, writer)
    except BaseException:
        writer.close()
        raise
    return SamplingCheck(request, poses, writer.rows_before, writer)


def _check_planes(request: SamplingRequest, writer: SampleWriter) -> None:
    """A resumed file's planes are the profile's."""
    n_planes = len(request.profile.planes)
    existing = load_samples(request.out)
    beyond = [(row, plane) for row, plane in zip(existing.rows, existing.planes) if plane >= n_planes]
    if beyond:
        row, plane = beyond[0]
        raise InputError(f"{request.out}: data row {row}: plane {plane + 1}, but the profile has {n_planes} "
                         "plane(s)")


class SessionPhase(StrEnum):
    """What a sampling session is doing; the motion phases' values name their progress."""

    OPENING = "opening the cell"
    CALIBRATION = "to calibration position"
    BIAS = "reading the distance bias"
    PLANNING = "planning"
    SAMPLING = "sampling"
    FINISHED = "finished"


#: The phases in which the robot follows a plan.
MOTION = (SessionPhase.CALIBRATION, SessionPhase.SAMPLING)


class SessionEventKind(StrEnum):
    """What a `SessionEvent` tells."""

    PHASE = "phase"
    NOTICE = "notice"
    SKIPPED = "skipped"
    SAMPLE = "sample"
    MOVED = "moved"
    FINISHED = "finished"


@dataclass(frozen=True)
class SessionEvent:
    """One thing a session tells its caller.

    ``kind`` is ``PHASE`` (`phase` began), ``NOTICE`` (`text` for the
    operator: the safety notice, the plan), ``SKIPPED`` (`text`: a given pose
    left out, by its file line), ``SAMPLE`` (`row` written), ``MOVED`` (the
    run of motion phase `phase` ended: `snapshot` is its last) or
    ``FINISHED`` (the session ended: see `SamplingSession.outcome`).
    """

    kind: SessionEventKind
    phase: SessionPhase
    text: str | None = None
    row: SampleRow | None = None
    snapshot: RunSnapshot | None = None


@dataclass(frozen=True)
class SessionSnapshot:
    """What a session is doing, polled at about 10 Hz.

    Attributes
    ----------
    phase : SessionPhase
    run : RunSnapshot or None
        The run of a motion phase (to the calibration position, sampling); None in the others.
    """

    phase: SessionPhase
    run: RunSnapshot | None = None


@dataclass(frozen=True)
class SamplingOutcome:
    """How a sampling session ended.

    Attributes
    ----------
    out : Path
    skip : int
        Samples already in the file before.
    sampled : bool
        The sampling run started (`samples` and `bad_reads` count what it wrote).
    samples, bad_reads : int
    skipped : str
        The plan's poses left out, as a phrase (empty before planning).
    nothing_to_do : bool
        The resumed file already held every pose the plan could visit.
    stopped : bool
        Ended by `SamplingSession.stop`.
    error : Exception or None
        What ended the session early: a device fault, a plan that cannot be
        made (a `PlanecalError`), or a bug.
    """

    out: Path
    skip: int
    sampled: bool = False
    samples: int = 0
    bad_reads: int = 0
    skipped: str = ""
    nothing_to_do: bool = False
    stopped: bool = False
    error: Exception | None = None


class SamplingSession:
    """The ``planecal sample`` sequence of one checked request, in a thread (`start_sampling`).

    Parameters
    ----------
    check : SamplingCheck

    Attributes
    ----------
    check : SamplingCheck
    phase : SessionPhase
    events : queue.Queue of SessionEvent
    cell : Cell or None
        The cell, once open (closed again when the session ends).
    """

    def __init__(self, check: SamplingCheck) -> None:
        self.check = check
        self.phase = SessionPhase.OPENING
        self.events: queue.Queue[SessionEvent] = queue.Queue()
        self.cell: Cell | None = None
        self._run: SamplingRun | None = None
        self._sampled: RunSnapshot | None = None  # the sampling run's last snapshot
        self._skipped = ""
        self._nothing_to_do = False
        self._error: Exception | None = None
        self._stop = threading.Event()
        self._finished = threading.Event()
        # Held while a run starts, so that stop() sees every run that moves.
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._main, name="sampling-session", daemon=True)

    # --- the caller's side ---------------------------------------------------

    def start(self) -> SamplingSession:
        self._thread.start()
        return self

    def snapshot(self) -> SessionSnapshot:
        """The phase, and the run of a motion phase."""
        with self._lock:
            phase, run = self.phase, self._run
        return SessionSnapshot(phase, run.snapshot() if phase in MOTION and run is not None else None)

    def stop(self) -> None:
        """Freeze the motion within one cycle and end the session; safe to call any time, and twice."""
        self._stop.set()
        with self._lock:
            run = self._run
        if run is not None:
            run.stop()

    def join(self, timeout: float | None = None) -> bool:
        """True once the session has ended (and the cell is closed)."""
        return self._finished.wait(timeout)

    @property
    def finished(self) -> bool:
        return self._finished.is_set()

    def outcome(self) -> SamplingOutcome:
        """How the session ended; call it once `join` says so.

        Raises
        ------
        RuntimeError
            The session has not ended yet.
        """
        if not self.finished:
            raise RuntimeError("the sampling session has not ended yet")
        snap = self._sampled
        return SamplingOutcome(
            out=self.check.request.out, skip=self.check.skip, sampled=snap is not None,
            samples=0 if snap is None else snap.samples, bad_reads=0 if snap is None else snap.bad_reads,
            skipped=self._skipped, nothing_to_do=self._nothing_to_do, stopped=self._stop.is_set(),
            error=self._error)

    # --- the session's thread -------------------------------------------------

    def _tell(self, kind: SessionEventKind, text: str | None = None, row: SampleRow | None = None,
              snapshot: RunSnapshot | None = None) -> None:
        self.events.put(SessionEvent(kind, self.phase, text, row, snapshot))

    def _enter(self, phase: SessionPhase) -> None:
        with self._lock:
            self.phase = phase
        self._tell(SessionEventKind.PHASE)

    def _main(self) -> None:
        try:
            self._sequence()
        except Exception as exc:  # a device, a plan or a bug: the caller is told, the cell is closed
            self._error = exc
        finally:
            self.check.close()
            with self._lock:
                self.phase = SessionPhase.FINISHED
            self._finished.set()
            self._tell(SessionEventKind.FINISHED)

    def _sequence(self) -> None:
        request, check = self.check.request, self.check
        profile = request.profile
        cell = self.cell = open_cell(profile, request.cell, period=request.period,
                                     reply_timeout=request.reply_timeout)
        try:
            move = plan_move(profile, robot_position(cell), PlanKind.CALIBRATION)
            self._tell(SessionEventKind.NOTICE, SAFETY)
            if not self._follow(SessionPhase.CALIBRATION, cell, move):
                return
            self._enter(SessionPhase.BIAS)
            bias = measure_distance_bias(cell)
            if self._stop.is_set():
                return
            self._enter(SessionPhase.PLANNING)
            plan = plan_samples(profile, robot_position(cell), check.poses, check.skip, bias)
            lines, self._skipped = skipped_poses(plan, check.poses)
            for line in lines:
                self._tell(SessionEventKind.SKIPPED, line)
            if not len(plan):
                self._nothing_to_do = True
                return
            self._tell(SessionEventKind.NOTICE,
                       f"{len(plan)} poses, {plan.via_points} messages, about {plan.duration_s:.0f} s (readings "
                       f"{bias:+.1f} mm off the nominal model at the calibration position)")
            self._follow(SessionPhase.SAMPLING, cell, plan, out=check.writer)
        finally:
            cell.close()

    def _follow(self, phase: SessionPhase, cell: Cell, plan: Plan, out: SampleWriter | None = None) -> bool:
        """Run `plan` to its end; False when stopped.

        Raises
        ------
        DeviceError
            The run's fault.
        """
        with self._lock:
            if self._stop.is_set():
                return False
            run = run_plan(cell, plan, out)
            self.phase, self._run = phase, run
        self._tell(SessionEventKind.PHASE)
        while not run.join(FOLLOW_PERIOD):
            self._forward(run)
        self._forward(run)
        snap = run.snapshot()
        if plan.reads_laser:
            self._sampled = snap
        self._tell(SessionEventKind.MOVED, snapshot=snap)
        if snap.fault:
            raise cell.fault or DeviceError(snap.fault)
        return not snap.stopped

    def _forward(self, run: SamplingRun) -> None:
        """Pass on the samples the run has written."""
        for event in drain(run.events):
            if event.kind is RunEventKind.SAMPLE:
                self._tell(SessionEventKind.SAMPLE, row=event.row)


def start_sampling(request: SamplingRequest, checked: SamplingCheck | None = None) -> SamplingSession:
    """Check `request` (unless `checked` is its check) and start its session.

    Returns
    -------
    SamplingSession
        Running; poll or `join` it. A request whose file is already complete
        (`SamplingCheck.complete`) still opens the cell and plans: check
        first to avoid that.

    Raises
    ------
    InputError
        A request that cannot be run (nothing has opened or moved).
    ValueError
        `checked` is another request's check.
    """
    if checked is not None and checked.request is not request:
        raise ValueError("the check given was made of another request")
    return SamplingSession(check_sampling(request) if checked is None else checked).start()


__all__ = ["MOTION", "PLATE_LOSS_WARNING", "SAFETY", "CheckedPoses", "PlateTally", "PoseRequest", "SamplingCheck",
           "SamplingOutcome", "SamplingRequest", "SamplingSession", "SessionEvent", "SessionEventKind", "SessionPhase",
           "SessionSnapshot", "check_poses", "check_sampling", "drain", "plan_move", "plan_samples", "plate_tallies",
           "simulated_truth", "skipped_poses", "start_sampling"]
