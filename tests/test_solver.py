import dataclasses
import json
from dataclasses import replace

import numpy as np
import pytest

from planecal_core import calibrate
from planecal_core.calibration import solver_options
from planecal_core.errors import FitError, InputError
from planecal_core.profile import dict_from_profile, profile_from_dict
from planecal_core.report_text import parameter_rows, zero_rows
from planecal_core.solver import NULL_RCOND, Linearization, SolverOptions
from tests.support.synthetic import make_samples, make_truth


def options(profile, **changes):
    """The profile's solver options with `changes`."""
    return replace(solver_options(profile), **changes)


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
    assert "sensor.phi_z" in [p.name for p in joint6.partners]
    data = result.to_dict()
    assert sorted(data["unidentifiable"]) == ["joint1", "joint6"]
    by_name = {p["name"]: p for p in data["parameters"]}
    assert by_name["joint1"]["std"] is None and by_name["joint6"]["std"] is None
    assert data["encoder_zero_counts"][0] == mc70.zero[0]
    assert data["encoder_zero_std_counts"][0] is None and data["encoder_zero_std_counts"][5] is None
    # The identifiable joints are still recovered.
    true_zero = truth.encoder_zero
    for j in (2, 3, 4, 5):
        assert abs(result.encoder_zero[j - 1] - true_zero[j - 1]) < 3 * result.encoder_zero_std[j - 1]


def test_outliers_are_eliminated_from_the_converged_fit_and_named_by_row(mc70):
    _, samples = _data(mc70, 7, 80)
    samples.distances[[9, 40]] += [0.4e-3, -0.3e-3]  # data rows 10 and 41
    result = calibrate(mc70, samples, options=options(mc70, outlier_sigma=4.0))
    assert result.outlier_rows == (10, 41)
    assert result.samples_used == 78
    assert sum(h.outliers_removed for h in result.history) == 2
    kept = calibrate(mc70, samples, options=options(mc70, eliminate_outliers=False))
    assert kept.outlier_rows == () and kept.samples_used == 80


def test_clean_data_lose_no_samples_to_outlier_elimination(mc70):
    # The nominal model's errors are millimetres of systematic offset: eliminating
    # on them would throw away good samples, so elimination waits for convergence.
    _, samples = _data(mc70, 8, 80)
    result = calibrate(mc70, samples, options=options(mc70, outlier_sigma=2.5))
    assert len(result.outlier_rows) <= 2


def test_iteration_limit_and_history(mc70):
    _, samples = _data(mc70, 9, 60)
    result = calibrate(mc70, samples, options=options(mc70, max_iterations=1))
    assert not result.converged and "maximum of 1 iterations" in result.reason
    # The robust start and each least-squares pass have a budget of their own.
    stages = [h.stage for h in result.history[1:]]
    assert stages == [0, 1] and [h.iteration for h in result.history] == [0, 1, 2] and result.iterations == 2
    full = calibrate(mc70, samples)
    # The least-squares cost never rises within a pass (the robust start lowers its own loss instead).
    for stage in {h.stage for h in full.history if h.stage > 0}:
        rms = [h.rms_error for h in full.history if h.stage == stage]
        assert all(b <= a * (1 + 1e-12) for a, b in zip(rms, rms[1:])), "cost must never rise"
    assert full.history[0].samples_used == 60
    # A limit that every correction is below does not stop a fit whose cost can still fall.
    loose = calibrate(mc70, samples, options=options(mc70, improvement_limit=1e3))
    assert loose.converged and loose.iterations > 1
    np.testing.assert_allclose(loose.parameters, full.parameters, atol=0.01 * full.std.min())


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
    with pytest.raises(FitError, match="10 samples cannot determine 12 parameters"):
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
    with pytest.raises(FitError, match="pointing away from its plane"):
        calibrate(flipped, samples)


def test_zero_reference_counts_and_hex(mc70):
    _, samples = _data(mc70, 14, 60)
    result = calibrate(mc70, samples)
    assert list(result.encoder_zero_counts) == [int(round(z)) for z in result.encoder_zero]
    assert result.encoder_zero_hex[0] == "800000"
    assert all(int(h, 16) == c for h, c in zip(result.encoder_zero_hex, result.encoder_zero_counts))


def test_calibrate_takes_its_solver_options_from_the_profile(mc70):
    _, samples = _data(mc70, 15, 60)
    data = dict_from_profile(mc70)
    data["calibration"].update(max_iterations=1, improvement_limit=1e-3, outlier_sigma=2.5, eliminate_outliers=False)
    profile = profile_from_dict(data)
    assert solver_options(profile) == SolverOptions(1, 1e-3, 2.5, False)
    result = calibrate(profile, samples)
    assert result.options == solver_options(profile)
    assert result.iterations == 1 and "maximum of 1 iterations" in result.reason
    # Given options win over the profile's.
    given = calibrate(profile, samples, options=SolverOptions())
    assert given.options == SolverOptions() and given.converged and given.iterations > 1


def test_outlier_elimination_that_leaves_too_few_samples_is_a_fit_error(mc70):
    _, samples = _data(mc70, 16, 14)
    with pytest.raises(FitError, match="outlier elimination left [0-9]+ samples, too few for 12 parameters"):
        calibrate(mc70, samples, options=options(mc70, outlier_sigma=0.2))


