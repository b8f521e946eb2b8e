"""The 100 Hz motion loop: one RT message every cycle, and the one interface to it.

Seed 7.1.1: the PC sends the delta every 10 ms, repeating the last one when
nothing moves; a path is a queue of deltas, one per message. Deadlines are on
the monotonic clock; a missed deadline is skipped, never caught up with a
burst. `StepGate` stands at the send point: whatever the timing, no message
differs from the previous one, nor from any message sent less than a cycle
before it, by more than `MAX_STEP` counts per joint.

Faults latch, stop the motion (the queue is emptied and the last delta is
held) and are kept in `fault`:

* `RobotSilent`: no answer for `reply_timeout` (100 ms);
* `RobotBraked`: the encoders stop following a commanded position more than
  `BIT_JUMP_LIMIT` counts away (the RT system's bit-jump brake);
* a `DeviceError` raised by the transport.

The pieces, whichever process the loop runs in:

* `MotionRunner` is the loop itself, in a thread. It takes typed commands
  (`FollowCommand`, `StopCommand`, `CloseCommand`) and reports every message
  and every fault as typed, frozen reports (`CycleReport`, `FaultReport`,
  `PriorityReport`, `ClosedReport`).
* `MotionState` is what the controlling side knows, fed by those reports.
* `MotionController`, that state and the commands, implements the `Motion`
  interface on a `MotionLink`: the runner itself for a thread
  (`MotionLoop`), or the pipes to a runner in a process of its own
  (`motion_process.ProcessMotionLoop`).
"""

from __future__ import annotations

import math
import sys
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import DeviceError, InputError
from .drivers import Robot, RobotStatus
from .faults import RobotBraked, RobotSilent
from .rt_protocol import BIT_JUMP_LIMIT, MAX_STEP

CYCLE = 0.01
REPLY_TIMEOUT = 0.1

#: One sent message as `MotionState.sent` keeps it: (time, deadline, delta (6,)).
SentMessage = tuple[float, float, NDArray[np.int64]]


class StepGate:
    """The step limit, enforced where messages leave.

    Parameters
    ----------
    period : float
        The cycle, s: messages less than this far apart are held to
        `max_step` between each other, not only between neighbours.
    max_step : int
    """

    def __init__(self, period: float, max_step: int = MAX_STEP) -> None:
        self.period = period
        self.max_step = max_step
        self.last = np.zeros(6, dtype=np.int64)
        self._recent: deque[tuple[float, NDArray[np.int64]]] = deque()

    def admit(self, wanted: NDArray[np.int64], now: float) -> NDArray[np.int64]:
        """The delta to send at time `now`: `wanted`, clamped into the limit.

        Parameters
        ----------
        wanted : ndarray, shape (6,), int64
        now : float
            Monotonic time of the send, s.

        Returns
        -------
        ndarray, shape (6,), int64
        """
        while self._recent and now - self._recent[0][0] >= self.period:
            self._recent.popleft()
        # Every message in the window and the last one are pairwise within the
        # limit, so the intersection of their boxes is never empty.
        refs = np.array([self.last] + [d for _, d in self._recent])
        out = np.clip(wanted, refs.max(axis=0) - self.max_step, refs.min(axis=0) + self.max_step)
        self._recent.append((now, out))
        self.last = out
        return out


# --- commands, down to the loop ------------------------------------------------


@dataclass(frozen=True)
class FollowCommand:
    """Queue `rows`, shape (n_rows, 6), int64: one absolute delta per message.

    `ticket` numbers the follows, so that the loop's reports say which ones it has queued.
    """

    ticket: int
    rows: NDArray[np.int64]


@dataclass(frozen=True)
class StopCommand:
    """Drop the queued path: the next message repeats the last delta."""


@dataclass(frozen=True)
class CloseCommand:
    """Stop and end the loop."""


MotionCommand = FollowCommand | StopCommand | CloseCommand


# --- reports, up from the loop ---------------------------------------------------


@dataclass(frozen=True)
class CycleReport:
    """One message sent.

    Attributes
    ----------
    time, deadline : float
        When it was sent and when it was due, monotonic s.
    delta : ndarray, shape (6,), int64
        What it commanded.
    status : RobotStatus or None
        The robot's latest answer (None before the first one).
    remaining : int
        Messages still queued.
    done : int
        The ticket of the last `FollowCommand` queued.
    late : int
        Deadlines missed so far.
    """

    time: float
    deadline: float
    delta: NDArray[np.int64]
    status: RobotStatus | None
    remaining: int
    done: int
    late: int


@dataclass(frozen=True)
class FaultReport:
    """The loop latched `error` at monotonic time `time` and stopped the motion."""

    error: DeviceError
    time: float


@dataclass(frozen=True)
class PriorityReport:
    """How the loop's process is scheduled: ``"SCHED_FIFO 20"``, ``"nice -10"`` or ``"normal"``."""

    priority: str


