import numpy as np
import pytest

from planecal_core.encoder import counts_from_joints, joints_from_counts
from planecal_core.kinematics import flange2base, flange2base_transforms, geometric_jacobians


def test_mc70_zero_reference_pose_matches_the_seed(mc70):
    qs = joints_from_counts(mc70.zero, mc70.zero, mc70.gain, mc70.coupling)
    T = flange2base(mc70.dh, qs)
    expected = np.array([[0, 0, 1, 1.315], [0, -1, 0, 0], [1, 0, 0, 1.65], [0, 0, 0, 1]])
    np.testing.assert_allclose(T, expected, atol=1e-12)


@pytest.mark.parametrize("robot", ["mc70", "ur5"])
def test_batch_forward_kinematics_equals_a_loop(robot, request, rng):
    profile = request.getfixturevalue(robot)
    qs = rng.uniform(-2, 2, (20, 6))
    batch = flange2base_transforms(profile.dh, qs)
    for q, T in zip(qs, batch):
        np.testing.assert_allclose(flange2base(profile.dh, q), T, atol=1e-14)


@pytest.mark.parametrize("robot", ["mc70", "ur5"])
def test_geometric_jacobian_matches_finite_differences(robot, request, rng):
    profile = request.getfixturevalue(robot)
    h = 1e-6
    for q in rng.uniform(-2, 2, (5, 6)):
        J = geometric_jacobians(profile.dh, q[None, :])[0]
        for i in range(6):
            dq = np.zeros(6)
            dq[i] = h
            Tp, Tm = flange2base(profile.dh, q + dq), flange2base(profile.dh, q - dq)
            v = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
            dR = (Tp[:3, :3] - Tm[:3, :3]) / (2 * h) @ flange2base(profile.dh, q)[:3, :3].T
            w = np.array([dR[2, 1], dR[0, 2], dR[1, 0]])
            np.testing.assert_allclose(J[:3, i], v, atol=1e-7)
            np.testing.assert_allclose(J[3:, i], w, atol=1e-7)


def _ten_degree_readouts(profile, coupling_in_model):
    """Seed 8.1: turn each joint 10 degrees, read the counts, model them back."""
    out = np.zeros((6, 6))
    for j in range(6):
        q = np.zeros(6)
        q[j] = np.radians(10.0)
        counts = np.rint(counts_from_joints(q, profile.zero, profile.gain, profile.coupling))
        C = profile.coupling if coupling_in_model else np.eye(6)
        out[j] = np.degrees(joints_from_counts(counts, profile.zero, profile.gain, C))
    return out


def test_seed_tables_7_and_8_wrist_coupling_cross_terms(mc70):
    without = _ten_degree_readouts(mc70, coupling_in_model=False)
    # Table 7: turning joint 4 leaves about 0.11 deg on q5 and 0.17 deg on q6,
    # turning joint 5 about 0.17 deg on q6 (signs garbled in the seed).
    assert abs(without[3, 4]) == pytest.approx(0.111, abs=0.002)
    assert abs(without[3, 5]) == pytest.approx(0.170, abs=0.002)
    assert abs(without[4, 5]) == pytest.approx(0.170, abs=0.002)
    with_ = _ten_degree_readouts(mc70, coupling_in_model=True)
    off_diagonal = with_ - np.diag(np.diag(with_))
    assert np.max(np.abs(off_diagonal)) < 0.001
    np.testing.assert_allclose(np.diag(with_), 10.0, atol=0.002)


def test_counts_round_trip_with_coupling(mc70, rng):
    qs = rng.uniform(-1, 1, (10, 6))
    counts = counts_from_joints(qs, mc70.zero, mc70.gain, mc70.coupling)
    np.testing.assert_allclose(joints_from_counts(counts, mc70.zero, mc70.gain, mc70.coupling), qs, atol=1e-12)
    for q, c in zip(qs, counts):
        np.testing.assert_allclose(counts_from_joints(q, mc70.zero, mc70.gain, mc70.coupling), c)
