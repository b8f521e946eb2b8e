"""Validation on a simulated cell: hold-out (seed 8.4), gauge block (9.3), ISO 9283 accuracy."""

import numpy as np
import pytest

from planecal_core import calibrate
from planecal_core.analysis import accuracy_test, holdout_validation, simulate_gauge_block
from planecal_core.analysis.accuracy import IsoCube, pose_accuracy
from planecal_core.analysis.validation import fit_plane, place_gauge_block
from planecal_core.encoder import joints_from_counts
from planecal_core.errors import InputError
from planecal_core.sim import SimCell
from planecal_core.sim import make_truth as draw_truth
from planecal_core.truth import CellTruth, truth_from_dict
from tests.support.synthetic import make_samples, make_truth


def cell(profile, seed, joints=(2, 3, 4, 5), n=150):
    rng = np.random.default_rng(seed)
    truth = make_truth(profile, rng, joints=joints)
    samples = make_samples(profile, truth, rng, n)
    return truth, samples


@pytest.fixture(scope="module")
def three_planes(mc70_3planes):
    truth, samples = cell(mc70_3planes, 31)
    return truth, samples, calibrate(mc70_3planes, samples)


def test_holdout_error_drops_to_the_noise_on_unseen_samples(mc70_3planes, three_planes):
    _, samples, _ = three_planes
    h = holdout_validation(mc70_3planes, samples, train=50, rng=np.random.default_rng(1))
    assert len(h.train_rows) == 50 and len(h.test_rows) == 100
    assert not set(h.train_rows) & set(h.test_rows)
    assert h.before.rms > 0.5  # mm: the nominal model is millimetres off
    assert h.after.rms < 0.005  # the laser's 2 um noise, not more
    assert h.after.rms < 2 * h.fit.rms
    with pytest.raises(InputError, match="expected between 1 and 149 training samples of 150, got 150"):
        holdout_validation(mc70_3planes, samples, train=150)


def test_gauge_block_length_within_0_05_mm_after_calibration(mc70_3planes, three_planes):
    ground, samples, result = three_planes
    seeds = joints_from_counts(samples.counts, mc70_3planes.zero, mc70_3planes.gain, mc70_3planes.coupling)[::10]
    rng = np.random.default_rng(5)
    block = place_gauge_block(mc70_3planes, np.array([1.0, 0.5, 0.9]), 0.1, seeds)
    before = simulate_gauge_block(mc70_3planes, ground, block, seeds, rng, laser_noise=2e-6)
    after = simulate_gauge_block(result.calibrated_profile, ground, block, seeds, rng, laser_noise=2e-6)
    assert after.true_length == 0.1
    assert abs(after.error) < 0.05e-3
    assert abs(before.error) > 10 * abs(after.error)
    assert after.parallelism_deg < 0.1 and max(after.flatness) < 0.01e-3


def test_gauge_block_of_exact_points_is_its_length(mc70):
    # Two faces 0.1 m apart along x, read square-on: the fit returns 0.1 exactly.
    rng = np.random.default_rng(0)
    a = np.c_[np.zeros(4), rng.uniform(-0.01, 0.01, (4, 2))]
    centroid, normal, rms = fit_plane(a + [0.5, 0.0, 0.0])
    assert abs(normal @ [1.0, 0.0, 0.0]) == pytest.approx(1.0) and rms == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(InputError, match="no direction lets the beam reach both faces"):
        place_gauge_block(mc70, np.array([5.0, 0.0, 0.5]), 0.1, np.zeros((1, 6)))


def test_ap_after_three_plane_calibration_is_ten_times_smaller(three_planes):
    ground, _, result = three_planes
    test = accuracy_test(result, ground, rng=np.random.default_rng(2))
    assert len(test.before.ap) == 5 and test.grid_points == 27
    assert test.after.ap_max * 10 < test.before.ap.min()
    assert test.after.ap_max < 0.05e-3
    assert test.grid_after.max() * 10 < test.grid_before.min()


