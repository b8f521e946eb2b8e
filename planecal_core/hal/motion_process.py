"""The motion loop in a process of its own, for the real RT system.

A thread shares the interpreter lock with everything else in the process: a
UI redrawing or a fit running can hold it for milliseconds. In its own
process (started with ``spawn``, so none of the parent's threads are
copied) the loop keeps its deadlines whatever the parent does.
`ProcessMotionLoop` is the same `MotionController` as `MotionLoop`, on a
`ProcessLink`: inside the child the same `MotionRunner` drives the UDP
driver, one pipe carries the typed commands down and another the loop's
typed reports up.
"""

from __future__ import annotations

import multiprocessing
import os
import threading
import time
from collections.abc import Callable
from multiprocessing.connection import Connection
from multiprocessing.process import BaseProcess

from ..errors import DeviceError
from ..spawning import real_stderr
from .drivers import RtRobot
from .motion import (
    CYCLE,
    REPLY_TIMEOUT,
    CloseCommand,
    ClosedReport,
    FaultReport,
    MotionCommand,
    MotionController,
    MotionReport,
    MotionRunner,
    PriorityReport,
    StopCommand,
)
from .specs import UdpSpec


def raise_priority() -> str:
    """Real-time scheduling for the loop when the user may have it, else a better nice value.

    On a busy machine the scheduler's time slices (several ms) are longer
    than the loop's tolerance; SCHED_FIFO (CAP_SYS_NICE or root) lets the
    loop, which sleeps most of each cycle, run the moment its deadline comes.

    Returns
    -------
    str
        ``"SCHED_FIFO 20"``, ``"nice -10"`` or ``"normal"``.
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


def _child(spec: UdpSpec, period: float, reply_timeout: float, commands: Connection, reports: Connection) -> None:
    """The motion process: a `MotionRunner` on the RT system, commands from `commands`, reports to `reports`."""
    reports.send(PriorityReport(raise_priority()))
    try:
        robot = RtRobot.open(spec)
    except DeviceError as exc:
        reports.send(FaultReport(exc, time.monotonic()))
        return
    runner = MotionRunner(robot, period, reply_timeout)
    runner.start(reports.send)
    try:
        while True:
            try:
                command = commands.recv()
            except EOFError:
                break
            if isinstance(command, CloseCommand):
                break
            runner.send(command)
    finally:
        runner.close()
        robot.close()
        reports.send(ClosedReport())


class ProcessLink:
    """The `MotionLink` to a `MotionRunner` in a child process.

    Parameters
    ----------
    spec : UdpSpec
        The robot, opened inside the child.
    period, reply_timeout : float
        As `MotionRunner`'s, s.
    """

    #: The child needs its own interpreter start-up before it can listen, s.
    startup_s = 5.0

    def __init__(self, spec: UdpSpec, period: float, reply_timeout: float) -> None:
        self.name = spec.name
        self.loopback = spec.loopback
        self._args = (spec, period, reply_timeout)
        self._report: Callable[[MotionReport], None] = lambda report: None
        self._send_lock = threading.Lock()
        self._closing = threading.Event()
        self._process: BaseProcess | None = None
        self._commands: Connection | None = None
        self._listener: threading.Thread | None = None

    def start(self, report: Callable[[MotionReport], None]) -> None:
        """Spawn the child; its reports go to `report`, from a thread of this process."""
        self._report = report
        ctx = multiprocessing.get_context("spawn")
        commands_r, self._commands = ctx.Pipe(duplex=False)
        reports, reports_w = ctx.Pipe(duplex=False)
        self._process = ctx.Process(target=_child, name="planecal-motion", daemon=True,
                                    args=(*self._args, commands_r, reports_w))
        with real_stderr():
            self._process.start()
        # The child holds its own ends: the parent's go, so that either side sees the other end.
        commands_r.close()
        reports_w.close()
        self._listener = threading.Thread(target=self._listen, args=(reports,), name="motion-reports", daemon=True)
        self._listener.start()

    def _listen(self, reports: Connection) -> None:
        while True:
            try:
                report = reports.recv()
            except (EOFError, OSError):
                if not self._closing.is_set():
                    self._report(FaultReport(DeviceError(f"robot {self.name}: the motion process ended"),
                                             time.monotonic()))
                break
            if isinstance(report, ClosedReport):
                break
            self._report(report)
        self._report(ClosedReport())

    def send(self, command: MotionCommand) -> None:
        """Pass `command` to the child.

        Raises
        ------
        DeviceError
            The child has ended.
        """
        if self._commands is None:
            raise DeviceError(f"robot {self.name}: the motion process has not started")
        with self._send_lock:
            try:
                self._commands.send(command)
            except (OSError, ValueError):
                raise DeviceError(f"robot {self.name}: the motion process ended") from None

    def close(self) -> None:
        """Stop the child's motion, end it (terminate it if it does not end) and the listener. Safe twice."""
        self._closing.set()
        if self._process is None:
            return
        if self._process.is_alive():
            for command in (StopCommand(), CloseCommand()):
                try:
                    self.send(command)
                except DeviceError:
                    break
            self._process.join(2.0)
            if self._process.is_alive():
                self._process.terminate()
                self._process.join(1.0)
        if self._listener is not None and self._listener.is_alive():
            self._listener.join(2.0)
        if self._commands is not None:
            self._commands.close()


class ProcessMotionLoop(MotionController):
    """The motion loop in a child process, for the real RT system.

    Parameters
    ----------
    spec : UdpSpec
        The robot, opened inside the child.
    period, reply_timeout
        As `MotionLoop`.
    log_size : int
        Messages kept in `sent`.

    Attributes
    ----------
    priority : str or None
        How the child is scheduled: ``"SCHED_FIFO 20"``, ``"nice -10"`` or
        ``"normal"`` (None until it says).
    """

    def __init__(self, spec: UdpSpec, period: float = CYCLE, reply_timeout: float = REPLY_TIMEOUT,
                 log_size: int = 20_000) -> None:
        self.spec = spec
        super().__init__(ProcessLink(spec, period, reply_timeout), period, reply_timeout, log_size)