@dataclass(frozen=True)
class ClosedReport:
    """The loop has ended; nothing more comes."""


MotionReport = CycleReport | FaultReport | PriorityReport | ClosedReport


class MotionState:
    """What the controlling side knows of its loop, from the loop's reports only.

    Parameters
    ----------
    log_size : int
        How many sent messages `sent` keeps.

    Attributes
    ----------
    delta : ndarray, shape (6,), int64
        The delta last sent.
    status : RobotStatus or None
        The robot's latest answer.
    fault : DeviceError or None
        The first fault; it stays.
    fault_time : float or None
        Monotonic s when the loop latched it.
    cycles : int
        Messages sent.
    late : int
        Deadlines missed.
    remaining : int
        Messages still queued, as of the last report.
    priority : str or None
        The loop's scheduling, when it runs in a process of its own.
    sent : deque of (time, deadline, delta)
        The last messages sent.
    """

    def __init__(self, log_size: int) -> None:
        self.delta = np.zeros(6, dtype=np.int64)
        self.status: RobotStatus | None = None
        self.fault: DeviceError | None = None
        self.fault_time: float | None = None
        self.cycles = 0
        self.late = 0
        self.remaining = 0
        self.priority: str | None = None
        self.sent: deque[SentMessage] = deque(maxlen=log_size)
        self._issued = 0
        self._lock = threading.Lock()
        self._idle = threading.Event()
        self._idle.set()
        self._started = threading.Event()
        self._closed = threading.Event()
        self._cycle = threading.Condition()

    def apply(self, report: MotionReport) -> None:
        """Take in one report of the loop (from the loop's thread, or the thread reading its pipe)."""
        if isinstance(report, CycleReport):
            with self._lock:
                self.delta = report.delta
                self.remaining = report.remaining
                self.late = report.late
                if report.status is not None:
                    self.status = report.status
                    self._started.set()
                self.sent.append((report.time, report.deadline, report.delta))
                # A report older than the last follow must not end its motion.
                if report.done >= self._issued and report.remaining == 0:
                    self._idle.set()
            with self._cycle:
                self.cycles += 1
                self._cycle.notify_all()
        elif isinstance(report, FaultReport):
            with self._lock:
                if self.fault is None:
                    self.fault = report.error
                    self.fault_time = report.time
                self._idle.set()
            self._started.set()
        elif isinstance(report, PriorityReport):
            self.priority = report.priority
        else:
            self.mark_closed()

    def issue(self) -> int:
        """The ticket of a new follow; the motion counts as under way from now on."""
        with self._lock:
            self._issued += 1
            self._idle.clear()
            return self._issued

    def halt(self) -> None:
        """The path was dropped: the motion is over."""
        self._idle.set()

    def mark_closed(self) -> None:
        """The loop has ended: waits for cycles return."""
        with self._cycle:
            self._closed.set()
            self._cycle.notify_all()

    @property
    def closed(self) -> bool:
        return self._closed.is_set()

    @property
    def moving(self) -> bool:
        return not self._idle.is_set()

    def wait_started(self, timeout: float) -> bool:
        """True once the robot has answered (or a fault came), False after `timeout` s."""
        return self._started.wait(timeout)

    def wait_idle(self, timeout: float | None = None) -> bool:
        """True once the queued path is sent (or stopped), False on timeout."""
        return self._idle.wait(timeout)

    def wait_cycles(self, n: int, timeout: float | None = None) -> bool:
        """Wait until `n` more messages have been sent; False on timeout."""
        with self._cycle:
            target = self.cycles + n
            return self._cycle.wait_for(lambda: self.cycles >= target or self._closed.is_set(), timeout)


