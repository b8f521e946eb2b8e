"""The quality gates: what makes a calibration fail, what only warns."""

import dataclasses
import json
from dataclasses import replace

import numpy as np
import pytest

from planecal_core import calibrate
from planecal_core.calibration import solver_options
from planecal_core.files import dumps_json
from planecal_core.profile import dict_from_profile, profile_from_dict
from planecal_core.quality import GateKind, Quality, QualityStatus, assess
from planecal_core.solver import Linearization
from tests.support.synthetic import make_samples, make_truth


def _data(profile, seed, n):
    rng = np.random.default_rng(seed)
    truth = make_truth(profile, rng)
    return truth, make_samples(profile, truth, rng, n)


def kinds(gates):
    return {g.kind for g in gates}


def test_a_good_fit_passes(mc70):
    _, samples = _data(mc70, 201, 80)
    result = calibrate(mc70, samples)
    assert result.quality.status is QualityStatus.OK and result.accepted
    assert result.quality.to_dict() == {"status": "ok", "warnings": [], "failed": []}


def test_as_many_samples_as_parameters_give_no_std_and_fail(mc70):
    _, samples = _data(mc70, 202, 12)
    result = calibrate(mc70, samples)
    assert result.dof == 0
    assert np.all(np.isnan(result.encoder_zero_std[1:5])), "no std from zero degrees of freedom"
    assert result.quality.status is QualityStatus.FAILED and not result.accepted
    assert GateKind.DEGREES_OF_FREEDOM in kinds(result.quality.failed)
    data = json.loads(dumps_json(result.to_dict()))
    assert data["encoder_zero_std_counts"][1:5] == [None] * 4
    assert all(p["std"] is None for p in data["parameters"])


def test_fewer_than_twice_the_parameters_fail_the_dof_gate(mc70):
    _, samples = _data(mc70, 203, 23)
    result = calibrate(mc70, samples)
    assert result.converged and np.all(np.isfinite(result.encoder_zero_std[1:5]))
    assert kinds(result.quality.failed) == {GateKind.DEGREES_OF_FREEDOM}
    assert "23 samples for 12 free parameters: at least 24 are needed" in result.quality.reason()
    assert calibrate(mc70, _data(mc70, 203, 24)[1]).quality.passed


def test_unidentifiable_joints_have_a_null_std_and_only_warn(mc70):
    _, samples = _data(mc70, 204, 80)
    result = calibrate(mc70, samples, joints=(1, 2, 3, 4, 5, 6))
    assert np.isnan(result.encoder_zero_std[[0, 5]]).all() and np.isfinite(result.encoder_zero_std[1:5]).all()
    assert result.quality.status is QualityStatus.WARNINGS and result.accepted
    assert [g.kind for g in result.quality.warnings].count(GateKind.UNIDENTIFIABLE) == 2
    data = json.loads(dumps_json(result.to_dict()))
    assert data["encoder_zero_std_counts"][0] is None and data["encoder_zero_std_counts"][5] is None


def test_one_pose_read_over_and_over_fails(mc70):
    _, samples = _data(mc70, 205, 30)
    same = samples.subset(np.zeros(120, dtype=int))
    result = calibrate(mc70, same)
    assert GateKind.REPEATED_ROWS in kinds(result.quality.failed) and not result.accepted
    assert "119 of the 120 samples in use repeat another row exactly" in result.quality.reason()


def test_some_repeated_rows_only_warn(mc70):
    _, samples = _data(mc70, 206, 60)
    twice = samples.subset(np.r_[np.arange(60), np.arange(10)])
    result = calibrate(mc70, twice)
    assert kinds(result.quality.warnings) == {GateKind.REPEATED_ROWS} and result.accepted


def test_the_joint_std_limit_comes_from_the_profile(mc70):
    _, samples = _data(mc70, 207, 60)
    result = calibrate(mc70, samples)
    worst = float(np.max(result.encoder_zero_std[1:5]))
    data = dict_from_profile(mc70)
    data["calibration"]["max_std_counts"] = worst / 2
    strict = profile_from_dict(data)
    assert strict.calibration.max_std_counts == worst / 2
    quality = assess(result, strict)
    assert GateKind.JOINT_STD in kinds(quality.failed)
    assert "above the limit" in quality.reason() and "max_std_counts" in quality.reason()
    assert calibrate(strict, samples).accepted is False
    assert mc70.calibration.max_std_counts == 100.0 and result.accepted


def test_not_converged_fails(mc70):
    _, samples = _data(mc70, 208, 60)
    result = calibrate(mc70, samples, options=replace(solver_options(mc70), max_iterations=1))
    assert not result.converged and GateKind.NOT_CONVERGED in kinds(result.quality.failed)
    assert result.quality.reason().startswith("not converged: stopped after the maximum of 1 iterations")


def test_a_residual_rms_above_the_expected_noise_only_warns(mc70):
    rng = np.random.default_rng(209)
    truth = make_truth(mc70, rng)
    samples = make_samples(mc70, truth, rng, 120, laser_noise=0.1e-3)
    result = calibrate(mc70, samples)
    assert kinds(result.quality.warnings) == {GateKind.RESIDUAL_RMS}
    assert result.quality.status is QualityStatus.WARNINGS and result.accepted


def test_quality_is_frozen():
    quality = Quality()
    with pytest.raises(dataclasses.FrozenInstanceError):
        quality.failed = ()
    assert quality.status is QualityStatus.OK and quality.passed and quality.reason() == ""


def test_no_variance_without_degrees_of_freedom():
    rng = np.random.default_rng(210)
    J = rng.normal(size=(4, 4))
    assert np.isnan(Linearization.at(J, rng.normal(size=4)).variance)
    assert np.isfinite(Linearization.at(J[:, :3], rng.normal(size=4)).std).all()


def test_a_condition_number_above_the_limit_only_warns(mc70, monkeypatch):
    from planecal_core import quality

    _, samples = _data(mc70, 210, 80)
    result = calibrate(mc70, samples)
    condition = result.condition_number
    assert 1 < condition < quality.CONDITION_WARNING and result.quality.status is QualityStatus.OK
    monkeypatch.setattr(quality, "CONDITION_WARNING", condition / 2)
    found = assess(result)
    assert kinds(found.warnings) == {GateKind.CONDITION_NUMBER} and found.passed
    assert found.warnings[0].message.startswith(f"condition number {condition:.3g} of the scaled Jacobian is above ")
    monkeypatch.setattr(quality, "CONDITION_WARNING", condition * 2)
    assert assess(result).status is QualityStatus.OK
