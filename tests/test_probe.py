"""The touch probe (issue 10, contract 2): ``[sensor] kind = "probe"``, a tip that touches the plates.

A probe's row is the joints at a touch and the plate touched; its residual
is the tip's signed distance to that plate. The model's Jacobian is checked
against finite differences and a loop, the profile and the sample file at
their boundary, and the simulated probe cell's touches give back the true
offsets of joints 2-5.
"""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from planecal_core import calibrate, load_profile
from planecal_core.cli import main
from planecal_core.kinematics import flange2base_transforms
from planecal_core.measurement import MeasurementKind
from planecal_core.model import ParameterLayout, ProbeModel, SystemModel, actuators_from_samples
from planecal_core.samples import format_touch_row, load_samples, touch_header_line
from planecal_core.sim import make_truth, simulate_samples
from planecal_core.sim.touch import touch_joints
from planecal_core.truth import load_truth
from tests.support.checks import assert_jacobian_matches_central_differences
from tests.support.paths import EXAMPLE_PROBE_SAMPLES, EXAMPLE_PROBE_TRUTH, MC70_PROBE
from tests.test_base_frame import moved

ALL_JOINTS = (1, 2, 3, 4, 5, 6)


@pytest.fixture(scope="module")
def probe():
    return load_profile(MC70_PROBE)


@pytest.fixture(scope="module")
def touches(probe, tmp_path_factory):
    """60 simulated touches (20 a plate) and their truth."""
    folder = tmp_path_factory.mktemp("touches")
    simulate_samples(probe, 20, folder / "t.txt", folder / "t.json", seed=11)
    return load_samples(folder / "t.txt", probe), load_truth(folder / "t.json")


def _perturbed(model, profile, rng):
    x = model.initial_parameters(profile)
    x[: model.layout.n_joints] = rng.uniform(-0.01, 0.01, model.layout.n_joints)
    x[model.layout.origin] += rng.uniform(-2e-3, 2e-3, 3)
    return x


def test_the_probe_layout_holds_the_tip_in_place_of_the_laser(probe):
    model = SystemModel.from_profile(probe)
    assert isinstance(model, ProbeModel)
    assert model.layout.kind is MeasurementKind.PROBE
    assert model.layout.names[:7] == ("joint2", "joint3", "joint4", "joint5", "probe.tip_x", "probe.tip_y",
                                      "probe.tip_z")
    assert model.layout.size == 4 + 3 + 9
    np.testing.assert_array_equal(model.initial_parameters(probe)[4:7], [0.0, 0.0, 0.15])
    # The laser's layout is what it was.
    assert ParameterLayout((2, 3, 4, 5), 3).names[4:9] == ("sensor.o_x", "sensor.o_y", "sensor.o_z", "sensor.phi_y",
                                                           "sensor.phi_z")


def test_predicted_value_is_the_tips_signed_distance_to_its_plate(probe, touches, rng):
    samples, _ = touches
    model = SystemModel.from_profile(probe, ALL_JOINTS)
    x = _perturbed(model, probe, rng)
    a = actuators_from_samples(samples, probe)
    predicted = model.distances(x, a, samples.planes)
    qs = (a + x[:6]) @ probe.coupling.T
    T = flange2base_transforms(probe.dh, qs)
    tips = np.einsum("nij,j->ni", T[:, :3, :3], x[6:9]) + T[:, :3, 3]
    for i, (tip, k) in enumerate(zip(tips, samples.planes)):
        plate = probe.planes[k]
        # Positive on the side of the world origin: the plates' normals here face it.
        away = np.sign(np.dot(plate.point, plate.normal))
        assert predicted[i] == pytest.approx(-away * np.dot(tip - plate.point, plate.normal), abs=1e-12)


@pytest.mark.parametrize("with_base", [False, True])
def test_probe_jacobian_matches_central_differences(probe, touches, rng, with_base):
    profile = moved(probe) if with_base else probe
    samples, _ = touches
    model = SystemModel.from_profile(profile, ALL_JOINTS)
    x = _perturbed(model, profile, rng)
    a = actuators_from_samples(samples, profile)
    assert_jacobian_matches_central_differences(model, x, a, samples.planes)


def test_probe_batch_equals_a_loop(probe, touches, rng):
    samples, _ = touches
    model = SystemModel.from_profile(probe, ALL_JOINTS)
    x = _perturbed(model, probe, rng)
    a = actuators_from_samples(samples, probe)
    batch = model.state(x, a, samples.planes)
    for i in range(0, len(samples), 7):
        one = model.state(x, a[i : i + 1], samples.planes[i : i + 1])
        assert one.distances[0] == pytest.approx(batch.distances[i], abs=1e-15)
        np.testing.assert_allclose(one.jacobian[0], batch.jacobian[i], atol=1e-14)


def test_the_truth_touches_its_plates_within_the_probes_noise(probe, touches):
    samples, truth = touches
    x, layout = truth.parameters(probe)
    model = SystemModel.of(probe.dh, probe.coupling, layout, probe.base)
    # The truth's offsets apply to the reported joints: the tip is on its plate but for 5 um of noise.
    tips = model.distances(x, actuators_from_samples(samples, probe), samples.planes)
    assert np.std(tips) == pytest.approx(5e-6, rel=0.3)
    assert np.max(np.abs(tips)) < 30e-6


