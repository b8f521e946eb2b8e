"""What the screens share: the profile in use, the cell, the last sample file.

The screens read and set these; the work itself is planecal_core's.
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import TypeVar

from planecal_core import CellTruth, DeviceError, PlanecalError, Profile, load_profile, profile_search
from planecal_core.hal import CYCLE, REPLY_TIMEOUT, Cell, CellSpec, open_cell
from planecal_core.sampling import Plan, PlanKind, RobotPosition, SamplingRun, robot_position
from planecal_core.sim.backend import SimSpec
from planecal_core.spawning import real_stderr
from planecal_core.workflows import Analysis, CalibrationOutcome, CheckedPoses, plan_move, plan_samples
from planecal_core.workflows.sampling import Seed

P = TypeVar("P")

#: The simulated robot answers from a thread of this process, which a busy
#: machine or a redrawing screen can keep from running for longer than the
#: real RT system's 100 ms; this longer timeout keeps such pauses from
#: faulting the demo, while a silenced simulation still faults.
SIM_REPLY_TIMEOUT = 1.0
#: How the packaged profiles' folder is shown: where it is depends on the installation.
PACKAGED = "installed with planecal"


def shown(path: Path | str) -> str:
    """`path` as the operator reads it: a packaged profile by name, absolute ones under the home folder as ``~/...``."""
    path = Path(path)
    if profile_search.is_packaged(path):
        relative = path.resolve().relative_to(profile_search.packaged_dir().resolve())
        return PACKAGED if relative == Path(".") else f"{relative.with_suffix('')} ({PACKAGED})"
    if path.is_absolute() and path.is_relative_to(Path.home()):
        return str(Path("~") / path.relative_to(Path.home()))
    return str(path)


@dataclass
class ProfileEntry:
    """A profile file found in a profile folder, loaded or with its error."""

    path: Path
    profile: Profile | None = None
    error: str = ""

    @property
    def title(self) -> str:
        """The profile's robot, or why it cannot be used."""
        return self.profile.name if self.profile is not None else "(cannot be loaded)"


def find_profiles(dirs: list[Path]) -> list[ProfileEntry]:
    """Every ``*.toml`` in `dirs`, in order, each loaded (or its error kept).

    Parameters
    ----------
    dirs : list of Path

    Returns
    -------
    list of ProfileEntry
    """
    entries: list[ProfileEntry] = []
    for folder in dirs:
        if not folder.is_dir():
            continue
        for path in sorted(folder.glob(f"*{profile_search.PROFILE_SUFFIX}")):
            try:
                entries.append(ProfileEntry(path, load_profile(path)))
            except PlanecalError as exc:
                entries.append(ProfileEntry(path, error=str(exc)))
    return entries


@dataclass(frozen=True)
class CellChoice:
    """Which cell the sampling connects to, and how.

    Attributes
    ----------
    spec : CellSpec
        The simulated cell (`SimSpec`, its seed fixing the hidden truth) or
        the RT system and the laser's port, see `planecal_core.hal.CellSpec`.
    period : float
        The motion loop's cycle, s: 10 ms; shorter only for the simulated
        cell or an emulator on loopback (fast tests).
    timeout : float or None
        s of silence from the robot that stop the motion; None for the real
        RT system's 100 ms, or `SIM_REPLY_TIMEOUT` for the simulated cell.
    pose_seed : int or None
        Seeds the random poses of every plan, so that a run can be repeated;
        None: the simulated cell's seed, or random on the real cell.
    """

    spec: CellSpec = field(default_factory=lambda: CellSpec(SimSpec(0)))
    period: float = CYCLE
    timeout: float | None = None
    pose_seed: int | None = None

    @property
    def reply_timeout(self) -> float:
        """s of silence from the robot that stop the motion."""
        if self.timeout is not None:
            return self.timeout
        return SIM_REPLY_TIMEOUT if self.simulated else REPLY_TIMEOUT

    @property
    def simulated(self) -> bool:
        """The simulated cell (not the real RT system)."""
        return isinstance(self.spec.robot, SimSpec)

    @property
    def seed(self) -> int | None:
        """The simulated cell's seed (None for the real cell or an unseeded simulation)."""
        robot = self.spec.robot
        return robot.seed if isinstance(robot, SimSpec) else None

    @property
    def plan_seed(self) -> int | None:
        """Seed of the random poses: `pose_seed`, else the simulated cell's, else None."""
        return self.seed if self.pose_seed is None else self.pose_seed

    def describe(self) -> str:
        """The cell in a few words, for the header and the messages."""
        if self.simulated:
            return f"simulated cell (seed {'random' if self.seed is None else self.seed})"
        laser = "its own laser" if self.spec.laser is None else self.spec.laser.name
        return f"real cell: RT system {self.spec.robot.name}, laser on {laser}"

    def open(self, profile: Profile) -> Cell:
        """Open the cell for `profile` (`planecal_core.hal.open_cell`).

        Raises
        ------
        InputError, DeviceError
        """
        return open_cell(profile, self.spec, period=self.period, reply_timeout=self.reply_timeout)


