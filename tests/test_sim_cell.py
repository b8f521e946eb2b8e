"""The simulated cell: hidden truth, integer encoders, servo lag, brake, laser geometry."""

import json
import socket

import numpy as np
import pytest

from planecal_core.encoder import counts_from_joints
from planecal_core.hal import rt_protocol
from planecal_core.sampling import calibration_joints
from planecal_core.sim import RtEmulator, SimCell, make_truth
from planecal_core.truth import load_truth, save_truth


@pytest.fixture(scope="module")
def profile(mc70):
    return mc70


def at_calibration(profile, **options):
    start = np.rint(counts_from_joints(calibration_joints(profile), profile.zero, profile.gain, profile.coupling))
    return SimCell(profile, seed=5, start_counts=start, **options)


def test_truth_errors_are_within_the_stated_bounds_and_round_trip_as_json(profile, tmp_path):
    truth = make_truth(profile, seed=11)
    offsets = truth.offsets(profile)
    assert np.all(np.abs(offsets) <= 3e-3) and np.any(offsets != 0)
    assert 0 < np.linalg.norm(truth.sensor_origin - profile.sensor_origin) <= 0.01
    assert np.all(np.abs(truth.sensor_phi - profile.sensor_phi) <= 0.02)
    tilt = np.arccos(np.clip(np.dot(truth.plates[0].normal, profile.planes[0].normal), -1, 1))
    assert 0 < tilt < 0.04
    save_truth(truth, tmp_path / "t.json")
    back = load_truth(tmp_path / "t.json")
    np.testing.assert_allclose(back.encoder_zero, profile.zero - profile.gain * offsets, rtol=0, atol=1e-6)
    np.testing.assert_array_equal(back.plates[0].point, truth.plates[0].point)
    np.testing.assert_allclose(back.n_tildes, truth.n_tildes, rtol=1e-12)
    assert json.loads((tmp_path / "t.json").read_text())["seed"] == 11 and back.seed == 11
    np.testing.assert_array_equal(make_truth(profile, seed=11).encoder_zero, truth.encoder_zero)


def test_encoders_are_integer_counts_following_with_a_lag(profile):
    cell = SimCell(profile, seed=1)
    ref, cur = cell.command(np.array([50, 0, 0, 0, 0, 0]))
    assert cur.dtype == np.int64 and 0 < cur[0] - ref[0] < 50
    for _ in range(2, 40):
        ref, cur = cell.command(np.array([50, 0, 0, 0, 0, 0]))
    assert cur[0] - ref[0] == 50


def test_a_jump_over_60_counts_brakes_the_robot(profile):
    cell = SimCell(profile, seed=1)
    cell.command(np.array([60, 0, 0, 0, 0, 0]))
    assert not cell.braked
    for _ in range(30):
        _, before = cell.command(np.array([60, 0, 0, 0, 0, 0]))
    _, after = cell.command(np.array([121, 0, 0, 0, 0, 0]))
    assert cell.braked and "61 counts" in cell.brake_reason
    for _ in range(10):
        _, later = cell.command(np.array([121, 0, 0, 0, 0, 0]))
    assert np.array_equal(later, after) and np.array_equal(after, before)


def test_raw_udp_jump_to_the_emulator_brakes_it(profile):
    cell = SimCell(profile, seed=1)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        emulator = RtEmulator(cell).start()
        try:
            s.settimeout(1.0)
            s.sendto(rt_protocol.encode_command([0] * 6), emulator.address)
            ref, cur = rt_protocol.decode_status(s.recv(100))
            assert np.array_equal(ref, np.rint(profile.zero))
            s.sendto(rt_protocol.encode_command([0, 0, 100, 0, 0, 0]), emulator.address)
            s.recv(100)
            assert cell.braked
        finally:
            emulator.close()


def test_laser_reads_the_plate_in_range_with_2um_noise(profile):
    cell = at_calibration(profile)
    readings = np.array([cell.laser_reading() for _ in range(400)])
    exact = cell.distance_mm()
    assert 65 < exact < 95
    assert abs(readings.mean() - exact) < 0.001
    assert 0.0015 < readings.std() < 0.0025