def _probe_profile(tmp_path, sensor):
    text = MC70_PROBE.read_text().replace('kind = "probe"\n', "").replace("tip = [0.0, 0.0, 0.15]\n", sensor)
    path = tmp_path / "p.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(("sensor", "message"), [
    ('kind = "touch"\ntip = [0.0, 0.0, 0.15]\n', "sensor.kind: expected one of 'laser', 'probe', got 'touch'"),
    ('kind = "probe"\n', "sensor.tip: missing (a probe sensor's)"),
    ('kind = "probe"\ntip = [0.0, 0.15]\n', "sensor.tip: expected an array of 3 numbers"),
    ('kind = "probe"\ntip = [0.0, inf, 0.15]\n', "sensor.tip: expected finite numbers"),
    ('kind = "probe"\ntip = [0.0, 0.0, 0.15]\norigin = [0.0, 0.0, 0.1]\n',
     "sensor.origin: not a key of a probe sensor"),
    ("tip = [0.0, 0.0, 0.15]\n", "sensor.origin: missing (a laser sensor's)"),
    ('kind = 3\ntip = [0.0, 0.0, 0.15]\n', "sensor.kind: expected a string"),
])
def test_a_bad_probe_sensor_exits_2_naming_its_key(tmp_path, capsys, sensor, message):
    path = _probe_profile(tmp_path, sensor)
    code = main(["calibrate", str(EXAMPLE_PROBE_SAMPLES), "--profile", str(path)])
    err = capsys.readouterr().err
    assert code == 2
    assert message in err
    assert len(err.strip().splitlines()) == 1


@pytest.mark.parametrize(("header", "row", "message"), [
    ("q1 q2 q3 q4 q5 q6 Dm plane", "1 2 3 4 5 6 80.0 1",
     "expected the header 'q1 q2 q3 q4 q5 q6 plane' of a probe's sample file"),
    ("q1_deg q2_deg q3_deg q4_deg q5_deg q6_deg", "1 2 3 4 5 6",
     "expected the header 'q1_deg q2_deg q3_deg q4_deg q5_deg q6_deg plane' of a probe's sample file"),
    ("q1_deg q2_deg q3_deg q4_deg q5_deg q6_deg plate", "1 2 3 4 5 6 1", "column 7: unknown column 'plate'"),
    ("q1_deg q2_deg q3_deg q4_deg q5_deg q6_deg plane", "1 2 3 4 5 6 4",
     "column 7 (plane): expected a plane number 1 to 3, got '4'"),
    ("q1_deg q2_deg q3_deg q4_deg q5_deg q6_deg plane", "1 2 3 4 x 6 1", "column 5 (q5_deg)"),
])
def test_a_bad_probe_sample_file_exits_2_naming_it(tmp_path, capsys, header, row, message):
    (tmp_path / "s.txt").write_text(f"{header}\n{row}\n")
    code = main(["calibrate", str(tmp_path / "s.txt"), "--profile", str(MC70_PROBE)])
    err = capsys.readouterr().err
    assert code == 2
    assert message in err
    assert len(err.strip().splitlines()) == 1


def test_probe_files_of_counts_and_of_angles_read_as_touches(probe, tmp_path):
    (tmp_path / "c.txt").write_text("Q1 q2 q3 q4 q5 q6 PLANE\n# a touch\n8388608 8388608 8388608 8388608 8388608 "
                                    "8388608 2\n")
    counts = load_samples(tmp_path / "c.txt", probe)
    np.testing.assert_array_equal(counts.planes, [1])
    np.testing.assert_array_equal(counts.distances, [0.0])
    samples = load_samples(EXAMPLE_PROBE_SAMPLES, probe)
    assert len(samples) == 90 and samples.joint_unit.key == "deg"
    assert np.all(samples.distances == 0.0) and set(samples.planes.tolist()) == {0, 1, 2}


def test_the_example_touches_recover_the_true_offsets(probe):
    """`examples/mc70_probe_samples.txt` (seed 7) gives back its truth's offsets of joints 2-5 within 3 sigma."""
    result = calibrate(probe, load_samples(EXAMPLE_PROBE_SAMPLES, probe))
    assert result.accepted
    true = load_truth(EXAMPLE_PROBE_TRUTH).offsets(probe)
    assert result.joints == (2, 3, 4, 5)
    for i, j in enumerate(result.joints):
        assert abs(result.parameters[i] - true[j - 1]) < 3 * result.std[i], f"joint {j}"
    rms_mm, _ = result.residual_stats()
    assert 0.002 < rms_mm < 0.008  # the probe's 5 um


