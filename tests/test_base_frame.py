"""The robot's base frame in the world (issue 10, contract 3): ``[robot] base = { xyz, rpy }``.

Plates live in the world; the model carries every link frame there. A cell
whose base and plates move by the same transform measures the same
distances.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from planecal_core import calibrate, load_profile, save_profile
from planecal_core.cli import main
from planecal_core.model import SystemModel, actuators_from_counts, actuators_from_samples
from planecal_core.profile import BaseTable
from planecal_core.samples import load_samples
from planecal_core.transforms import transform_from_xyz_rpy
from planecal_core.truth import load_truth
from tests.support.checks import assert_jacobian_matches_central_differences
from tests.support.paths import MC70_3PLANES
from tests.support.synthetic import make_samples, make_truth

XYZ = [0.4, -0.25, 0.12]
RPY = [0.05, -0.08, 0.7]


def moved(profile, xyz=XYZ, rpy=RPY):
    """The same cell with the robot's base at (xyz, rpy) in the world: its plates moved with it."""
    T = transform_from_xyz_rpy(xyz, rpy)
    return replace(profile, robot=replace(profile.robot, base=BaseTable(xyz=xyz, rpy=rpy)),
                   planes=tuple(plate.transformed(T) for plate in profile.planes))


def _state(profile, samples, x=None):
    model = SystemModel.from_profile(profile, joints=(1, 2, 3, 4, 5, 6))
    x = model.initial_parameters(profile) if x is None else x
    return model, x, actuators_from_counts(samples.counts, profile.zero, profile.gain)


def test_rotation_is_rz_ry_rx():
    rx, ry, rz = RPY
    cx, sx, cy, sy, cz, sz = np.cos(rx), np.sin(rx), np.cos(ry), np.sin(ry), np.cos(rz), np.sin(rz)
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    T = transform_from_xyz_rpy(XYZ, RPY)
    np.testing.assert_allclose(T[:3, :3], Rz @ Ry @ Rx, atol=1e-15)
    np.testing.assert_array_equal(T[:3, 3], XYZ)


def test_base_and_plates_moved_together_predict_the_same_distances(mc70_3planes, rng):
    samples = make_samples(mc70_3planes, make_truth(mc70_3planes, rng), rng, 24)
    model, x, a = _state(mc70_3planes, samples)
    world = moved(mc70_3planes)
    world_model, world_x, _ = _state(world, samples)
    offsets = rng.uniform(-0.01, 0.01, 6)
    x[:6], world_x[:6] = offsets, offsets
    expected = model.distances(x, a, samples.planes)
    np.testing.assert_allclose(world_model.distances(world_x, a, samples.planes), expected, rtol=0, atol=1e-12)
    # The base matters: the moved plates without it measure something else.
    unmoved = replace(world, robot=replace(world.robot, base=None))
    unmoved_model, unmoved_x, _ = _state(unmoved, samples)
    assert not np.allclose(unmoved_model.distances(unmoved_x, a, samples.planes), expected, atol=1e-3)
    # The joints' and the sensor's columns of the Jacobian are frame-free too.
    J = model.jacobian(x, model.state(x, a, samples.planes), samples.planes)
    world_J = world_model.jacobian(world_x, world_model.state(world_x, a, samples.planes), samples.planes)
    np.testing.assert_allclose(world_J[:, :11], J[:, :11], rtol=1e-9, atol=1e-12)


def test_jacobian_with_a_base_matches_central_differences(mc70_3planes, rng):
    profile = moved(mc70_3planes)
    samples = make_samples(mc70_3planes, make_truth(mc70_3planes, rng), rng, 12)
    model, x, a = _state(profile, samples)
    x[:6] = rng.uniform(-0.01, 0.01, 6)
    assert_jacobian_matches_central_differences(model, x, a, samples.planes)


def test_batch_with_a_base_equals_a_loop(mc70_3planes, rng):
    profile = moved(mc70_3planes)
    samples = make_samples(mc70_3planes, make_truth(mc70_3planes, rng), rng, 9)
    model, x, a = _state(profile, samples)
    x[:6] = rng.uniform(-0.01, 0.01, 6)
    batch = model.state(x, a, samples.planes)
    for i in range(len(samples)):
        one = model.state(x, a[i : i + 1], samples.planes[i : i + 1])
        assert one.distances[0] == pytest.approx(batch.distances[i], abs=1e-15)
        np.testing.assert_allclose(one.jacobian[0], batch.jacobian[i], atol=1e-14)


