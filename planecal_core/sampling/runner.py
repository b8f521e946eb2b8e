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
from dataclasses import dataclass

import numpy as np

from ..errors import DeviceError, InputError, PlanecalError
from ..hal.faults import CellClosed
from ..samples import SampleWriter
from .laser_read import stable_read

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
    counts: np.ndarray
    distance_mm: float | None
    plane: int


@dataclass(frozen=True)
class RunEvent:
    """``kind`` is ``"sample"`` (with `row`), ``"fault"`` (with `message`) or ``"done"``."""

    kind: str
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
    connection : str
        ``"connected"``, ``"fault"`` or ``"closed"``.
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
    phase : str
        ``"moving"``, ``"reading"``, ``"finished"``.
    """

    reference: np.ndarray | None
    current: np.ndarray | None
    joints: np.ndarray | None
    laser_mm: float | None
    connection: str
    done: int
    total: int
    eta_s: float
    samples: int
    bad_reads: int
    fault: str | None
    finished: bool
    stopped: bool
    phase: str


class SamplingRun:
    """One plan being run.

    Parameters
    ----------
    cell : Cell
    plan : Plan
    out : str or Path, optional
        Sample file; required when the plan reads the laser.
    resume : bool
        Append to an existing `out`.
    comments : list of str
        Header comments of a new file.
    laser_period : float, optional
        s between stable-read readings (default the motion loop's cycle).
    """

    def __init__(self, cell, plan, out=None, resume=False, comments=(), laser_period=None):
        if plan.reads_laser and out is None:
            raise InputError("a sampling plan needs an output file")
        if not np.array_equal(plan.start_delta, cell.motion.delta) or (
                cell.motion.status is not None and not np.array_equal(plan.reference, cell.motion.status.reference)):
            raise InputError("the plan was made from another robot position; generate it again")
        self.cell = cell
        self.plan = plan
        self.writer = SampleWriter(out, resume=resume, comments=comments) if plan.reads_laser else None
        self.settings = cell.profile.sampling
        self.laser_period = cell.motion.period if laser_period is None else laser_period
        self.events = queue.Queue()
        self.done = 0
        self.samples = 0
        self.bad_reads = 0
        self.fault = None
        self.finished = False
        self.phase = "moving"
        self._stop = threading.Event()
        self._finished = threading.Event()
        self._remaining_rows = plan.via_points
        self._read_times = []
        self._started = None
        self._thread = threading.Thread(target=self._run, name="sampling-run", daemon=True)

    # --- the UI's side ---------------------------------------------------

    def start(self):
        self._started = time.monotonic()
        self._thread.start()
        return self

    def stop(self):
        """Freeze the commanded delta within one cycle and end the run."""
        self._stop.set()
        self.cell.motion.stop()

    def join(self, timeout=None):
        """True once the run has finished."""
        return self._finished.wait(timeout)

    @property
    def stopped(self):
        return self._stop.is_set()

    def eta_s(self):
        """Estimated time left, s."""
        period = self.cell.motion.period
        rows = self._remaining_rows - (len(self.plan.segments[self.done]) - self.cell.motion.remaining
                                       if self.phase == "moving" and self.done < len(self.plan) else 0)
        left = len(self.plan) - self.done
        read = np.mean(self._read_times) if self._read_times else self.plan.read_s
        return max(0.0, rows * period + (left * read if self.plan.reads_laser else 0.0))

    def snapshot(self):
        """The current `RunSnapshot`."""
        status = self.cell.status()
        return RunSnapshot(
            reference=status.reference, current=status.current, joints=status.joints, laser_mm=status.laser_mm,
            connection=status.connection, done=self.done, total=len(self.plan),
            eta_s=0.0 if self.finished else self.eta_s(), samples=self.samples, bad_reads=self.bad_reads,
            fault=self.fault, finished=self.finished, stopped=self.stopped, phase=self.phase,
        )

    # --- the run's thread ---------------------------------------------------

    def _check(self):
        fault = self.cell.fault
        if fault is not None:
            raise fault

    def _move(self, segment):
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

    def _read(self, target):
        started = time.monotonic()
        s = self.settings
        result = stable_read(self.cell.read_laser, self.laser_period, s.buffer_size, s.stable_spread_mm,
                             s.max_out_of_range, should_stop=self._stop.is_set)
        self._check()
        if result.reason == "stopped":
            return None
        self._read_times.append(time.monotonic() - started)
        counts = self.cell.motion.status.current.copy()
        row = SampleRow(self.samples + self.bad_reads + 1, counts, result.distance_mm, target.plane + 1)
        self.writer.append(counts, result.distance_mm, target.plane + 1)
        if result.bad:
            self.bad_reads += 1
        else:
            self.samples += 1
        return row

    def _run(self):
        try:
            for target, segment in zip(self.plan.targets, self.plan.segments):
                self.phase = "moving"
                if not self._move(segment):
                    break
                self._remaining_rows -= len(segment)
                if self.plan.reads_laser:
                    self.phase = "reading"
                    row = self._read(target)
                    if row is None:
                        break
                    self.events.put(RunEvent("sample", row=row))
                self.done += 1
        except PlanecalError as exc:
            self.cell.motion.stop()
            self.fault = str(exc)
            self.events.put(RunEvent("fault", message=self.fault))
        except Exception as exc:  # a bug must still stop the robot and reach the UI
            self.cell.motion.stop()
            self.fault = f"internal error: {exc!r}"
            self.events.put(RunEvent("fault", message=self.fault))
        finally:
            if self.writer is not None:
                self.writer.close()
            self.phase = "finished"
            self.finished = True
            self.events.put(RunEvent("done", message=self.fault))
            self._finished.set()


def run_plan(cell, plan, out=None, **options):
    """Start a `SamplingRun` of `plan` on `cell` and return it."""
    return SamplingRun(cell, plan, out, **options).start()


__all__ = ["RunEvent", "RunSnapshot", "SampleRow", "SamplingRun", "run_plan"]
