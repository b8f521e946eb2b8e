"""Running a plan on an open cell, in the hardware layer's own thread.

`SamplingRun` feeds each target's path to the cell's motion loop, waits for
the dwell, takes a stable laser read, and appends the sample to the file
(flushed to disk) before going on. The UI polls `snapshot()` and drains
`events`; `stop()` freezes the motion within one cycle. A device fault stops
the motion (the motion loop holds the last delta) and ends the run with its
message; every sample taken so far stays in the file.
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Iterable
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path
from typing import TypedDict, Unpack

import numpy as np
from numpy.typing import NDArray

from ..errors import DeviceError, InputError, PlanecalError, PlanningError
from ..hal.cell import Cell, ConnectionState
from ..hal.faults import CellClosed
from ..samples import SampleWriter
from .laser_read import ReadReason, stable_read
from .planner import Plan, PlanTarget

#: How often the run looks at the laser while the robot moves, s.
WATCH_PERIOD = 0.05


@dataclass(frozen=True)
class SampleRow:
    """One sample as written to the file.

    Attributes
    ----------
    index : int
        1-based sample number of this run.
    counts : ndarray, shape (6,), int64
    distance_mm : float or None
        None for a bad read (written as ``Dm = 0``).
    plane : int
        1-based.
    """

    index: int
    counts: NDArray[np.int64]
    distance_mm: float | None
    plane: int


class RunEventKind(StrEnum):
    """What a `RunEvent` tells."""

    SAMPLE = "sample"
    FAULT = "fault"
    DONE = "done"


class RunPhase(StrEnum):
    """What a run is doing."""

    MOVING = "moving"
    READING = "reading"
    FINISHED = "finished"


@dataclass(frozen=True)
class RunEvent:
    """``kind`` is `RunEventKind.SAMPLE` (with `row`), ``FAULT`` (with `message`) or ``DONE``."""

    kind: RunEventKind
    row: SampleRow | None = None
    message: str | None = None


@dataclass(frozen=True)
class RunSnapshot:
    """What the UI shows of a run, polled at about 10 Hz.

    Attributes
    ----------
    reference, current : ndarray, shape (6,), int64, or None
        Encoder counts.
    joints : ndarray, shape (6,) or None
        rad.
    laser_mm : float or None
        The last reading.
    connection : ConnectionState
    done, total : int
        Targets reached of the plan's.
    eta_s : float
        Estimated time left, s.
    samples, bad_reads : int
        Written by this run.
    fault : str or None
    finished : bool
    stopped : bool
        Ended by `stop()`.
    phase : RunPhase
    """

    reference: NDArray[np.int64] | None
    current: NDArray[np.int64] | None
    joints: NDArray[np.float64] | None
    laser_mm: float | None
    connection: ConnectionState
    done: int
    total: int
    eta_s: float
    samples: int
    bad_reads: int
    fault: str | None
    finished: bool
    stopped: bool
    phase: RunPhase


class SamplingRun:
    """One plan being run.

    Parameters
    ----------
    cell : Cell
    plan : Plan
    out : str, Path or SampleWriter, optional
        Sample file, or a writer already open on it (its file checked and
        locked before anything moved; the run closes it); required when the
        plan reads the laser.
    resume : bool
        Append to an existing `out` (a path).
    comments : list of str
        Header comments of a new file (a path).
    laser_period : float, optional
        s between stable-read readings (default the motion loop's cycle).

    Raises
    ------
    InputError
        A sampling plan without an output file, or a file `SampleWriter` refuses.
    PlanningError
        A plan made from another robot position.
    """

    def __init__(self, cell: Cell, plan: Plan, out: str | Path | SampleWriter | None = None, resume: bool = False,
                 comments: Iterable[str] = (), laser_period: float | None = None) -> None:
        if plan.reads_laser and out is None:
            raise InputError("a sampling plan needs an output file")
        if not np.array_equal(plan.start_delta, cell.motion.delta) or (
                cell.motion.status is not None and not np.array_equal(plan.reference, cell.motion.status.reference)):
            raise PlanningError("the plan was made from another robot position; generate it again")
        self.cell = cell
        self.plan = plan
        self.writer: SampleWriter | None = None
        if isinstance(out, SampleWriter):
            self.writer = out
        elif plan.reads_laser and out is not None:
            self.writer = SampleWriter(out, resume=resume, comments=comments)
        self.settings = cell.profile.sampling
        self.laser_period = cell.motion.period if laser_period is None else laser_period
        self.events: queue.Queue[RunEvent] = queue.Queue()
        self.done = 0
        self.samples = 0
        self.bad_reads = 0
        self.fault: str | None = None
        self.finished = False
        self.phase = RunPhase.MOVING
        self._stop = threading.Event()
        self._finished = threading.Event()
        self._remaining_rows = plan.via_points
        self._read_times: list[float] = []
        self._started: float | None = None
        self._thread = threading.Thread(target=self._run, name="sampling-run", daemon=True)

    # --- the UI's side ---------------------------------------------------

    def start(self) -> SamplingRun:
        self._started = time.monotonic()
        self._thread.start()
        return self

    def stop(self) -> None:
        """Freeze the commanded delta within one cycle and end the run."""
        self._stop.set()
        self.cell.motion.stop()

    def join(self, timeout: float | None = None) -> bool:
        """True once the run has finished."""
        return self._finished.wait(timeout)

    @property
    def stopped(self) -> bool:
        return self._stop.is_set()

    def eta_s(self) -> float:
        """Estimated time left, s."""
        period = self.cell.motion.period
        rows = self._remaining_rows - (len(self.plan.segments[self.done]) - self.cell.motion.remaining
                                       if self.phase == RunPhase.MOVING and self.done < len(self.plan) else 0)
        left = len(self.plan) - self.done
        read = float(np.mean(self._read_times)) if self._read_times else self.plan.read_s
        return max(0.0, rows * period + (left * read if self.plan.reads_laser else 0.0))

    def snapshot(self) -> RunSnapshot:
        """The current `RunSnapshot`."""
        status = self.cell.status()
        return RunSnapshot(
            reference=status.reference, current=status.current, joints=status.joints, laser_mm=status.laser_mm,
            connection=status.connection, done=self.done, total=len(self.plan),
            eta_s=0.0 if self.finished else self.eta_s(), samples=self.samples, bad_reads=self.bad_reads,
            fault=self.fault, finished=self.finished, stopped=self.stopped, phase=self.phase,
        )

    # --- the run's thread ---------------------------------------------------

    def _check(self) -> None:
        fault = self.cell.fault
        if fault is not None:
            raise fault

    def _move(self, segment: NDArray[np.int64]) -> bool:
        motion = self.cell.motion
        motion.follow(segment)
        next_watch = time.monotonic()
        while not motion.wait_idle(WATCH_PERIOD / 5):
            self._check()
            if self._stop.is_set():
                return False
            if time.monotonic() >= next_watch:
                # Watching the laser while moving: its loss stops the motion at once.
                self.cell.read_laser()
                next_watch += WATCH_PERIOD
        self._check()
        if self._stop.is_set():
            return False
        if self.cell.closed:
            raise CellClosed("cell closed during the run; motion stopped")
        if not np.array_equal(motion.delta, segment[-1]):
            raise DeviceError("motion stopped before the pose was reached")
        return True

    def _read(self, target: PlanTarget) -> SampleRow | None:
        started = time.monotonic()
        s = self.settings
        result = stable_read(self.cell.read_laser, self.laser_period, s.buffer_size, s.stable_spread_mm,
                             s.max_out_of_range, should_stop=self._stop.is_set)
        self._check()
        if result.reason == ReadReason.STOPPED:
            return None
        self._read_times.append(time.monotonic() - started)
        status = self.cell.motion.status
        # A started motion loop has had the robot's answer; a plan that reads has
        # an output file and a plane for every target.
        assert status is not None and self.writer is not None and target.plane is not None
        counts = status.current.copy()
        row = SampleRow(self.samples + self.bad_reads + 1, counts, result.distance_mm, target.plane + 1)
        self.writer.append(counts, result.distance_mm, target.plane + 1)
        if result.bad:
            self.bad_reads += 1
        else:
            self.samples += 1
        return row

    def _run(self) -> None:
        try:
            for target, segment in zip(self.plan.targets, self.plan.segments):
                self.phase = RunPhase.MOVING
                if not self._move(segment):
                    break
                self._remaining_rows -= len(segment)
                if self.plan.reads_laser:
                    self.phase = RunPhase.READING
                    row = self._read(target)
                    if row is None:
                        break
                    self.events.put(RunEvent(RunEventKind.SAMPLE, row=row))
                self.done += 1
        except PlanecalError as exc:
            self.cell.motion.stop()
            self.fault = str(exc)
            self.events.put(RunEvent(RunEventKind.FAULT, message=self.fault))
        except Exception as exc:  # a bug must still stop the robot and reach the UI
            self.cell.motion.stop()
            self.fault = f"internal error: {exc!r}"
            self.events.put(RunEvent(RunEventKind.FAULT, message=self.fault))
        finally:
            if self.writer is not None:
                self.writer.close()
            self.phase = RunPhase.FINISHED
            self.finished = True
            self.events.put(RunEvent(RunEventKind.DONE, message=self.fault))
            self._finished.set()


class RunOptions(TypedDict, total=False):
    """`SamplingRun`'s keywords after `out`, for `run_plan`."""

    resume: bool
    comments: Iterable[str]
    laser_period: float | None


def run_plan(cell: Cell, plan: Plan, out: str | Path | SampleWriter | None = None,
             **options: Unpack[RunOptions]) -> SamplingRun:
    """Start a `SamplingRun` of `plan` on `cell` and return it; `options` as `SamplingRun`'s."""
    return SamplingRun(cell, plan, out, **options).start()


__all__ = ["RunEvent", "RunEventKind", "RunOptions", "RunPhase", "RunSnapshot", "SampleRow", "SamplingRun", "run_plan"]
