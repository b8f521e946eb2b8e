import numpy as np
import pytest

from planecal_core.errors import ModelError
from planecal_core.plane import (
    n_tilde_from_point_normal,
    point_normal_from_n_tilde,
    project_onto_plane,
    transform_n_tilde,
)
from planecal_core.sensor import beam_derivative_from_phi, beam_from_phi
from planecal_core.transforms import rot_z


def test_seed_beam_direction():
    # Seed 6.4.2: phi = [1.2427, -1.0472] gives [0.4733, -0.8198, 0.3222].
    np.testing.assert_allclose(beam_from_phi([1.2427, -1.0472]), [0.4733, -0.8198, 0.3222], atol=1e-4)


def test_beam_derivative_matches_finite_differences(rng):
    for phi in rng.uniform(-3, 3, (5, 2)):
        D = beam_derivative_from_phi(phi)
        for k in range(2):
            dp = np.zeros(2)
            dp[k] = 1e-6
            fd = (beam_from_phi(phi + dp) - beam_from_phi(phi - dp)) / 2e-6
            np.testing.assert_allclose(D[:, k], fd, atol=1e-8)


def test_seed_plane_vector():
    # Seed 6.4.2 (it uses the unnormalized normal; the direction must agree).
    n_tilde = n_tilde_from_point_normal([0.729, 0.737, 0.484], [0.0, -0.27, 0.96])
    np.testing.assert_allclose(n_tilde / np.linalg.norm(n_tilde), np.array([0, -1.02511, 3.62708]) / 3.7692, atol=2e-3)
    assert np.dot(n_tilde, [0.729, 0.737, 0.484]) == pytest.approx(1.0)


def test_point_normal_round_trip_and_projection(rng):
    n_tilde = np.array([0.3, -1.0, 3.6])
    point, normal = point_normal_from_n_tilde(n_tilde)
    assert np.dot(n_tilde, point) == pytest.approx(1.0)
    np.testing.assert_allclose(n_tilde_from_point_normal(point, normal), n_tilde)
    projected = project_onto_plane(rng.normal(size=(4, 3)), n_tilde)
    np.testing.assert_allclose(projected @ n_tilde, 1.0)


def test_plane_through_the_origin_is_rejected():
    with pytest.raises(ModelError, match="base origin"):
        n_tilde_from_point_normal([1.0, 0.0, 0.0], [0.0, 0.0, 1.0])


def test_transform_n_tilde_matches_the_seed_appendix_d():
    # Appendix D: plane z = 0.51 in a frame at (0.651, -1.4974, 0) turned 90 deg about z.
    b2a = np.eye(4)
    b2a[:3, :3] = rot_z(np.pi / 2)
    b2a[:3, 3] = [0.651, -1.4974, 0.0]
    n_tilde = transform_n_tilde([0.0, 0.0, 1 / 0.51], b2a)
    np.testing.assert_allclose(n_tilde, [0.0, 0.0, 1 / 0.51], atol=1e-12)
