"""Identifiability: predicted precision of the joint offsets before any reading."""

from dataclasses import replace
from functools import cached_property

import numpy as np
import pytest

from planecal_core import calibrate
from planecal_core.analysis import identifiability, identifiability_of_result
from planecal_core.calibration import solver_options
from planecal_core.kinematics import flange2base_transforms
from planecal_core.model import ParameterLayout, SystemModel, actuators_from_counts
from planecal_core.report_text import parameter_rows, zero_rows
from planecal_core.samples import SampleSet
from planecal_core.solver import Unidentifiable
from tests.support.synthetic import make_samples, make_truth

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
    for j in result.joints:
        assert summary.joint(j).std_counts == pytest.approx(result.encoder_zero_std[j - 1], rel=1e-6)
    # Both are s^2 (J^T J)^-1 at the solution, with s^2 = RSS / (m - n): here from scratch.
    used = result.samples.subset(result.used)
    model = SystemModel.from_profile(mc70, result.joints)
    a = actuators_from_counts(used.counts, mc70.zero, mc70.gain)
    J = model.jacobian(result.parameters, model.state(result.parameters, a, used.planes), used.planes)
    r = result.residuals[result.used]
    norms = np.linalg.norm(J, axis=0)
    covariance = np.linalg.inv((J / norms).T @ (J / norms)) / np.outer(norms, norms) * (r @ r) / (len(r) - len(norms))
    np.testing.assert_allclose(result.std, np.sqrt(np.diag(covariance)), rtol=1e-6)
    assert summary.noise == pytest.approx(np.sqrt(r @ r / (len(r) - len(norms))), rel=1e-12)


def test_identifiability_of_a_result_reuses_the_fits_linearization(mc70, one_plane, monkeypatch):
    _, samples = one_plane
    result = calibrate(mc70, samples)

    def no_jacobian(*args):
        raise AssertionError("the fit's linearization has the Jacobian already")

    monkeypatch.setattr(SystemModel, "jacobian", no_jacobian)
    summary = identifiability_of_result(result)
    np.testing.assert_array_equal(summary.singular_values, result.singular_values)
    assert summary.condition_number == result.condition_number
    np.testing.assert_array_equal(summary.correlation, result.correlation)


def test_consumers_read_the_parameter_descriptors_not_their_names(mc70, one_plane):
    _, samples = one_plane
    result = calibrate(mc70, samples, joints=(1, 2, 3, 4, 5, 6))

    class Anonymous(ParameterLayout):
        @cached_property
        def parameters(self):
            return tuple(replace(p, name=f"p{p.index}") for p in super().parameters)

    layout = Anonymous(result.layout.joints, result.layout.n_planes)
    anonymous = replace(result, layout=layout, unidentifiable=tuple(
        Unidentifiable(layout.parameters[u.parameter.index], tuple(layout.parameters[p.index] for p in u.partners))
        for u in result.unidentifiable))
    assert anonymous.names[0] == "p0"
    assert [row[1:] for row in parameter_rows(anonymous)] == [row[1:] for row in parameter_rows(result)]
    assert zero_rows(anonymous) == zero_rows(result)
    np.testing.assert_array_equal(anonymous.correlation, result.correlation)
    assert [p["std"] for p in anonymous.to_dict()["parameters"]] == [p["std"] for p in result.to_dict()["parameters"]]
    named, renamed = identifiability_of_result(result), identifiability_of_result(anonymous)
    assert [p.to_dict() for p in renamed.joints] == [p.to_dict() for p in named.joints]
    assert [(a.index, b.index) for a, b, _ in renamed.collinear] == [(a.index, b.index) for a, b, _ in named.collinear]
    assert len(renamed.recommendations) == len(named.recommendations)
    assert any(r.startswith("joint 1 cannot be calibrated") for r in renamed.recommendations)
    assert any("it trades off against p" in r for r in renamed.recommendations)


def test_prediction_before_reading_matches_the_spread_of_repeated_calibrations(mc70, one_plane):
    # The prediction uses only the poses; 40 re-measurements of the same poses
    # under the hidden truth must scatter as predicted.
    truth, samples = one_plane
    summary = identifiability(mc70, samples.counts, samples.planes, noise=LASER_NOISE)
    rng = np.random.default_rng(3)
    no_outliers = replace(solver_options(mc70), eliminate_outliers=False)
    offsets = []
    for _ in range(40):
        d = truth.distances(mc70, samples.counts, samples.planes, rng, LASER_NOISE)
        result = calibrate(mc70, SampleSet(samples.counts, d, samples.planes, samples.rows), options=no_outliers)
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
    assert frozen.name == "joint2" and {p.name for p in frozen.partners} <= {"plane1.n_x", "plane1.n_y", "plane1.n_z"}
    assert summary.joint1_span_deg == [0.0]


def test_collinear_pairs_are_named_with_their_correlation(mc70, one_plane):
    _, samples = one_plane
    result = calibrate(mc70, samples)
    summary = identifiability_of_result(result)
    assert summary.collinear
    for a, b, r in summary.collinear:
        assert abs(r) > 0.9
        assert r == pytest.approx(result.correlation[a.index, b.index], abs=1e-9)
    assert ("joint2", "plane1.n_x") in {(a.name, b.name) for a, b, _ in summary.collinear}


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
