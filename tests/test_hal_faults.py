"""Faults, named: each stops the motion, ends the run with a clear error and keeps the samples."""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from planecal_core import load_samples
from planecal_core.encoder import counts_from_joints
from planecal_core.hal import MotionLoop, StepGate, open_cell
from planecal_core.sampling import RunEventKind, calibration_joints, plan_for_cell, run_plan
from planecal_core.sim import LaserEmulator, RtEmulator, SimCell, SimRobot
from tests.support.paths import MC70

PERIOD = 0.002


@pytest.fixture(scope="module")
def profile(mc70):
    return mc70


@pytest.fixture
def cell_and_hw(profile, request):
    """A simulated cell behind its emulators, the real drivers on them.

    Only the RT-silence test keeps the 100 ms reply timeout: on a loaded test
    machine a starved emulator must not mask the fault another test injects.
    """
    start = np.rint(counts_from_joints(calibration_joints(profile), profile.zero, profile.gain, profile.coupling))
    cell = SimCell(profile, seed=4, start_counts=start)
    rt, laser = RtEmulator(cell).start(), LaserEmulator(cell).start()
    timeout = 0.1 if "rt_silent" in request.node.name else 1.0
    hw = open_cell(profile, f"udp://127.0.0.1:{rt.port}?local_port=0", laser.path, period=PERIOD,
                   reply_timeout=timeout)
    yield cell, hw
    hw.close()
    rt.close()
    laser.close()


def run_until_first_sample(hw, tmp_path, count=4):
    plan = plan_for_cell(hw, "samples", count=count, seed=1)
    run = run_plan(hw, plan, tmp_path / "s.txt")
    event = run.events.get(timeout=10)
    assert event.kind is RunEventKind.SAMPLE
    return run


def assert_held(hw):
    """Motion stopped: the loop goes on sending, every message the same held delta."""
    assert hw.motion.wait_cycles(10, 1)
    deltas = [d for (_, _, d) in list(hw.motion.sent)[-10:]]
    assert all(np.array_equal(d, hw.motion.delta) for d in deltas)
    assert hw.motion.remaining == 0 and not hw.motion.moving


def test_rt_silent_100ms_stops_motion_and_keeps_samples(cell_and_hw, tmp_path):
    cell, hw = cell_and_hw
    run = run_until_first_sample(hw, tmp_path)
    silent_at = time.monotonic()
    cell.rt_silent = True
    assert run.join(5)
    snap = run.snapshot()
    assert "no answer for" in snap.fault and snap.connection == "fault"
    # 100 ms after the last answer, which came at most a cycle before the silence began.
    assert 0.1 - 2 * PERIOD <= hw.motion.fault_time - silent_at < 0.2
    assert_held(hw)
    assert len(load_samples(tmp_path / "s.txt")) == run.samples >= 1


def test_laser_silent_stops_motion_and_keeps_samples(cell_and_hw, tmp_path):
    cell, hw = cell_and_hw
    run = run_until_first_sample(hw, tmp_path)
    cell.laser_silent = True
    assert run.join(5)
    assert "laser" in run.snapshot().fault and "no answer" in run.snapshot().fault
    assert hw.status().connection == "fault"
    assert_held(hw)
    assert len(load_samples(tmp_path / "s.txt")) == run.samples >= 1


def test_bit_jump_fault_stops_the_run(cell_and_hw, tmp_path):
    cell, hw = cell_and_hw
    run = run_until_first_sample(hw, tmp_path)
    for _ in range(2500):  # at most 5 s of cycles: the run moves on to its next pose
        if hw.motion.moving:
            break
        hw.motion.wait_cycles(1, 1)
    assert hw.motion.moving, "the run never moved on after its first sample"
    cell.brake("encoder bit-jump error (injected)")
    assert run.join(5)
    assert "bit-jump" in run.snapshot().fault
    assert_held(hw)
    assert len(load_samples(tmp_path / "s.txt")) >= 1


def test_stop_within_one_cycle(cell_and_hw):
    cell, hw = cell_and_hw
    rows = hw.motion.delta + np.array([[50 * k, 0, 0, 0, 0, 0] for k in range(1, 400)])
    hw.motion.follow(rows)
    hw.motion.wait_cycles(20, 1)
    stopped_at = time.monotonic()
    hw.motion.stop()
    hw.motion.wait_cycles(10, 1)
    after = [d for (when, _, d) in hw.motion.sent if when > stopped_at]
    # At most the message already being sent differs; every later one repeats it.
    assert all(np.array_equal(d, after[1]) for d in after[1:])
    assert after[1][0] < rows[-1][0]
    log = [d for _, d in cell.command_log]
    assert np.array_equal(log[-1], after[-1])