def test_three_probed_plates_recover_joints_2_to_5_within_3_sigma_over_seeded_runs(probe, tmp_path):
    """Every seed: each of joints 2-5 within 3 reported sigma of the truth; the z-scores' spread near 1."""
    scores = []
    for seed in range(8):
        out, truth_path = tmp_path / f"s{seed}.txt", tmp_path / f"t{seed}.json"
        simulate_samples(probe, 30, out, truth_path, seed=seed)
        result = calibrate(probe, load_samples(out, probe))
        assert result.accepted, seed
        true = load_truth(truth_path).offsets(probe)
        z = [(result.parameters[i] - true[j - 1]) / result.std[i] for i, j in enumerate(result.joints)]
        assert np.all(np.abs(z) < 3), (seed, z)
        scores += z
    assert 0.5 < np.std(scores) < 1.6


def _touch_file(path, profile, truth, seed=5):
    """10 touches a plate of `truth`'s cell, the joints as a controller with `profile`'s zero reports them."""
    joints, planes, _ = touch_joints(profile, truth, 10, [0, 1, 2], np.random.default_rng(seed))
    path.write_text(touch_header_line() + "".join(format_touch_row(q, k + 1, 6) for q, k in zip(joints, planes)))
    return path


def test_calibrate_and_validate_a_probe_from_the_command_line(probe, tmp_path, capsys):
    """calibrate --json carries the tip; the saved profile is a probe's; validate's residuals are tip-to-plate."""
    calibrated = tmp_path / "cal.toml"
    assert main(["calibrate", str(EXAMPLE_PROBE_SAMPLES), "--profile", str(MC70_PROBE), "--json",
                 "--save-profile", str(calibrated)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out["sensor"]) == {"tip"}
    truth = load_truth(EXAMPLE_PROBE_TRUTH)
    np.testing.assert_allclose(out["sensor"]["tip"], truth.sensor_tip, atol=1e-4)
    saved = load_profile(calibrated)
    assert saved.measurement_kind is MeasurementKind.PROBE
    np.testing.assert_array_equal(saved.sensor.tip, out["sensor"]["tip"])
    assert saved.sensor.origin is None and saved.sensor.phi is None
    # New touches of the same cell, reported by a controller with the offsets entered (what the calibrated
    # profile of a file of angles describes), predicted by the calibrated profile.
    held_out = _touch_file(tmp_path / "new.txt", saved, truth)
    assert main(["validate", str(held_out), "--profile", str(calibrated), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["rows"] == 30 and len(report["residuals_mm"]) == 30
    assert report["rms_mm"] < 0.015
    # The nominal profile does not describe the cell: millimetres off.
    assert main(["validate", str(held_out), "--profile", str(MC70_PROBE), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["rms_mm"] > 1.0


def test_validate_refits_the_tip_of_a_new_probe(probe, tmp_path, capsys):
    """--refit sensor frees the probe's tip (another tool), nothing of the robot."""
    calibrated = tmp_path / "cal.toml"
    assert main(["calibrate", str(EXAMPLE_PROBE_SAMPLES), "--profile", str(MC70_PROBE), "--save-profile",
                 str(calibrated)]) == 0
    capsys.readouterr()
    cal = load_profile(calibrated)
    truth = load_truth(EXAMPLE_PROBE_TRUTH)
    new_tip = replace(truth, sensor_tip=truth.sensor_tip + np.array([1e-3, -0.5e-3, 2e-3]))
    path = _touch_file(tmp_path / "tool2.txt", cal, new_tip)
    assert main(["validate", str(path), "--profile", str(calibrated), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["rms_mm"] > 0.5
    assert main(["validate", str(path), "--profile", str(calibrated), "--refit", "sensor", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["rms_mm"] < 0.015


def test_make_truth_of_a_probe_draws_a_tip(probe):
    truth = make_truth(probe, seed=3)
    assert truth.sensor_origin is None and truth.sensor_phi is None
    assert 0 < np.linalg.norm(truth.sensor_tip - probe.sensor.tip) <= 0.01


def test_a_sampling_run_refuses_a_probe_before_anything_moves(tmp_path, capsys):
    code = main(["sample", "--sim", "--profile", str(MC70_PROBE), "--count", "3", "--out", str(tmp_path / "s.txt")])
    err = capsys.readouterr().err
    assert code == 2
    assert "sensor.kind: a sampling run reads a laser, the profile's sensor is a probe" in err
    assert not (tmp_path / "s.txt").exists()


def test_simulate_refuses_a_lasers_options_for_a_probe(tmp_path, capsys):
    code = main(["simulate", "--profile", str(MC70_PROBE), "--count", "3", "--fixed-distance", "80", "--out",
                 str(tmp_path / "s.txt"), "--truth", str(tmp_path / "t.json")])
    assert code == 2
    assert "given poses and a fixed distance are a laser's" in capsys.readouterr().err
    assert not (tmp_path / "s.txt").exists()


def test_simulated_touches_square_to_the_plates_without_random_orientation(probe, tmp_path):
    simulate_samples(probe, 5, tmp_path / "s.txt", None, seed=2, random_orientation=False)
    samples = load_samples(tmp_path / "s.txt", probe)
    T = flange2base_transforms(probe.dh, samples.joints)  # angles, in rad once loaded
    for axis, k in zip(T[:, :3, 2], samples.planes):
        assert np.dot(axis, -probe.planes[k].normal) > np.cos(np.radians(3.0))  # the true plates tilt 1 degree