def test_base_is_saved_and_read_back(mc70_3planes, tmp_path):
    profile = moved(mc70_3planes)
    save_profile(profile, tmp_path / "world.toml")
    text = (tmp_path / "world.toml").read_text()
    assert "base = { xyz = [0.4, -0.25, 0.12], rpy = [0.05, -0.08, 0.7] }" in text
    again = load_profile(tmp_path / "world.toml")
    np.testing.assert_array_equal(again.base, profile.base)
    # Left out, it is the identity and is not written.
    assert np.array_equal(mc70_3planes.base, np.eye(4))
    save_profile(mc70_3planes, tmp_path / "plain.toml")
    assert "base" not in (tmp_path / "plain.toml").read_text()


def test_in_robot_base_gives_back_the_plates_in_the_base_frame(mc70_3planes):
    back = moved(mc70_3planes).in_robot_base()
    assert back.robot.base is None
    for plate, original in zip(back.planes, mc70_3planes.planes, strict=True):
        np.testing.assert_allclose(plate.point, original.point, atol=1e-14)
        np.testing.assert_allclose(plate.normal, original.normal, atol=1e-14)


@pytest.mark.parametrize(("value", "where"), [
    ("{ xyz = [0.1, 0.2], rpy = [0.0, 0.0, 0.0] }", "robot.base.xyz: expected an array of 3 numbers"),
    ("{ xyz = [0.1, 0.2, 0.3], rpy = [0.0, 0.0, 0.0, 0.0] }", "robot.base.rpy: expected an array of 3 numbers"),
    ("{ xyz = [0.1, 0.2, nan], rpy = [0.0, 0.0, 0.0] }", "robot.base.xyz: expected finite numbers"),
    ("{ xyz = [0.1, 0.2, 0.3], rpy = [0.0, inf, 0.0] }", "robot.base.rpy: expected finite numbers"),
    ("{ xyz = [0.1, 0.2, 0.3], rpy = ['a', 0.0, 0.0] }", "robot.base.rpy: expected an array of 3 numbers"),
    ("{ xyz = [0.1, 0.2, 0.3], rot = [0.0, 0.0, 0.0] }", "robot.base.rot: unknown key"),
    ("[0.1, 0.2, 0.3]", "robot.base: expected a table"),
])
def test_a_bad_base_exits_2_naming_its_key(tmp_path, capsys, value, where):
    text = MC70_3PLANES.read_text().replace('name = "NACHI MC70"\n', f'name = "NACHI MC70"\nbase = {value}\n', 1)
    assert f"base = {value}" in text
    (tmp_path / "bad.toml").write_text(text)
    code = main(["simulate", "--profile", str(tmp_path / "bad.toml"), "--count", "3", "--out",
                 str(tmp_path / "s.txt"), "--truth", str(tmp_path / "t.json")])
    err = capsys.readouterr().err
    assert code == 2
    assert where in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1


@pytest.mark.slow
def test_simulate_with_a_base_calibrates_to_the_truth(mc70_3planes, tmp_path):
    """`planecal simulate` plans in the robot's frame and measures world plates: the fit recovers the offsets."""
    profile = moved(mc70_3planes)
    save_profile(profile, tmp_path / "world.toml")
    assert main(["simulate", "--profile", str(tmp_path / "world.toml"), "--count", "40", "--seed", "3", "--out",
                 str(tmp_path / "s.txt"), "--truth", str(tmp_path / "t.json")]) == 0
    world = load_profile(tmp_path / "world.toml")
    samples = load_samples(tmp_path / "s.txt", world)
    truth = load_truth(tmp_path / "t.json")
    result = calibrate(world, samples)
    rms_mm, _ = result.residual_stats()
    assert rms_mm < 0.04  # as the same cell without a base (22 um): the base is applied where the cell measures
    true = truth.offsets(world)
    for i, j in enumerate(result.joints):
        assert abs(result.parameters[i] - true[j - 1]) < 3 * result.std[i], f"joint {j}"
    # The model without the base cannot explain the readings.
    plain = replace(world, robot=replace(world.robot, base=None))
    model = SystemModel.from_profile(plain)
    d = model.distances(model.initial_parameters(plain), actuators_from_samples(samples, plain), samples.planes)
    assert np.nanmax(np.abs(d - samples.distances)) > 0.01
