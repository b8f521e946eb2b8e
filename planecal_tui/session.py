"""What the screens share: the profile in use, the cell, the last sample file.

The screens read and set these; the work itself is planecal_core's.
"""

from __future__ import annotations

import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace

from planecal_core import DeviceError, PlanecalError, load_profile
from planecal_core.hal import CYCLE, REPLY_TIMEOUT, open_cell
from planecal_core.hal.motion_process import real_stderr
from planecal_core.sampling import plan_for_cell

PROFILE_SUFFIX = ".toml"
#: The simulated robot answers from a thread of this process, which a busy
#: machine or a redrawing screen can keep from running for longer than the
#: real RT system's 100 ms; this longer timeout keeps such pauses from
#: faulting the demo, while a silenced simulation still faults.
SIM_REPLY_TIMEOUT = 1.0


def config_dir():
    """The user's planecal folder: ``$XDG_CONFIG_HOME/planecal`` (``~/.config/planecal``)."""
    base = os.environ.get("XDG_CONFIG_HOME") or Path.home() / ".config"
    return Path(base) / "planecal"


def default_profile_dirs():
    """``profiles/`` of the working directory, then the user's config folder."""
    return [Path("profiles"), config_dir() / "profiles"]


def shown(path):
    """`path` as the operator reads it: absolute ones under the home folder as ``~/...``."""
    path = Path(path)
    if path.is_absolute() and path.is_relative_to(Path.home()):
        return str(Path("~") / path.relative_to(Path.home()))
    return str(path)


@dataclass
class ProfileEntry:
    """A profile file found in a profile folder, loaded or with its error."""

    path: Path
    profile: object = None
    error: str = ""

    @property
    def title(self):
        return self.profile.name if self.profile is not None else "(cannot be loaded)"


def find_profiles(dirs):
    """Every ``*.toml`` in `dirs`, in order, each loaded (or its error kept).

    Parameters
    ----------
    dirs : list of Path

    Returns
    -------
    list of ProfileEntry
    """
    entries = []
    for folder in dirs:
        if not folder.is_dir():
            continue
        for path in sorted(folder.glob(f"*{PROFILE_SUFFIX}")):
            try:
                entries.append(ProfileEntry(path, load_profile(path)))
            except PlanecalError as exc:
                entries.append(ProfileEntry(path, error=str(exc)))
    return entries


@dataclass(frozen=True)
class CellChoice:
    """Which cell the sampling connects to, as the hardware layer's strings.

    Attributes
    ----------
    robot : str
        ``sim:SEED`` (the simulated cell and its hidden truth) or
        ``udp://HOST:PORT?local_port=P`` (the RT system), see
        `planecal_core.hal.open_cell`.
    laser : str or None
        The laser's serial device or ``serial://DEVICE?baud=B``; None for the
        simulated laser.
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

    robot: str = "sim:0"
    laser: str | None = None
    period: float = CYCLE
    timeout: float | None = None
    pose_seed: int | None = None

    @property
    def reply_timeout(self):
        if self.timeout is not None:
            return self.timeout
        return SIM_REPLY_TIMEOUT if self.simulated else REPLY_TIMEOUT

    @property
    def simulated(self):
        return self.robot.startswith("sim")

    @property
    def seed(self):
        """The simulated cell's seed (None for the real cell or an unseeded simulation)."""
        text = self.robot.partition(":")[2]
        return int(text) if self.simulated and text else None

    @property
    def plan_seed(self):
        """Seed of the random poses: `pose_seed`, else the simulated cell's, else None."""
        return self.seed if self.pose_seed is None else self.pose_seed

    def describe(self):
        if self.simulated:
            return f"simulated cell (seed {'random' if self.seed is None else self.seed})"
        return f"real cell: RT system {self.robot}, laser on {self.laser}"

    def open(self, profile):
        """Open the cell for `profile` (`planecal_core.hal.open_cell`).

        Raises
        ------
        InputError, DeviceError
        """
        return open_cell(profile, robot=self.robot, laser=self.laser, period=self.period,
                         reply_timeout=self.reply_timeout)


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
    result : CalibrationResult or None
        The last successful optimization (the analysis screen's input).
    analysis : SubsetAnalysis or None
        The last subset analysis of `result` (goes into the report).
    """

    profile: object = None
    cell: CellChoice = field(default_factory=CellChoice)
    profile_dirs: list = field(default_factory=default_profile_dirs)
    save_dir: Path = field(default_factory=lambda: config_dir() / "profiles")
    sample_dir: Path = field(default_factory=Path.cwd)
    last_samples: Path | None = None
    profile_generation: int = 0
    link: object = None
    run: object = None
    result: object = None
    analysis: object = None
    _planner: object = None

    def use_profile(self, profile):
        """Make `profile` the one in use; screens notice by `profile_generation`."""
        self.profile = profile
        self.profile_generation += 1

    @property
    def moving(self):
        return self.run is not None and not self.run.finished

    def stop(self):
        """Stop any motion at once: the run's, or the cell's held delta."""
        if self.run is not None:
            self.run.stop()
        if self.link is not None:
            self.link.motion.stop()

    def disconnect(self):
        """Stop, then close the cell (safe to call twice)."""
        self.stop()
        link, self.link, self.run = self.link, None, None
        if link is not None:
            link.close()

    def close(self):
        """Stop and close everything: the cell, then the planner process."""
        self.disconnect()
        if self._planner is not None:
            self._planner.shutdown(cancel_futures=True)
            self._planner = None

    def plan(self, kind, **options):
        """`plan_for_cell` for the open cell, computed in a process of its own.

        Planning is up to seconds of numpy; in this process it would share
        the interpreter lock with the motion loop and the screen. The other
        process gets what the planner reads of the cell: its profile and
        where the robot is. Blocks: call it from a worker thread.

        Raises
        ------
        DeviceError
            No cell, or a faulted one.
        InputError
            From the planner.
        """
        link = self.link
        if link is None:
            raise DeviceError("not connected to the cell")
        if link.fault is not None:
            raise link.fault
        where = SimpleNamespace(
            profile=link.profile, fault=None,
            motion=SimpleNamespace(status=link.motion.status, delta=link.motion.delta.copy(), period=link.motion.period),
        )
        # Starting the pool starts processes that inherit stderr, which
        # Textual has replaced with a capture that has no file descriptor.
        with real_stderr():
            if self._planner is None:
                # spawn, not fork: this process has the motion loop's threads.
                self._planner = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"))
            future = self._planner.submit(plan_for_cell, where, kind, **options)
        return future.result()
