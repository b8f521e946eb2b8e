"""Identifiability: predicted precision of the joint offsets before any reading."""

import numpy as np
import pytest
from synthetic import make_samples, make_truth

from planecal_core import calibrate
from planecal_core.analysis import identifiability, identifiability_of_result
from planecal_core.kinematics import flange2base_transforms
from planecal_core.model import actuators_from_counts
from planecal_core.samples import SampleSet

LASER_NOISE = 2e-6


@pytest.fixture(scope="module")
def one_plane(mc70):
    rng = np.random.default_rng(21)
    truth = make_truth(mc70, rng)
    return truth, make_samples(mc70, truth, rng, 60)


def test_predicted_std_is_the_calibrations_reported_std(mc70, one_plane):
    _, samples = one_plane
    result = calibrate(mc70, samples)
    summary = identifiability_of_result(result)
    np.testing.assert_allclose(summary.std, result.std, rtol=1e-6)
    for i, j in enumerate(result.joints):
        assert summary.joint(j).std_counts == pytest.approx(result.encoder_zero_std[j - 1], rel=1e-6)


def test_prediction_before_reading_matches_the_spread_of_repeated_calibrations(mc70, one_plane):
    # The prediction uses only the poses; 40 re-measurements of the same poses
    # under the hidden truth must scatter as predicted.
    truth, samples = one_plane
    summary = identifiability(mc70, samples.counts, samples.planes, noise=LASER_NOISE)
    rng = np.random.default_rng(3)
    offsets = []
    for _ in range(40):
        d = truth.distances(mc70, samples.counts, samples.planes, rng, LASER_NOISE)
        result = calibrate(mc70, SampleSet(samples.counts, d, samples.planes, samples.rows), eliminate_outliers=False)
        offsets.append(result.corrections[:4])
    spread = np.std(offsets, axis=0, ddof=1)
    predicted = np.array([summary.joint(j).std_rad for j in (2, 3, 4, 5)])
    assert np.all(spread / predicted < 1.35) and np.all(spread / predicted > 1 / 1.35), spread / predicted


def test_flange_displacement_is_the_forward_kinematics_of_a_one_sigma_offset(mc70, one_plane):
    _, samples = one_plane
    summary = identifiability(mc70, samples.counts, samples.planes)
    a = actuators_from_counts(samples.counts, mc70.zero, mc70.gain)
    for j in (2, 3, 4, 5):
        p = summary.joint(j)
        moved = a.copy()
        moved[:, j - 1] += p.std_rad
        shift = (flange2base_transforms(mc70.dh, moved @ mc70.coupling.T)[:, :3, 3]
                 - flange2base_transforms(mc70.dh, a @ mc70.coupling.T)[:, :3, 3])
        rms = np.sqrt(np.mean(np.sum(shift**2, axis=1))) * 1e3
        assert p.std_flange_mm == pytest.approx(rms, rel=1e-3)


def test_joints_1_and_6_are_named_unidentifiable_with_the_reason(mc70, one_plane):
    _, samples = one_plane
    summary = identifiability(mc70, samples.counts, samples.planes, joints=(1, 2, 3, 4, 5, 6))
    assert {u.name for u in summary.unidentifiable} == {"joint1", "joint6"}
    assert summary.joint(1).std_rad is None and summary.joint(6).std_rad is None
    text = " ".join(summary.recommendations)
    assert "joint 1 cannot be calibrated" in text and "rotating the plates about the base axis" in text
    assert "joint 6 cannot be calibrated" in text


def test_one_plane_recommends_a_second_plane_for_joint_2(mc70, one_plane):
    _, samples = one_plane
    summary = identifiability(mc70, samples.counts, samples.planes)
    joint2 = [r for r in summary.recommendations if r.startswith("joint 2 is poorly determined with one plane")]
    assert joint2, summary.recommendations
    assert f"predicted {summary.joint(2).std_rad * 1e3:.2g} mrad" in joint2[0]
    assert "add a plane with a normal at least 45 degrees from this one" in joint2[0]
    # joint 4 is well determined: no advice about it.
    assert not any(r.startswith("joint 4") for r in summary.recommendations)


def test_joint_2_without_joint_1_moving_is_a_tilt_of_the_plate(mc70, one_plane):
    _, samples = one_plane
    counts = samples.counts.copy()
    counts[:, 0] = counts[0, 0]
    summary = identifiability(mc70, counts, samples.planes)
    [frozen] = summary.unidentifiable
    assert frozen.name == "joint2" and set(frozen.partners) <= {"plane1.n_x", "plane1.n_y", "plane1.n_z"}
    assert summary.joint1_span_deg == [0.0]


def test_collinear_pairs_are_named_with_their_correlation(mc70, one_plane):
    _, samples = one_plane
    result = calibrate(mc70, samples)
    summary = identifiability_of_result(result)
    assert summary.collinear
    for a, b, r in summary.collinear:
        assert abs(r) > 0.9
        assert r == pytest.approx(result.correlation[result.names.index(a), result.names.index(b)], abs=1e-9)
    assert ("joint2", "plane1.n_x") in {(a, b) for a, b, _ in summary.collinear}


def test_observability_indices_from_the_scaled_singular_values(mc70, one_plane):
    _, samples = one_plane
    summary = identifiability(mc70, samples.counts, samples.planes)
    s = summary.singular_values
    assert summary.o1 == pytest.approx(np.prod(s) ** (1 / len(s)), rel=1e-9)
    assert summary.o3 == s.min() and summary.condition_number == pytest.approx(s.max() / s.min())
    # Unit-length columns: the squared singular values sum to the parameter count.
    assert np.sum(s**2) == pytest.approx(len(s))


def test_three_planes_determine_joint_3_better_than_one(mc70, mc70_3planes):
    rng = np.random.default_rng(8)
    truth3 = make_truth(mc70_3planes, rng)
    three = make_samples(mc70_3planes, truth3, rng, 90)
    one = make_samples(mc70, make_truth(mc70, rng), rng, 90)
    s3 = identifiability(mc70_3planes, three.counts, three.planes)
    s1 = identifiability(mc70, one.counts, one.planes)
    assert s3.joint(3).std_rad < 0.6 * s1.joint(3).std_rad
    assert s3.plane_angle_deg > 45 and s1.plane_angle_deg is None
    assert s3.o1 > s1.o1
    # Three plates far apart: no advice to add one, but to spread joint 1 or plan.
    assert not any("add a plane" in r for r in s3.recommendations)
    assert any(r.startswith("joint 2 is poorly determined with 3 planes") and "planecal plan" in r
               for r in s3.recommendations)