class MotionRunner:
    """The loop itself: sends the commanded delta every cycle and watches the answers, in its own thread.

    It is the `MotionLink` of a loop in this process; inside the motion
    process, the same runner drives the RT system.

    Parameters
    ----------
    robot : Robot
    period : float
        s.
    reply_timeout : float
        s without an answer before `RobotSilent`.
    brake_cycles : int
        Answers in a row with the encoders still and far from the command
        before `RobotBraked`, and as many 10 ms cycles of time: at a
        simulation's shorter cycles an emulator that lags a few
        milliseconds behind the commands is not taken for a braked robot.
    """

    #: A thread starts at once.
    startup_s = 0.0

    def __init__(self, robot: Robot, period: float = CYCLE, reply_timeout: float = REPLY_TIMEOUT,
                 brake_cycles: int = 20) -> None:
        self.robot = robot
        self.name = robot.name
        self.loopback = robot.is_loopback
        self.period = period
        self.reply_timeout = reply_timeout
        self.brake_cycles = brake_cycles
        self.gate = StepGate(period)
        self.delta = np.zeros(6, dtype=np.int64)
        self.status: RobotStatus | None = None
        self.fault: DeviceError | None = None
        self.late = 0
        self._report: Callable[[MotionReport], None] = lambda report: None
        self._path: deque[NDArray[np.int64]] = deque()
        self._done = 0
        self._lock = threading.Lock()
        self._still = 0
        self._still_since = 0.0
        self._closed = threading.Event()
        self._thread = threading.Thread(target=self._run, name="motion-loop", daemon=True)

    # --- the MotionLink side (any thread) ---------------------------------

    def start(self, report: Callable[[MotionReport], None]) -> None:
        """Start sending; every message and fault goes to `report`, from the loop's thread."""
        self._report = report
        # A thread waiting for the GIL waits up to the switch interval (5 ms by
        # default); the loop's deadlines need it shorter.
        sys.setswitchinterval(min(sys.getswitchinterval(), 0.0005))
        self._thread.start()

    def send(self, command: MotionCommand) -> None:
        """Carry out one command."""
        if isinstance(command, FollowCommand):
            with self._lock:
                # A faulted loop holds its delta: the path is dropped, the ticket still counts.
                if self.fault is None:
                    self._path.extend(command.rows)
                self._done = command.ticket
        elif isinstance(command, StopCommand):
            with self._lock:
                self._path.clear()
        else:
            self.close()

    def close(self) -> None:
        """Stop and end the loop's thread (waits for it, unless called from it)."""
        self.send(StopCommand())
        self._closed.set()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join()

    @property
    def running(self) -> bool:
        """The loop's thread is still sending."""
        return self._thread.is_alive()

    # --- the loop thread ----------------------------------------------------

    def _set_fault(self, fault: DeviceError) -> None:
        with self._lock:
            if self.fault is not None:
                return
            self.fault = fault
            self._path.clear()
        self._report(FaultReport(fault, time.monotonic()))

    def _on_status(self, status: RobotStatus) -> None:
        previous = self.status
        self.status = status
        error = np.max(np.abs(status.reference + self.delta - status.current))
        moved = previous is None or np.any(status.current != previous.current)
        self._still = 0 if moved or error <= BIT_JUMP_LIMIT else self._still + 1
        if self._still == 1:
            self._still_since = status.time
        if self._still >= self.brake_cycles and status.time - self._still_since >= (self.brake_cycles - 1) * CYCLE:
            self._set_fault(RobotBraked(
                f"robot {self.name}: stopped {error} counts short of the command for "
                f"{self._still} cycles (encoder bit-jump brake? see the teach pendant); motion stopped"))

    def _run(self) -> None:
        deadline = time.monotonic()
        # Send time of the oldest message not yet followed by an answer.
        unanswered_since = None
        while not self._closed.is_set():
            # Drain every answer that has come, even past the deadline: a loop
            # that was kept from running must not mistake its own delay for silence.
            while True:
                remaining = deadline - time.monotonic()
                status = self.robot.receive(max(remaining, 0.0))
                if status is not None:
                    self._on_status(status)
                    unanswered_since = None
                elif remaining <= 0:
                    break
            now = time.monotonic()
            if self.fault is None and unanswered_since is not None and now - unanswered_since > self.reply_timeout:
                self._set_fault(RobotSilent(
                    f"robot {self.name}: no answer for {(now - unanswered_since) * 1e3:.0f} ms; "
                    "motion stopped, last delta held"))
            with self._lock:
                wanted = self._path[0] if self._path else self.delta
                delta = self.gate.admit(wanted, now)
                if self._path and np.array_equal(delta, wanted):
                    self._path.popleft()
                queued, done = len(self._path), self._done
            try:
                self.robot.send(delta)
            except DeviceError as exc:
                self._set_fault(exc)
            if unanswered_since is None:
                unanswered_since = now
            self.delta = delta
            self._report(CycleReport(now, deadline, delta, self.status, queued, done, self.late))
            deadline += self.period
            behind = time.monotonic() - deadline
            if behind > 0:
                self.late += 1
                deadline += math.ceil(behind / self.period) * self.period


class MotionLink(Protocol):
    """How a `MotionController` reaches its loop: commands down, reports up.

    Attributes
    ----------
    name : str
        The robot, as messages name it.
    loopback : bool
        The robot is on this machine (cycles under 10 ms allowed).
    startup_s : float
        How long the loop may take to start before it can hear the robot, s.
    """

    name: str
    loopback: bool
    startup_s: float

    def start(self, report: Callable[[MotionReport], None]) -> None:
        """Start the loop; its reports go to `report`."""

    def send(self, command: MotionCommand) -> None:
        """Pass one command on; `DeviceError` when the loop is gone."""

    def close(self) -> None:
        """Stop the loop and wait for it to end."""