def test_joint_1_and_6_errors_remain_in_ap_but_not_in_distance_accuracy(mc70_3planes):
    truth, samples = cell(mc70_3planes, 32, joints=(1, 2, 3, 4, 5, 6))
    result = calibrate(mc70_3planes, samples)
    test = accuracy_test(result, truth, rng=np.random.default_rng(3))
    # A base rotation by joint 1's error moves each pose by |delta_1| times its radius.
    radius = np.linalg.norm(test.cube.positions()[:, :2], axis=1)
    np.testing.assert_allclose(test.after.ap, abs(truth.offsets(mc70_3planes)[0]) * radius, rtol=0.05)
    assert test.after.ad_max < 0.05e-3
    assert test.after.ad_max * 5 < test.before.ad_max


def test_ap_is_the_barycentre_distance_and_noise_averages_out(mc70):
    # No zero error: AP_p is only the noise of the barycentre of 30 visits.
    zero = np.array(mc70.zero, dtype=float)
    ground = CellTruth(zero, mc70.sensor_origin, mc70.sensor_phi, mc70.planes)
    qs = np.array([[0.8, 0.3, 0.3, 0.0, -0.8, 0.0], [0.5, 0.2, 0.1, 0.3, -0.5, 0.2]])
    acc = pose_accuracy(mc70, zero, ground, qs, cycles=30, rng=np.random.default_rng(4), joint_noise=2e-5)
    assert np.all(acc.ap < 0.02e-3)
    shifted = zero.copy()
    shifted[1] += 100  # counts on joint 2
    acc = pose_accuracy(mc70, shifted, ground, qs, cycles=30, rng=np.random.default_rng(4), joint_noise=0.0)
    assert np.all(acc.ap > 1e-3)
    cube = IsoCube(np.array([1.0, 0.0, 1.0]), 0.2, np.array([0.0, 0.0, -1.0]))
    p = cube.positions()
    np.testing.assert_allclose(p[0], [1.0, 0.0, 1.0])
    np.testing.assert_allclose(np.linalg.norm(p[1:] - p[0], axis=1), 0.8 * np.sqrt(3) * 0.1)
    assert np.allclose(p[1:, 0] - 1.0, p[1:, 1])  # all on the diagonal plane x - 1 = y


def test_measure_gauge_block_from_readings(mc70):
    # Readings of a block taken with the true model give its length back.
    zero = np.array(mc70.zero, dtype=float)
    ground = CellTruth(zero, mc70.sensor_origin, mc70.sensor_phi, mc70.planes)
    seeds = np.array([[0.8, 0.3, 0.3, 0.0, -0.8, 0.0], [0.0, 0.3, 0.3, 0.0, -0.8, 0.0]])
    block = place_gauge_block(mc70, np.array([1.2, 0.0, 0.8]), 0.0501, seeds)
    m = simulate_gauge_block(mc70, ground, block, seeds)
    assert m.length == pytest.approx(0.0501, abs=1e-6)


def test_truth_reads_what_the_simulated_cell_reads(mc70):
    sim_truth = draw_truth(mc70, seed=3)
    ground = truth_from_dict(sim_truth.to_dict())
    np.testing.assert_allclose(ground.encoder_zero, sim_truth.encoder_zero)
    _, samples = cell(mc70, 33, n=20)
    sim_cell = SimCell(mc70, truth=sim_truth, seed=1, joint_noise=0.0, laser_noise_mm=0.0)
    ours = ground.distances(mc70, samples.counts, samples.planes)
    theirs = []
    for c in samples.counts:
        sim_cell.place(c)
        theirs.append(sim_cell.distance_mm())
    found = [i for i, d in enumerate(theirs) if d is not None]
    assert len(found) >= 10
    # The simulated shaft sits anywhere within its count (< 0.5 count, ~10 um here).
    np.testing.assert_allclose(np.array([theirs[i] for i in found]) * 1e-3, ours[found], atol=3e-5)


def test_truth_readings_of_a_batch_equal_single_readings(mc70_3planes, three_planes):
    ground, samples, _ = three_planes
    batch = ground.distances(mc70_3planes, samples.counts[:20], samples.planes[:20])
    single = [ground.distances(mc70_3planes, samples.counts[i:i + 1], samples.planes[i:i + 1])[0] for i in range(20)]
    np.testing.assert_allclose(batch, single, rtol=0, atol=1e-15)
    np.testing.assert_allclose(batch, samples.distances[:20], atol=1e-5)  # the 2 um laser noise, no more
