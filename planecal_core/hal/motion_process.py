"""The motion loop in a process of its own, for the real RT system.

A thread shares the interpreter lock with everything else in the process: a
UI redrawing or a fit running can hold it for milliseconds. In its own
process (started with ``spawn``, so none of the parent's threads are
copied) the loop keeps its deadlines whatever the parent does.
`ProcessMotionLoop` offers the interface of `MotionLoop`; inside the child
an ordinary `MotionLoop` drives the UDP driver, and two pipes carry the
commands down and a report of every message up.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import sys
import threading
import time

import numpy as np

from ..errors import DeviceError, InputError
from .faults import RobotSilent
from .motion import CYCLE, REPLY_TIMEOUT, LoopWaits, MotionLoop


def raise_priority():
    """Real-time scheduling for the loop when the user may have it, else a better nice value.

    On a busy machine the scheduler's time slices (several ms) are longer
    than the loop's tolerance; SCHED_FIFO (CAP_SYS_NICE or root) lets the
    loop, which sleeps most of each cycle, run the moment its deadline comes.
    """
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(20))
        return "SCHED_FIFO 20"
    except (AttributeError, OSError):
        pass
    try:
        os.nice(-10)
        return "nice -10"
    except OSError:
        return "normal"


def _child(spec, period, reply_timeout, commands, reports):
    from .factory import open_robot

    reports.send(("priority", raise_priority()))
    try:
        robot = open_robot(spec)
        loop = MotionLoop(robot, period=period, reply_timeout=reply_timeout, log_size=16)
    except (DeviceError, InputError) as exc:
        reports.send(("fault", exc))
        return
    state = {"done": 0}

    def report(now, deadline, delta):
        reports.send(("cycle", now, deadline, delta, loop.status, loop.remaining, state["done"], loop.late))

    def fault(exc):
        reports.send(("fault", exc))

    loop.cycle_listeners.append(report)
    loop.fault_listeners.append(fault)
    try:
        loop.start(timeout=max(1.0, 10 * reply_timeout))
    except DeviceError as exc:
        reports.send(("fault", exc))
        robot.close()
        return
    try:
        while True:
            try:
                command = commands.recv()
            except EOFError:
                break
            if command[0] == "follow":
                try:
                    loop.follow(command[2])
                except DeviceError:
                    pass  # already reported as the fault
                state["done"] = command[1]
            elif command[0] == "stop":
                loop.stop()
            else:
                break
    finally:
        loop.close()
        robot.close()
        reports.send(("closed",))


@contextlib.contextmanager
def real_stderr():
    """A real file as sys.stderr while a process is spawned.

    multiprocessing hands ``sys.stderr.fileno()`` to its resource tracker; a UI
    that captures stderr (Textual does) answers -1 and the spawn fails with
    "bad value(s) in fds_to_keep" (Textualize/textual#3593).
    """
    saved = sys.stderr
    try:
        usable = saved is not None and saved.fileno() >= 0
    except (AttributeError, OSError, ValueError):
        usable = False
    if not usable:
        sys.stderr = sys.__stderr__ if sys.__stderr__ is not None else open(os.devnull, "w")
    try:
        yield
    finally:
        sys.stderr = saved


class ProcessMotionLoop(LoopWaits):
    """`MotionLoop`'s interface, the loop itself in a child process.

    Parameters
    ----------
    spec : UdpSpec
        The robot, opened inside the child.
    period, reply_timeout
        As `MotionLoop`.
    log_size : int
        Messages kept in `sent`.
    """

    def __init__(self, spec, period=CYCLE, reply_timeout=REPLY_TIMEOUT, log_size=20_000):
        self.spec = spec
        self.name = f"udp://{spec.host}:{spec.port}"
        self._init_state(period, reply_timeout, log_size, spec.host.startswith("127.") or spec.host == "localhost")
        self.remaining = 0
        #: How the child is scheduled: "SCHED_FIFO 20", "nice -10" or "normal".
        self.priority = None
        self._issued = 0
        self._send_lock = threading.Lock()
        ctx = multiprocessing.get_context("spawn")
        self._commands_r, self._commands = ctx.Pipe(duplex=False)
        self._reports, self._reports_w = ctx.Pipe(duplex=False)
        self._process = ctx.Process(target=_child, name="planecal-motion", daemon=True,
                                    args=(spec, period, reply_timeout, self._commands_r, self._reports_w))
        self._listener = threading.Thread(target=self._listen, name="motion-reports", daemon=True)

    def start(self, timeout=1.0):
        """Start the child and wait for the RT system's first answer."""
        with real_stderr():
            self._process.start()
        self._commands_r.close()
        self._reports_w.close()
        self._listener.start()
        # The child needs its own interpreter start-up before it can listen.
        if not self._first_status.wait(timeout + 5.0):
            self.close()
            raise RobotSilent(f"robot {self.name}: no answer within {timeout:g} s")
        if self.fault is not None:
            fault = self.fault
            self.close()
            raise fault

    def _set_fault(self, fault, when=None):
        if self.fault is None:
            self.fault = fault
            self.fault_time = when or time.monotonic()
        self._idle.set()
        self._first_status.set()

    def _listen(self):
        while True:
            try:
                message = self._reports.recv()
            except (EOFError, OSError):
                if not self._closed.is_set():
                    self._set_fault(DeviceError(f"robot {self.name}: the motion process ended"))
                break
            kind = message[0]
            if kind == "cycle":
                _, now, deadline, delta, status, remaining, done, late = message
                self.delta = delta
                self.remaining = remaining
                self.late = late
                if status is not None:
                    self.status = status
                    self._first_status.set()
                self.sent.append((now, deadline, delta))
                if done >= self._issued and remaining == 0:
                    self._idle.set()
                with self._cycle:
                    self.cycles += 1
                    self._cycle.notify_all()
            elif kind == "fault":
                self._set_fault(message[1])
            elif kind == "priority":
                self.priority = message[1]
            else:
                break
        with self._cycle:
            self._closed.set()
            self._cycle.notify_all()

    def _send(self, command):
        with self._send_lock:
            try:
                self._commands.send(command)
            except (OSError, ValueError):
                self._set_fault(DeviceError(f"robot {self.name}: the motion process ended"))

    def follow(self, rows):
        """Queue a path; see `MotionLoop.follow`."""
        if self.fault is not None:
            raise self.fault
        if self._closed.is_set():
            raise DeviceError("motion loop closed")
        rows = np.asarray(rows, dtype=np.int64).reshape(-1, 6)
        if not len(rows):
            return
        self._issued += 1
        self._idle.clear()
        self._send(("follow", self._issued, rows))

    def stop(self):
        """Freeze the commanded delta: the child's next message repeats the last one."""
        self._send(("stop",))
        self._idle.set()

    def close(self):
        if self._process.is_alive():
            self._send(("stop",))
            self._send(("close",))
            self._process.join(2.0)
            if self._process.is_alive():
                self._process.terminate()
                self._process.join(1.0)
        self._closed.set()
        if self._listener.is_alive():
            self._listener.join(2.0)
        self._commands.close()
