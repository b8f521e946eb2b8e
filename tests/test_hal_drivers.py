"""The real UDP and serial drivers against the emulators, over real sockets and a pty."""

import numpy as np
import pytest

from planecal_core.encoder import counts_from_joints
from planecal_core.errors import InputError
from planecal_core.hal import RtRobot, ZsLaser, open_cell
from planecal_core.hal.transports import SerialTransport, UdpTransport
from planecal_core.sampling import calibration_joints
from planecal_core.sim import LaserEmulator, RtEmulator, SimCell
from tests.support.paths import MC70


@pytest.fixture(scope="module")
def profile(mc70):
    return mc70


def calibration_counts(profile):
    """The calibration position, where the beam meets the plate, in encoder counts."""
    return np.rint(counts_from_joints(calibration_joints(profile), profile.zero, profile.gain, profile.coupling))


@pytest.fixture
def emulated(profile):
    cell = SimCell(profile, seed=2, start_counts=calibration_counts(profile))
    rt, laser = RtEmulator(cell).start(), LaserEmulator(cell).start()
    yield cell, rt, laser
    rt.close()
    laser.close()


def test_rt_driver_exchanges_48_byte_messages(emulated):
    cell, rt, _ = emulated
    robot = RtRobot(UdpTransport("127.0.0.1", rt.port, 0))
    try:
        robot.send(np.array([10, -20, 30, 0, 0, 5]))
        status = robot.receive(1.0)
        assert np.array_equal(status.reference, cell.reference)
        assert np.array_equal(cell.command_log[-1][1], [10, -20, 30, 0, 0, 5])
        assert robot.receive(0.05) is None  # answers come only to messages
    finally:
        robot.close()


def test_zs_driver_reads_what_the_cell_measures(emulated, profile):
    cell, _, laser = emulated
    driver = ZsLaser(SerialTransport(laser.path, 115200, 0.2))
    try:
        cell.place(np.rint(profile.zero))
        assert driver.read() is None  # home: the beam misses the plate
        cell.laser_noise_mm = 0.0
        cell.place(calibration_counts(profile))
        value = driver.read()
        assert value == pytest.approx(cell.distance_mm(), abs=1e-6)  # the protocol's resolution is 1 nm
        assert laser.requests == 2
    finally:
        driver.close()


def test_open_cell_through_the_emulators_moves_the_robot(emulated, profile):
    cell, rt, laser = emulated
    with open_cell(profile, f"udp://127.0.0.1:{rt.port}?local_port=0", f"serial://{laser.path}?baud=115200",
                   period=0.002, reply_timeout=1.0) as hw:
        rows = np.array([[50 * k, 50 * k, 0, 0, 0, 0] for k in range(1, 11)])  # the beam stays on the plate
        hw.motion.follow(rows)
        assert hw.motion.wait_idle(2.0)
        assert hw.motion.wait_cycles(40, 2.0)  # the servo lag settles
        status = hw.status()
        assert np.array_equal(status.current - status.reference, rows[-1])
        assert status.connection == "connected" and status.fault is None
        # The laser of the cell: what the simulated one measures there, to the protocol's 1 nm.
        cell.laser_noise_mm = 0.0
        assert hw.read_laser() == pytest.approx(cell.distance_mm(), abs=1e-6) and cell.distance_mm() is not None
    assert hw.status().connection == "closed"


def test_fast_cycles_are_refused_off_loopback(profile):
    with pytest.raises(InputError, match="under 10 ms"):
        open_cell(profile, "udp://192.0.2.1:5555?local_port=0", "loop://", period=0.002)


def test_mixing_a_simulated_robot_with_a_real_laser_is_refused(profile):
    with pytest.raises(InputError, match="come together"):
        open_cell(profile, "sim", "/dev/ttyUSB0")


def test_planecal_emulate_serves_both_protocols_until_terminated(tmp_path):
    import signal
    import subprocess
    import sys

    proc = subprocess.Popen([sys.executable, "-m", "planecal_core.cli", "emulate", "rt", "laser", "--profile",
                             str(MC70), "--rt-port", "0", "--seed", "9", "--truth",
                             str(tmp_path / "truth.json")], stdout=subprocess.PIPE, text=True)
    try:
        rt_line, laser_line = proc.stdout.readline(), proc.stdout.readline()
        assert rt_line.startswith("rt: udp://127.0.0.1:") and laser_line.startswith("laser: /dev/")
        robot = RtRobot(UdpTransport("127.0.0.1", int(rt_line.rsplit(":", 1)[1]), 0))
        laser = ZsLaser(SerialTransport(laser_line.split(": ")[1].strip(), 115200, 1.0))
        robot.send(np.zeros(6, dtype=np.int64))
        status = robot.receive(2.0)
        assert status is not None and np.all(status.reference == 8388608)
        assert laser.read() is None  # home: the beam misses the plate
        robot.close()
        laser.close()
        assert (tmp_path / "truth.json").exists()
    finally:
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(5) == 0


def test_closing_the_cell_mid_run_stops_motion_and_ends_the_run(profile, tmp_path):
    from planecal_core.sampling import plan_for_cell, run_plan

    hw = open_cell(profile, "sim:3", period=0.002)
    plan = plan_for_cell(hw, "calibration")
    run = run_plan(hw, plan)
    hw.motion.wait_cycles(20, 2)
    snap = run.snapshot()
    assert snap.phase == "moving" and snap.total == 1 and snap.eta_s > 0 and snap.joints.shape == (6,)
    hw.close()
    assert run.join(2)
    assert run.snapshot().fault and "closed" in run.snapshot().fault
    # The loop has ended, and what the cell received is, message for message,
    # what the loop reported sending: nothing went out unreported or after it.
    assert not hw.motion.runner.running
    received = np.array([d for _, d in hw.sim.command_log])
    sent = np.array([d for _, _, d in hw.motion.sent])
    assert hw.sim.messages == hw.motion.cycles == len(received) == len(sent) > 20
    assert np.array_equal(received, sent)
    assert np.all(np.abs(np.diff(received, axis=0)) <= 50)
    # The path was cut short: the cell holds the last delta sent, short of the target.
    assert np.array_equal(hw.sim.delta, received[-1])
    assert not np.array_equal(hw.sim.delta, plan.targets[0].delta)