def test_laser_is_out_of_range_too_far_and_off_the_plate(profile):
    cell = at_calibration(profile, joint_noise=0.0)
    base = cell.current_counts()
    # Joint 2 tilts the arm; far enough and the beam either leaves the range or the plate.
    outcomes = []
    for step in range(-40_000, 40_001, 4_000):
        cell.place(base + np.array([0, step, 0, 0, 0, 0]))
        outcomes.append(cell.distance_mm())
    assert outcomes[len(outcomes) // 2] is not None
    assert outcomes[0] is None and outcomes[-1] is None
    assert all(d is None or 65 <= d <= 95 for d in outcomes)


def test_laser_distance_matches_the_system_model_under_the_truth(profile):
    from planecal_core.model import SystemModel, actuators_from_counts

    cell = at_calibration(profile, joint_noise=0.0)
    t = cell.truth
    model = SystemModel.from_profile(profile, joints=(1, 2, 3, 4, 5, 6))
    x = model.layout.pack(t.offsets(profile), t.sensor_origin, t.sensor_phi, t.n_tildes)
    rng = np.random.default_rng(3)
    for _ in range(5):
        cell.place(cell.reference + rng.integers(-300, 300, 6))
        a = actuators_from_counts(cell.position[None, :], profile.zero, profile.gain)
        assert cell.distance_mm() == pytest.approx(model.distances(x, a, np.array([0]))[0] * 1e3, abs=1e-9)


class Clock:
    """A monotonic clock the test moves by hand."""

    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


def exchange(sock, port, delta):
    sock.sendto(rt_protocol.encode_command(delta), ("127.0.0.1", port))
    return rt_protocol.decode_status(sock.recvfrom(4096)[0])


def test_the_rt_emulator_serves_successive_sessions_from_where_the_robot_was_left(profile):
    cell = at_calibration(profile)
    start = cell.reference.copy()
    clock = Clock()
    emulator = RtEmulator(cell, clock=clock).start()
    pc = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    pc.bind(("127.0.0.1", 0))
    pc.settimeout(2.0)
    try:
        for k in range(41):  # session 1: 40 steps of 50 counts on joint 2
            clock.now += 0.01
            reference, current = exchange(pc, emulator.port, [0, 50 * k, 0, 0, 0, 0])
        assert np.array_equal(reference, start)
        for _ in range(30):  # the servo settles on the last command
            clock.now += 0.01
            reference, current = exchange(pc, emulator.port, [0, 2000, 0, 0, 0, 0])
        assert current[1] - start[1] == 2000
        # A pause mid-session, at a held delta, does not end the session.
        clock.now += 5.0
        reference, _ = exchange(pc, emulator.port, [0, 2000, 0, 0, 0, 0])
        assert np.array_equal(reference, start) and not cell.braked
        # Session 2, from the same port (the PC's fixed 5556) after a pause: it starts with a zero delta,
        # and its reference is where session 1 left the robot (no bit-jump brake).
        clock.now += 1.0
        reference, current = exchange(pc, emulator.port, [0, 0, 0, 0, 0, 0])
        assert not cell.braked, cell.brake_reason
        assert np.array_equal(reference, current) and reference[1] - start[1] == 2000
        assert emulator.sessions == 2
        # Session 3, from another port at once.
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as other:
            other.bind(("127.0.0.1", 0))
            other.settimeout(2.0)
            clock.now += 0.01
            exchange(other, emulator.port, [0, 0, 0, 0, 0, 0])
        assert emulator.sessions == 3 and not cell.braked
    finally:
        pc.close()
        emulator.close()


def test_the_rt_emulator_refuses_ports_out_of_range_before_it_serves(profile):
    from planecal_core.errors import InputError

    with pytest.raises(InputError, match="reply port: expected 1 to 65535, got 70000"):
        RtEmulator(at_calibration(profile), reply_port=70000)
    with pytest.raises(InputError, match="rt port: expected 0 .* to 65535, got 99999"):
        RtEmulator(at_calibration(profile), port=99999)
