"""The solver's robust start: gross outliers never steer the fit, each pass has its own budget."""

from dataclasses import replace

import numpy as np
import pytest

from planecal_core import calibrate
from planecal_core.calibration import solver_options
from planecal_core.errors import FitError
from planecal_core.solver import robust_scale
from tests.support.outliers import plant_outliers
from tests.support.synthetic import make_samples, make_truth


def _data(profile, seed, n):
    rng = np.random.default_rng(seed)
    truth = make_truth(profile, rng)
    return truth, make_samples(profile, truth, rng, n)


def _joint_deviation(result, reference):
    """Largest |offset - reference offset| / reported sigma over the calibrated joints."""
    index = [result.names.index(f"joint{j}") for j in result.joints]
    return float(np.max(np.abs(result.parameters[index] - reference.parameters[index]) / result.std[index]))


@pytest.mark.parametrize("seed", [101, 102, 103])
def test_ten_percent_gross_outliers_recover_the_clean_fit_within_three_sigma(mc70, seed):
    # The quick version of benchmarks/bench_outliers.py: distances 10-1000 mm off, counts 1e3-1e5 off.
    _, samples = _data(mc70, seed, 120)
    clean = calibrate(mc70, samples)
    planted = plant_outliers(samples, 0.10, np.random.default_rng(seed + 1000))
    result = calibrate(mc70, planted.samples)
    assert result.converged and result.accepted, result.quality.reason()
    assert _joint_deviation(result, clean) < 3.0
    # Every planted row is out: rejected as out of range or eliminated as an outlier.
    dropped = set(result.out_of_range_rows) | set(result.outlier_rows)
    assert set(planted.distance_rows + 1) | set(planted.count_rows + 1) <= dropped
    # ... and hardly a good one.
    assert len(dropped) <= len(planted.distance_rows) + len(planted.count_rows) + 1


def _shift_within_range(profile, samples, i, mm):
    """Move reading `i` by `mm` towards the middle of the sensor's range (so that it stays a reading)."""
    middle = profile.sensor_range.mean()
    samples.distances[i] += mm * 1e-3 * (1 if samples.distances[i] < middle else -1)
    assert profile.sensor_range[0] < samples.distances[i] < profile.sensor_range[1]


def test_a_reading_off_within_the_range_has_no_weight_from_the_first_iteration(mc70):
    _, samples = _data(mc70, 104, 100)
    clean = calibrate(mc70, samples)
    shifted = samples.subset(np.arange(100))
    _shift_within_range(mc70, shifted, 17, 12.0)
    result = calibrate(mc70, shifted)
    assert result.accepted and 18 in result.outlier_rows and result.out_of_range_rows == ()
    # The robust start gave the row no weight: it never counted among the iterations' samples.
    robust = [h for h in result.history if h.stage == 0 and h.iteration > 0]
    assert robust and all(h.samples_used <= 99 for h in robust)
    assert _joint_deviation(result, clean) < 3.0


def test_the_final_fit_and_its_std_are_plain_least_squares_on_the_rows_kept(mc70):
    _, samples = _data(mc70, 105, 80)
    _shift_within_range(mc70, samples, 5, 8.0)
    samples.distances[50] -= 0.2e-3
    robust = calibrate(mc70, samples)
    assert {6, 51} <= set(robust.outlier_rows)
    kept = samples.subset(robust.used)
    plain = calibrate(mc70, kept, options=replace(solver_options(mc70), eliminate_outliers=False))
    np.testing.assert_allclose(robust.parameters, plain.parameters, atol=1e-3 * plain.std.min())
    np.testing.assert_allclose(robust.std, plain.std, rtol=1e-6)


def test_each_pass_has_its_own_iteration_budget(mc70):
    truth, samples = _data(mc70, 106, 80)
    samples.distances[[9, 40]] += [0.4e-3, -0.3e-3]
    budget = 3
    result = calibrate(mc70, samples, options=replace(solver_options(mc70), max_iterations=budget))
    assert result.converged, result.reason
    stages = [h.stage for h in result.history[1:]]
    assert all(stages.count(k) <= budget for k in set(stages))
    # Together they took more iterations than one budget: a shared budget would have stopped the fit.
    assert result.iterations > budget
    assert set(result.outlier_rows) == {10, 41}


def test_a_huge_improvement_limit_does_not_stop_on_the_nominal_values(mc70):
    truth, samples = _data(mc70, 107, 80)
    result = calibrate(mc70, samples, options=replace(solver_options(mc70), improvement_limit=1e300))
    assert result.converged and result.accepted and result.iterations >= 1
    assert np.all(result.encoder_zero[1:5] != mc70.zero[1:5])
    for j in (2, 3, 4, 5):
        assert abs(result.encoder_zero[j - 1] - truth.encoder_zero[j - 1]) < 3 * result.encoder_zero_std[j - 1]


def test_an_outlier_threshold_that_removes_everything_is_a_fit_error(mc70):
    _, samples = _data(mc70, 108, 40)
    with pytest.raises(FitError, match="outlier elimination left 0 samples, too few for 12 parameters"):
        calibrate(mc70, samples, options=replace(solver_options(mc70), outlier_sigma=1e-10))


def test_robust_scale_is_the_noise_and_has_a_floor():
    rng = np.random.default_rng(109)
    r = rng.normal(0, 2e-6, 20_000)
    r[:2000] += 0.5  # 10% gross outliers hardly move it
    assert robust_scale(r, 12) == pytest.approx(2e-6 * 1.12, rel=0.05)
    assert robust_scale(np.zeros(12), 12) > 0