def test_a_sample_on_a_plane_the_profile_lacks_is_input_not_a_fit_error(mc70_3planes, mc70):
    _, samples = _data(mc70_3planes, 17, 30)
    with pytest.raises(InputError, match="names plane 2, but the profile has 1 plane") as error:
        calibrate(mc70, samples)
    assert not isinstance(error.value, FitError)


def test_unidentifiable_parameters_show_no_std_in_the_tables(mc70):
    _, samples = _data(mc70, 18, 80)
    result = calibrate(mc70, samples, joints=(1, 2, 3, 4, 5, 6))
    rows = {row[0]: row for row in parameter_rows(result)}
    assert rows["joint1"][5] is None and rows["joint6"][5] is None
    assert rows["joint2"][5] == pytest.approx(result.std[result.names.index("joint2")] * 1e3)
    stds = [row[5] for row in zero_rows(result)]
    assert stds[0] is None and stds[5] is None
    assert stds[1:5] == pytest.approx(list(result.encoder_zero_std[1:5])) and all(s > 0 for s in stds[1:5])
    assert not result.free[[0, 5]].any() and result.free[1:].sum() == len(result.names) - 2
    np.testing.assert_array_equal(np.diag(result.correlation), result.free)
    assert not result.correlation[[0, 5]].any() and not result.correlation[:, [0, 5]].any()


def test_linearization_near_the_null_threshold_keeps_its_digits():
    # A direction the data barely determine, above the null threshold: the
    # normal matrix alone would lose its smallest singular value to rounding.
    rng = np.random.default_rng(19)
    U, _ = np.linalg.qr(rng.normal(size=(200, 6)))
    V, _ = np.linalg.qr(rng.normal(size=(6, 6)))
    J = (U * [1.0, 0.5, 0.1, 1e-2, 1e-4, 1e-7]) @ V.T
    norms = np.linalg.norm(J, axis=0)
    _, S, Vt = np.linalg.svd(J / norms, full_matrices=False)
    assert NULL_RCOND < S[-1] / S[0] < 1e-6
    lin = Linearization.at(J, variance=4.0)
    np.testing.assert_allclose(lin.singular_values, S, rtol=1e-6)
    expected = np.sqrt(np.sum((Vt.T / S) ** 2, axis=1)) / norms * 2.0
    np.testing.assert_allclose(lin.std, expected, rtol=1e-6)


@pytest.mark.parametrize("near_null", [False, True])
def test_linearization_of_rows_in_chunks_equals_that_of_the_rows_copied(near_null, monkeypatch):
    # The solver linearizes the rows in use, weighted, without copying the Jacobian: chunk by chunk.
    from planecal_core import model as model_module

    rng = np.random.default_rng(23)
    J = rng.normal(size=(101, 6))
    if near_null:
        # The normal matrix would lose this direction's digits: the chunked R factor is used.
        J[:, 5] = J[:, 4] + 1e-7 * rng.normal(size=101)
    r = rng.normal(size=101)
    rows = rng.uniform(size=101) > 0.2
    weights = rng.uniform(0.1, 1.0, size=101)
    free = np.array([True, True, False, True, True, True])
    root = np.sqrt(weights[rows])
    copied = Linearization.at(J[rows] * root[:, None], r[rows] * root, free)
    monkeypatch.setattr(model_module, "CHUNK", 16)
    chunked = Linearization.of_rows(J, r, rows, free, weights)
    assert chunked.full_rank() is (not near_null) is copied.full_rank()
    np.testing.assert_allclose(chunked.singular_values, copied.singular_values, rtol=1e-9)
    # Along a direction 1e-7 from null, rounding in J^T r is amplified 1e7-fold in either way.
    np.testing.assert_allclose(chunked.step(), copied.step(), rtol=1e-5 if near_null else 1e-9)
    np.testing.assert_allclose(chunked.std, copied.std, rtol=1e-7)
    assert chunked.variance == pytest.approx(copied.variance, rel=1e-12)


def test_a_fit_in_many_chunks_equals_the_fit_in_one(mc70_3planes, monkeypatch):
    # Above one chunk the solver lets each Jacobian go once linearized (memory), and computes it
    # again when a pass needs it: the same fit, outliers and all.
    from planecal_core import model as model_module

    truth, samples = _data(mc70_3planes, 29, 120)
    distances = samples.distances.copy()
    distances[[5, 60]] += [0.003, -0.002]
    samples = replace(samples, distances=distances)
    whole = calibrate(mc70_3planes, samples)
    monkeypatch.setattr(model_module, "CHUNK", 16)
    chunked = calibrate(mc70_3planes, samples)
    assert chunked.converged and chunked.iterations == whole.iterations
    assert chunked.outlier_rows == whole.outlier_rows and len(whole.outlier_rows) >= 2
    np.testing.assert_allclose(chunked.encoder_zero, whole.encoder_zero, rtol=0, atol=1e-4)  # summation order
    np.testing.assert_allclose(chunked.encoder_zero_std, whole.encoder_zero_std, rtol=1e-8)