@dataclass
class Session:
    """State shared by the screens of one app.

    Attributes
    ----------
    profile : Profile or None
    cell : CellChoice
    profile_dirs : list of Path
        Folders the profile picker lists.
    save_dir : Path
        Where calibrated profiles go by default.
    sample_dir : Path
        Where sample files go by default.
    last_samples : Path or None
        The file sampled last, offered first when opening samples.
    link : Cell or None
        The open cell (the sampling screen opens it).
    run : SamplingRun or None
        The move or sampling under way.
    calibration : CalibrationOutcome or None
        The last successful optimization (the analysis screen's input).
    analysis : Analysis or None
        The last analysis of `calibration` (its subsets go into the report).
    truths : dict of Path to CellTruth
        The hidden truth of each file sampled on a simulated cell, by its
        resolved path (its report then has the accuracy and the gauge block).
    """

    profile: Profile | None = None
    cell: CellChoice = field(default_factory=CellChoice)
    profile_dirs: list[Path] = field(default_factory=profile_search.profile_dirs)
    save_dir: Path = field(default_factory=lambda: profile_search.config_dir() / "profiles")
    sample_dir: Path = field(default_factory=Path.cwd)
    last_samples: Path | None = None
    profile_generation: int = 0
    link: Cell | None = None
    run: SamplingRun | None = None
    calibration: CalibrationOutcome | None = None
    analysis: Analysis | None = None
    truths: dict[Path, CellTruth] = field(default_factory=dict)
    _planner: ProcessPoolExecutor | None = None

    def use_profile(self, profile: Profile | None) -> None:
        """Make `profile` the one in use; screens notice by `profile_generation`."""
        self.profile = profile
        self.profile_generation += 1

    @property
    def moving(self) -> bool:
        """A move or a sampling run is under way."""
        return self.run is not None and not self.run.finished

    def stop(self) -> None:
        """Stop any motion at once: the run's, or the cell's held delta."""
        if self.run is not None:
            self.run.stop()
        if self.link is not None:
            self.link.motion.stop()

    def disconnect(self) -> None:
        """Stop, then close the cell (safe to call twice)."""
        self.stop()
        link, self.link, self.run = self.link, None, None
        if link is not None:
            link.close()

    def close(self) -> None:
        """Stop and close everything: the cell, then the planner process."""
        self.disconnect()
        if self._planner is not None:
            self._planner.shutdown(cancel_futures=True)
            self._planner = None

    def plan_move(self, kind: PlanKind, seed: Seed = None) -> Plan:
        """`planecal_core.workflows.plan_move` from where the open cell's robot is (see `_in_planner`).

        Raises
        ------
        DeviceError
            No cell, or a faulted one.
        PlanningError
            From the planner.
        """
        return self._in_planner(plan_move, kind, seed)

    def plan_samples(self, poses: CheckedPoses, bias_mm: float = 0.0, skip: int = 0) -> Plan:
        """`planecal_core.workflows.plan_samples` from where the open cell's robot is (see `_in_planner`).

        `skip` samples are in the resumed file already.

        Raises
        ------
        DeviceError
            No cell, or a faulted one.
        InputError, PlanningError
            From the planner.
        """
        return self._in_planner(plan_samples, poses, skip, bias_mm)

    def _in_planner(self, step: Callable[..., P], *args: object) -> P:
        """``step(profile, position, *args)``, computed in a process of its own.

        Planning is up to seconds of numpy; in this process it would share
        the interpreter lock with the motion loop and the screen. The other
        process gets what the planner reads: the profile, the robot's
        `RobotPosition` and `args`. Blocks: call it from a worker thread.

        Raises
        ------
        DeviceError
            No cell, or a faulted one.
        """
        link = self.link
        if link is None:
            raise DeviceError("not connected to the cell")
        position: RobotPosition = robot_position(link)
        # Starting the pool starts processes that inherit stderr, which
        # Textual has replaced with a capture that has no file descriptor.
        with real_stderr():
            if self._planner is None:
                # spawn, not fork: this process has the motion loop's threads.
                self._planner = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"))
            future = self._planner.submit(step, link.profile, position, *args)
        return future.result()
