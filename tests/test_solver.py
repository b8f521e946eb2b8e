import dataclasses
import json

import numpy as np
import pytest

from planecal_core import calibrate
from planecal_core.errors import InputError
from synthetic import make_samples, make_truth


def _data(profile, seed, n):
    rng = np.random.default_rng(seed)
    truth = make_truth(profile, rng)
    return truth, make_samples(profile, truth, rng, n)


@pytest.mark.parametrize("robot,seed", [("mc70", 1), ("mc70", 2), ("mc70_3planes", 3), ("ur5", 4)])
def test_recovers_joint_offsets_within_three_reported_sigma(robot, seed, request):
    profile = request.getfixturevalue(robot)
    truth, samples = _data(profile, seed, 100)
    result = calibrate(profile, samples)
    assert result.success and result.converged
    true_zero = truth.encoder_zero
    for j in (2, 3, 4, 5):
        std = result.encoder_zero_std[j - 1]
        assert 0 < std < 20, f"joint {j}: std {std} counts"
        assert abs(result.encoder_zero[j - 1] - true_zero[j - 1]) < 3 * std, f"joint {j}"
    # Joints not calibrated keep the profile's zero and report no spread.
    assert result.encoder_zero[0] == profile.zero[0] and result.encoder_zero_std[0] == 0
    # The residuals come down to the simulated noise (2 um laser, 2e-5 rad joints).
    rms, _ = result.residual_stats()
    rms0, _ = result.residual_stats(initial=True)
    assert rms < 0.01 < rms0


def test_recovers_sensor_and_planes_within_three_sigma(mc70_3planes):
    truth, samples = _data(mc70_3planes, 5, 120)
    result = calibrate(mc70_3planes, samples)
    names = result.names
    expected = {"sensor.o_x": truth.sensor_origin[0], "sensor.o_y": truth.sensor_origin[1],
                "sensor.o_z": truth.sensor_origin[2], "sensor.phi_y": truth.sensor_phi[0],
                "sensor.phi_z": truth.sensor_phi[1]}
    for k in range(3):
        for c, axis in enumerate("xyz"):
            expected[f"plane{k + 1}.n_{axis}"] = truth.n_tildes[k, c]
    for name, value in expected.items():
        i = names.index(name)
        assert abs(result.parameters[i] - value) < 3 * result.std[i], name


def test_joints_1_and_6_are_named_unidentifiable_on_one_plane(mc70):
    truth, samples = _data(mc70, 6, 80)
    result = calibrate(mc70, samples, joints=(1, 2, 3, 4, 5, 6))
    assert sorted(u.name for u in result.unidentifiable) == ["joint1", "joint6"]
    joint6 = next(u for u in result.unidentifiable if u.name == "joint6")
    assert "sensor.phi_z" in joint6.partners
    data = result.to_dict()
    assert sorted(data["unidentifiable"]) == ["joint1", "joint6"]
    by_name = {p["name"]: p for p in data["parameters"]}
    assert by_name["joint1"]["std"] is None and by_name["joint6"]["std"] is None
    assert data["encoder_zero_counts"][0] == mc70.zero[0]
    assert data["encoder_zero_std_counts"][5] == 0
    # The identifiable joints are still recovered.
    true_zero = truth.encoder_zero
    for j in (2, 3, 4, 5):
        assert abs(result.encoder_zero[j - 1] - true_zero[j - 1]) < 3 * result.encoder_zero_std[j - 1]


def test_outliers_are_eliminated_from_the_converged_fit_and_named_by_row(mc70):
    _, samples = _data(mc70, 7, 80)
    samples.distances[[9, 40]] += [0.4e-3, -0.3e-3]  # data rows 10 and 41
    result = calibrate(mc70, samples, outlier_sigma=4.0)
    assert result.outlier_rows == [10, 41]
    assert result.samples_used == 78
    assert sum(h.outliers_removed for h in result.history) == 2
    kept = calibrate(mc70, samples, eliminate_outliers=False)
    assert kept.outlier_rows == [] and kept.samples_used == 80


def test_clean_data_lose_no_samples_to_outlier_elimination(mc70):
    # The nominal model's errors are millimetres of systematic offset: eliminating
    # on them would throw away good samples, so elimination waits for convergence.
    _, samples = _data(mc70, 8, 80)
    result = calibrate(mc70, samples, outlier_sigma=2.5)
    assert len(result.outlier_rows) <= 2


def test_iteration_limit_and_history(mc70):
    _, samples = _data(mc70, 9, 60)
    result = calibrate(mc70, samples, max_iterations=1)
    assert result.iterations == 1 and not result.converged and "maximum" in result.reason
    assert [h.iteration for h in result.history] == [0, 1]
    full = calibrate(mc70, samples)
    rms = [h.rms_error for h in full.history]
    assert all(b <= a * (1 + 1e-12) for a, b in zip(rms, rms[1:])), "cost must never rise"
    assert full.history[0].samples_used == 60
    loose = calibrate(mc70, samples, improvement_limit=1e3)
    assert loose.converged and loose.iterations == 1


def test_large_initial_errors_converge_with_damping(mc70):
    rng = np.random.default_rng(10)
    truth = make_truth(mc70, rng, joint_error=0.02)
    truth = dataclasses.replace(truth, sensor_phi=truth.sensor_phi + [0.05, -0.05])
    samples = make_samples(mc70, truth, rng, 80)
    result = calibrate(mc70, samples)
    assert result.converged
    true_zero = truth.encoder_zero
    for j in (2, 3, 4, 5):
        assert abs(result.encoder_zero[j - 1] - true_zero[j - 1]) < 3 * result.encoder_zero_std[j - 1]


def test_too_few_samples_is_a_clear_error(mc70):
    _, samples = _data(mc70, 11, 10)
    with pytest.raises(InputError, match="10 samples cannot determine 12 parameters"):
        calibrate(mc70, samples)


def test_data_that_determine_nothing_give_names_not_nans(mc70):
    _, samples = _data(mc70, 12, 20)
    same = samples.subset(np.zeros(20, dtype=int))  # one pose read 20 times
    result = calibrate(mc70, same)
    assert len(result.unidentifiable) >= 10
    text = json.dumps(result.to_dict(), allow_nan=False)  # raises on NaN or inf
    assert "NaN" not in text
    assert np.all(np.isfinite(result.parameters))


def test_a_beam_pointing_away_from_the_plane_is_a_clear_error(mc70):
    _, samples = _data(mc70, 13, 30)
    flipped = mc70.with_calibration(mc70.zero, mc70.sensor_origin, mc70.sensor_phi + [np.pi, 0.0],
                                    [p.n_tilde for p in mc70.planes])
    with pytest.raises(InputError, match="pointing away from its plane"):
        calibrate(flipped, samples)


def test_zero_reference_counts_and_hex(mc70):
    _, samples = _data(mc70, 14, 60)
    result = calibrate(mc70, samples)
    assert list(result.encoder_zero_counts) == [int(round(z)) for z in result.encoder_zero]
    assert result.encoder_zero_hex[0] == "800000"
    assert all(int(h, 16) == c for h, c in zip(result.encoder_zero_hex, result.encoder_zero_counts))
