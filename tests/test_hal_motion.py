"""One motion interface: the state both runners feed with typed reports, and the typed pipe of the process loop."""

import queue
from dataclasses import replace

import numpy as np
import pytest

from planecal_core.errors import DeviceError
from planecal_core.hal import (
    ClosedReport,
    CycleReport,
    FaultReport,
    FollowCommand,
    MotionController,
    MotionLoop,
    MotionState,
    PriorityReport,
    ProcessMotionLoop,
    RobotSilent,
    StopCommand,
)
from planecal_core.hal.motion_process import ProcessLink
from planecal_core.sim import RtEmulator, SimCell, SimRobot

PERIOD = 0.002
ZERO = np.zeros(6, dtype=np.int64)


def cycle(done, remaining, delta=ZERO, when=1.0):
    return CycleReport(when, when, delta, None, remaining, done, 0)


def test_a_report_from_before_the_last_follow_does_not_end_its_motion():
    state = MotionState(log_size=10)
    assert not state.moving
    ticket = state.issue()
    state.apply(cycle(done=ticket - 1, remaining=0))  # sent before the follow reached the loop
    assert state.moving
    state.apply(cycle(done=ticket, remaining=3))
    assert state.moving and state.remaining == 3
    state.apply(cycle(done=ticket, remaining=0, delta=np.arange(6)))
    assert not state.moving and state.wait_idle(0)
    assert state.cycles == 3 and np.array_equal(state.delta, np.arange(6))
    assert [when for when, _, _ in state.sent] == [1.0, 1.0, 1.0]


def test_the_first_fault_latches_and_ends_the_motion():
    state = MotionState(log_size=10)
    state.issue()
    first, second = RobotSilent("robot: no answer"), DeviceError("later")
    state.apply(FaultReport(first, 5.0))
    state.apply(FaultReport(second, 6.0))
    assert state.fault is first and state.fault_time == 5.0
    assert not state.moving and state.wait_started(0)
    state.apply(PriorityReport("normal"))
    assert state.priority == "normal"
    state.apply(ClosedReport())
    assert state.closed and state.wait_cycles(5, 0)  # a closed loop sends no more: waits end


def test_both_runners_are_the_one_controller(mc70):
    loop = MotionLoop(SimRobot(SimCell(mc70, seed=1)), period=PERIOD)
    loop.start()
    try:
        loop.follow(np.array([[50 * k, 0, 0, 0, 0, 0] for k in range(1, 6)]))
        assert loop.moving and loop.wait_idle(2)
        assert loop.delta[0] == 250 and loop.remaining == 0
    finally:
        loop.close()
    # One implementation of the interface, whichever runner is behind it.
    assert issubclass(MotionLoop, MotionState) and issubclass(ProcessMotionLoop, MotionState)
    for name in ("start", "follow", "stop", "close", "wait_idle", "wait_cycles", "moving", "apply"):
        assert getattr(MotionLoop, name) is getattr(ProcessMotionLoop, name) is getattr(MotionController, name)


def test_the_motion_process_speaks_typed_messages(mc70):
    """Commands go down and reports come up the pipes as frozen dataclasses, never tagged tuples."""
    cell = SimCell(mc70, seed=5)
    rt = RtEmulator(cell).start()
    reports = queue.Queue()
    link = ProcessLink(replace(rt.spec, local_port=0), PERIOD, 1.0)
    try:
        link.start(reports.put)
        got = [reports.get(timeout=30)]
        assert isinstance(got[0], PriorityReport)
        rows = np.array([[50 * k, -50 * k, 0, 0, 0, 0] for k in range(1, 5)])
        link.send(FollowCommand(1, rows))
        for _ in range(5000):  # at most 10 s of cycles
            got.append(reports.get(timeout=5))
            if isinstance(got[-1], CycleReport) and got[-1].done == 1 and got[-1].remaining == 0:
                break
        last = got[-1]
        assert isinstance(last, CycleReport) and np.array_equal(last.delta, rows[-1])
        assert last.status is not None and np.array_equal(last.status.reference, cell.reference)
        link.send(StopCommand())
    finally:
        link.close()
        rt.close()
    for _ in range(5000):
        report = reports.get(timeout=5)
        if isinstance(report, ClosedReport):
            break
        assert isinstance(report, CycleReport)
    assert isinstance(report, ClosedReport)
    with pytest.raises(DeviceError, match="motion process ended"):
        link.send(StopCommand())
