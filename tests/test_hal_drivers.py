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
        # The servo lag settles (to well under the 1 nm of the protocol: 40 cycles leave 1e-6 of the last step,
        # about 1 nm of distance, which a loaded machine's lagging emulator can leave undone).
        assert hw.motion.wait_cycles(200, 5.0)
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


class ScriptedZs(LaserEmulator):
    """A ZS controller on a pty that answers each request as a script says, for the driver's error paths.

    `script` is a list of callables, one per request: each gets the pty's master and writes the answer (or
    nothing); a test waits on `wait_requests` instead of sleeping.
    """

    def __init__(self, script):
        import threading

        super().__init__(cell=None)
        self.script = list(script)
        self.seen_changed = threading.Condition()
        self.start()

    def answer(self):
        if self.script:
            self.script.pop(0)(self.master)
        with self.seen_changed:
            self.seen_changed.notify_all()

    @property
    def seen(self):
        return self.requests

    def wait_requests(self, n, timeout=5.0):
        with self.seen_changed:
            return self.seen_changed.wait_for(lambda: self.requests >= n, timeout)


def answer(mm):
    import os

    from planecal_core.hal import zs_protocol

    return lambda master: os.write(master, zs_protocol.encode_reading(mm))


def raw(data):
    import os

    return lambda master: os.write(master, data)


def silence(master):
    pass


@pytest.fixture
def scripted():
    made = []

    def make(*script):
        zs = ScriptedZs(script)
        made.append(zs)
        return zs, ZsLaser(SerialTransport(zs.path, 115200, 0.1))

    yield make
    for zs in made:
        zs.close()


def test_a_garbled_answer_is_asked_again_and_the_good_one_read(scripted):
    zs, driver = scripted(raw(b"+00#2520000\r"), answer(92.52))
    try:
        assert driver.read() == pytest.approx(92.52, abs=1e-6)
        assert zs.seen == 2 and driver.retried == 1
    finally:
        driver.close()


def test_a_lost_answer_is_asked_again(scripted):
    zs, driver = scripted(silence, answer(75.0))
    try:
        assert driver.read() == pytest.approx(75.0, abs=1e-6)
        assert driver.retried == 1
    finally:
        driver.close()


def test_a_late_answer_is_never_taken_for_the_next_ones(scripted):
    # Request 1: a partial answer ("-"), its rest late, only once the driver has asked again; request 2 then
    # gets its own answer as well. Whatever the driver reads, it must be the last request's 70 mm, never the
    # late 80 - 12.52 = 67.48 mm of request 1.
    zs, driver = scripted(raw(b"-"), lambda m: (raw(b"0012520000\r")(m), answer(71.0)(m)), answer(70.0),
                          answer(70.0))
    try:
        assert driver.read() == pytest.approx(70.0, abs=1e-6)
        assert driver.retried >= 2
    finally:
        driver.close()


def test_a_whole_late_answer_is_dropped_as_out_of_step(scripted):
    # Request 1 unanswered in time; its whole answer comes with the retry's: two frames for one request.
    zs, driver = scripted(silence, lambda m: (answer(60.0)(m), answer(61.0)(m)), answer(62.0))
    try:
        assert driver.read() == pytest.approx(62.0, abs=1e-6)
    finally:
        driver.close()


def test_a_laser_silent_to_every_retry_is_laser_silent(scripted):
    from planecal_core.hal import LaserSilent

    zs, driver = scripted()
    try:
        with pytest.raises(LaserSilent, match=r"laser /dev/\S+: no answer to 4 measurement requests"):
            driver.read()
        assert zs.wait_requests(4) and zs.seen == 4
    finally:
        driver.close()


def test_a_closed_pty_is_connection_lost_naming_the_laser(scripted):
    from planecal_core.hal import ConnectionLost

    zs, driver = scripted(answer(80.0))
    try:
        assert driver.read() == pytest.approx(80.0, abs=1e-6)
        zs.unplug()
        with pytest.raises(ConnectionLost) as caught:
            driver.read()
        assert str(caught.value).startswith(f"laser {zs.path}: connection lost (")
        assert "\n" not in str(caught.value)
    finally:
        driver.close()


def test_the_rt_socket_binds_the_interface_that_reaches_the_rt_host():
    transport = UdpTransport("127.0.0.1", 5555, 0)
    try:
        # Not 0.0.0.0: no other network hears the PC's port.
        assert transport.sock.getsockname()[0] == "127.0.0.1"
        assert transport.local_host == "127.0.0.1"
    finally:
        transport.close()
    everywhere = UdpTransport("127.0.0.1", 5555, 0, local_host="")
    try:
        assert everywhere.local_host == "0.0.0.0"
    finally:
        everywhere.close()


def test_the_rt_socket_for_a_remote_host_binds_the_interface_of_its_route():
    from planecal_core.errors import DeviceError
    from planecal_core.hal.transports import local_address_for

    try:
        address = local_address_for("192.0.2.1", 5555)  # TEST-NET-1: routed (by default) but never answers
    except DeviceError:
        pytest.skip("this machine has no route off loopback")
    transport = UdpTransport("192.0.2.1", 5555, 0)
    try:
        assert transport.local_host == address and address not in ("0.0.0.0", "127.0.0.1")
    finally:
        transport.close()
