"""The 100 Hz motion loop: one RT message every cycle, in its own thread.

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
"""

from __future__ import annotations

import math
import sys
import threading
import time
from collections import deque

import numpy as np

from ..errors import DeviceError, InputError
from .faults import RobotBraked, RobotSilent
from .rt_protocol import BIT_JUMP_LIMIT, MAX_STEP

CYCLE = 0.01
REPLY_TIMEOUT = 0.1


class StepGate:
    """The step limit, enforced where messages leave.

    Parameters
    ----------
    period : float
        The cycle, s: messages less than this far apart are held to
        `max_step` between each other, not only between neighbours.
    max_step : int
    """

    def __init__(self, period, max_step=MAX_STEP):
        self.period = period
        self.max_step = max_step
        self.last = np.zeros(6, dtype=np.int64)
        self._recent = deque()

    def admit(self, wanted, now):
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


class LoopWaits:
    """State and waits shared by the thread and the process motion loops.

    ``cycles`` counts messages sent (incremented under ``_cycle``); ``sent``
    keeps the last ones as (time, deadline, delta).
    """

    def _init_state(self, period, reply_timeout, log_size, loopback):
        if period < CYCLE and not loopback:
            raise InputError(f"cycle of {period * 1e3:g} ms: under 10 ms only against the simulated cell "
                             "or an emulator")
        self.period = period
        self.reply_timeout = reply_timeout
        self.delta = np.zeros(6, dtype=np.int64)
        self.status = None
        self.fault = None
        self.fault_time = None
        self.cycles = 0
        self.late = 0
        self.sent = deque(maxlen=log_size)
        self._idle = threading.Event()
        self._idle.set()
        self._first_status = threading.Event()
        self._closed = threading.Event()
        self._cycle = threading.Condition()

    def wait_idle(self, timeout=None):
        """True once the queued path is sent (or stopped), False on timeout."""
        return self._idle.wait(timeout)

    def wait_cycles(self, n, timeout=None):
        """Wait until `n` more messages have been sent; False on timeout."""
        with self._cycle:
            target = self.cycles + n
            return self._cycle.wait_for(lambda: self.cycles >= target or self._closed.is_set(), timeout)

    @property
    def moving(self):
        return not self._idle.is_set()


class MotionLoop(LoopWaits):
    """Sends the commanded delta every cycle and watches the answers.

    Parameters
    ----------
    robot : RtRobot or SimRobot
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

    def __init__(self, robot, period=CYCLE, reply_timeout=REPLY_TIMEOUT, brake_cycles=20, log_size=20_000):
        self._init_state(period, reply_timeout, log_size, getattr(robot, "is_loopback", False))
        self.robot = robot
        self.brake_cycles = brake_cycles
        self.gate = StepGate(period)
        self.fault_listeners = []
        #: Called from the loop's thread after every message with (time, deadline, delta).
        self.cycle_listeners = []
        self._path = deque()
        self._lock = threading.Lock()
        self._still = 0
        self._thread = threading.Thread(target=self._run, name="motion-loop", daemon=True)

    # --- control (any thread) ------------------------------------------

    def start(self, timeout=1.0):
        """Start sending; wait for the RT system's first answer.

        Raises
        ------
        RobotSilent
            No answer within `timeout` s.
        """
        # A thread waiting for the GIL waits up to the switch interval (5 ms by
        # default); the loop's deadlines need it shorter.
        sys.setswitchinterval(min(sys.getswitchinterval(), 0.0005))
        self._thread.start()
        if not self._first_status.wait(timeout):
            self.close()
            raise RobotSilent(f"robot {self.robot.name}: no answer within {timeout:g} s")
        if self.fault is not None:
            fault = self.fault
            self.close()
            raise fault

    def follow(self, rows):
        """Queue a path: one absolute delta per message.

        Parameters
        ----------
        rows : ndarray, shape (n_rows, 6), int
        """
        if self.fault is not None:
            raise self.fault
        if self._closed.is_set():
            raise DeviceError("motion loop closed")
        rows = np.asarray(rows, dtype=np.int64).reshape(-1, 6)
        with self._lock:
            self._path.extend(rows)
            if self._path:
                self._idle.clear()

    def stop(self):
        """Freeze the commanded delta: the next message repeats the last one."""
        with self._lock:
            self._path.clear()
            self._idle.set()

    @property
    def remaining(self):
        """Messages still queued."""
        return len(self._path)

    def close(self):
        self.stop()
        self._closed.set()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join()

    # --- the loop thread ----------------------------------------------------

    def _set_fault(self, fault):
        with self._lock:
            if self.fault is not None:
                return
            self.fault = fault
            self.fault_time = time.monotonic()
            self._path.clear()
            self._idle.set()
        self._first_status.set()
        for listener in list(self.fault_listeners):
            listener(fault)

    def _on_status(self, status):
        previous = self.status
        self.status = status
        self._first_status.set()
        error = np.max(np.abs(status.reference + self.delta - status.current))
        moved = previous is None or np.any(status.current != previous.current)
        self._still = 0 if moved or error <= BIT_JUMP_LIMIT else self._still + 1
        if self._still >= self.brake_cycles:
            self._set_fault(RobotBraked(
                f"robot {self.robot.name}: stopped {error} counts short of the command for "
                f"{self.brake_cycles} cycles (encoder bit-jump brake? see the teach pendant); motion stopped"))

    def _run(self):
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
                    f"robot {self.robot.name}: no answer for {(now - unanswered_since) * 1e3:.0f} ms; "
                    "motion stopped, last delta held"))
            with self._lock:
                wanted = self._path[0] if self._path else self.delta
                delta = self.gate.admit(wanted, now)
                if self._path and np.array_equal(delta, wanted):
                    self._path.popleft()
                if not self._path:
                    self._idle.set()
            try:
                self.robot.send(delta)
            except DeviceError as exc:
                self._set_fault(exc)
            if unanswered_since is None:
                unanswered_since = now
            self.delta = delta
            self.sent.append((now, deadline, delta))
            with self._cycle:
                self.cycles += 1
                self._cycle.notify_all()
            for listener in self.cycle_listeners:
                listener(now, deadline, delta)
            deadline += self.period
            behind = time.monotonic() - deadline
            if behind > 0:
                self.late += 1
                deadline += math.ceil(behind / self.period) * self.period