class StallingRobot(SimRobot):
    """A robot whose sends sometimes block for several cycles, as a loaded machine would."""

    def __init__(self, cell, rng):
        super().__init__(cell)
        self.rng = rng

    def send(self, delta):
        if self.rng.uniform() < 0.1:
            time.sleep(self.rng.uniform(0.5, 4) * PERIOD)
        super().send(delta)


def test_missed_deadlines_never_produce_a_burst_over_50_counts(profile):
    robot = StallingRobot(SimCell(profile, seed=1), np.random.default_rng(0))
    loop = MotionLoop(robot, period=PERIOD)
    loop.start()
    try:
        loop.follow(np.array([[50 * k, -50 * k, 25 * k, 0, 0, 0] for k in range(1, 300)]))
        assert loop.wait_idle(10)
    finally:
        loop.close()
    times = np.array([t for t, _, _ in loop.sent])
    deltas = np.array([d for _, _, d in loop.sent])
    assert loop.late > 0
    assert np.all(np.abs(np.diff(deltas, axis=0)) <= 50)
    for i in range(len(times)):
        close = (times > times[i]) & (times - times[i] < PERIOD)
        assert np.all(np.abs(deltas[close] - deltas[i]) <= 50)
    assert deltas[-1][0] == 50 * 299


def test_step_gate_holds_a_burst_to_50_counts_per_cycle():
    gate = StepGate(period=0.01)
    t = 0.0
    sent = []
    for wanted in range(50, 2000, 50):
        t += 0.001  # a burst: ten messages per cycle
        sent.append((t, gate.admit(np.array([wanted, 0, 0, 0, 0, 0]), t)[0]))
    for t1, d1 in sent:
        for t2, d2 in sent:
            if 0 < t2 - t1 < 0.01:
                assert abs(d2 - d1) <= 50


def test_process_killed_mid_run_leaves_a_file_that_loads_and_resumes(tmp_path):
    out = tmp_path / "killed.txt"
    cmd = [sys.executable, "-m", "planecal_core.cli", "sample", "--profile", str(MC70),
           "--count", "4", "--sim", "3", "--cycle-ms", "1", "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and proc.poll() is None:
            if out.exists() and out.read_text().count("\n") >= 4:  # header, comment, 2 rows
                break
            time.sleep(0.02)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait()
    assert proc.returncode == -signal.SIGKILL
    kept = load_samples(out)
    assert 2 <= len(kept) + kept.bad_reads < 4
    done = subprocess.run(cmd + ["--resume"], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    final = load_samples(out)
    assert len(final) + final.bad_reads == 4
    assert np.array_equal(final.counts[: len(kept)], kept.counts)


class OnceStalledRobot(SimRobot):
    """A robot whose one send blocks for 150 ms: the loop itself was held up, the RT system answered."""

    stalled = False

    def send(self, delta):
        if not self.stalled and self.cell.messages > 5:
            self.stalled = True
            time.sleep(0.15)
        super().send(delta)


def test_a_loop_held_up_past_the_timeout_is_not_an_rt_silence(profile):
    loop = MotionLoop(OnceStalledRobot(SimCell(profile, seed=1)), period=PERIOD, reply_timeout=0.1)
    loop.start()
    try:
        assert loop.wait_cycles(30, 2)
        assert loop.fault is None and loop.late > 0
    finally:
        loop.close()


class LaggingRobot(SimRobot):
    """An RT system that carries each command out `lag` messages late, as a starved emulator does."""

    def __init__(self, cell, lag):
        super().__init__(cell)
        self.lag = lag
        self.backlog = []

    def send(self, delta):
        self.backlog.append(np.array(delta))
        if len(self.backlog) > self.lag:
            super().send(self.backlog.pop(0))


def test_a_robot_lagging_a_few_fast_cycles_is_not_taken_for_a_braked_one(profile):
    # 30 messages of lag at 1 ms cycles: 30 answers to held commands, encoders still, while the
    # commanded delta runs ahead. On the real cell (10 ms) the same 20 still answers take 200 ms.
    robot = LaggingRobot(SimCell(profile, seed=1), lag=30)
    loop = MotionLoop(robot, period=0.001, reply_timeout=1.0)
    loop.start()
    try:
        assert loop.wait_cycles(50, 2)
        loop.follow(np.array([[50 * k, 0, 0, 0, 0, 0] for k in range(1, 200)]))
        assert loop.wait_idle(10)
        assert loop.wait_cycles(60, 2)
        assert loop.fault is None, loop.fault
        robot.cell.brake("encoder bit-jump error (injected)")
        loop.follow(loop.delta + np.array([[50 * k, 0, 0, 0, 0, 0] for k in range(1, 400)]))
        assert loop.wait_idle(5)  # a real brake is still caught
        assert "bit-jump brake" in str(loop.fault)
    finally:
        loop.close()