class Motion(Protocol):
    """The motion loop as the cell, the sampling and the UI use it, whichever runner is behind it.

    Attributes
    ----------
    name : str
    period : float
        The cycle, s.
    delta : ndarray, shape (6,), int64
        The delta last sent.
    status : RobotStatus or None
        The robot's latest answer.
    fault : DeviceError or None
        The first fault, latched.
    fault_time : float or None
    remaining : int
        Messages still queued.
    moving : bool
        A path is under way.
    sent : deque of (time, deadline, delta)
    """

    name: str
    period: float
    delta: NDArray[np.int64]
    status: RobotStatus | None
    fault: DeviceError | None
    fault_time: float | None
    remaining: int
    sent: deque[SentMessage]

    @property
    def moving(self) -> bool: ...

    def start(self, timeout: float = 1.0) -> None:
        """Start sending; wait for the robot's first answer (`RobotSilent` when none comes)."""

    def follow(self, rows: ArrayLike) -> None:
        """Queue a path, shape (n_rows, 6): one absolute delta per message."""

    def stop(self) -> None:
        """Freeze the commanded delta: the next message repeats the last one."""

    def wait_idle(self, timeout: float | None = None) -> bool:
        """True once the queued path is sent (or stopped), False on timeout."""

    def wait_cycles(self, n: int, timeout: float | None = None) -> bool:
        """Wait until `n` more messages have been sent; False on timeout."""

    def close(self) -> None:
        """Stop and end the loop."""


class MotionController(MotionState):
    """The one implementation of `Motion`: the `MotionState` its loop's reports feed, and commands down a `MotionLink`.

    Parameters
    ----------
    link : MotionLink
    period : float
        s; below 10 ms only for a robot on loopback (an emulator or a simulation).
    reply_timeout : float
        s without an answer before `RobotSilent`.
    log_size : int
        How many sent messages `sent` keeps.

    Raises
    ------
    InputError
        A cycle under 10 ms to a robot that is not on this machine.
    """

    def __init__(self, link: MotionLink, period: float, reply_timeout: float, log_size: int) -> None:
        if period < CYCLE and not link.loopback:
            raise InputError(f"cycle of {period * 1e3:g} ms: under 10 ms only against the simulated cell "
                             "or an emulator")
        super().__init__(log_size)
        self.name = link.name
        self.period = period
        self.reply_timeout = reply_timeout
        self._link = link

    # --- control (any thread) ------------------------------------------------

    def start(self, timeout: float = 1.0) -> None:
        """Start sending; wait for the RT system's first answer.

        Raises
        ------
        RobotSilent
            No answer within `timeout` s (after the loop's own start-up).
        DeviceError
            The fault the loop latched while starting.
        """
        self._link.start(self.apply)
        if not self.wait_started(timeout + self._link.startup_s):
            self.close()
            raise RobotSilent(f"robot {self.name}: no answer within {timeout:g} s")
        fault = self.fault
        if fault is not None:
            self.close()
            raise fault

    def follow(self, rows: ArrayLike) -> None:
        """Queue a path: one absolute delta per message.

        Parameters
        ----------
        rows : array-like, shape (n_rows, 6), int

        Raises
        ------
        DeviceError
            The latched fault, or a closed loop.
        """
        fault = self.fault
        if fault is not None:
            raise fault
        if self.closed:
            raise DeviceError("motion loop closed")
        path = np.asarray(rows, dtype=np.int64).reshape(-1, 6)
        if not len(path):
            return
        self._send(FollowCommand(self.issue(), path))

    def stop(self) -> None:
        """Freeze the commanded delta: the next message repeats the last one."""
        self._send(StopCommand())
        self.halt()

    def close(self) -> None:
        """Stop, end the loop and wait for it. Safe to call twice."""
        self.stop()
        self._link.close()
        self.mark_closed()

    def _send(self, command: MotionCommand) -> None:
        if self.closed:
            return
        try:
            self._link.send(command)
        except DeviceError as exc:
            self.apply(FaultReport(exc, time.monotonic()))


class MotionLoop(MotionController):
    """The motion loop in a thread of this process (the simulated robot, tests, benchmarks).

    Parameters
    ----------
    robot : Robot
    period : float
        s; below 10 ms only for a robot on loopback (an emulator).
    reply_timeout : float
        s without an answer before `RobotSilent`.
    brake_cycles : int
        Answers in a row with the encoders still and far from the command
        before `RobotBraked`.
    log_size : int
        How many sent messages `sent` keeps, as (time, deadline, delta).
    """

    def __init__(self, robot: Robot, period: float = CYCLE, reply_timeout: float = REPLY_TIMEOUT,
                 brake_cycles: int = 20, log_size: int = 20_000) -> None:
        self.runner = MotionRunner(robot, period, reply_timeout, brake_cycles)
        super().__init__(self.runner, period, reply_timeout, log_size)
