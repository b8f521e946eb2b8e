import dataclasses

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from planecal_core.errors import ModelError
from planecal_core.plane import (
    Plate,
    distances_to_plane,
    n_tilde_from_point_normal,
    point_normal_from_n_tilde,
    project_onto_plane,
    transform_n_tilde,
)
from planecal_core.sensor import beam_derivative_from_phi, beam_from_phi
from planecal_core.transforms import rot_x, rot_z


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


def frame(R, p):
    b2a = np.eye(4)
    b2a[:3, :3] = R
    b2a[:3, 3] = p
    return b2a


def test_transform_n_tilde_matches_the_seed_appendix_d():
    # Appendix D: plane z = 0.51 in a frame at (0.651, -1.4974, 0) turned 90 deg about z.
    n_tilde = transform_n_tilde([0.0, 0.0, 1 / 0.51], frame(rot_z(np.pi / 2), [0.651, -1.4974, 0.0]))
    np.testing.assert_allclose(n_tilde, [0.0, 0.0, 1 / 0.51], atol=1e-12)
    # Turned about x instead, the plane z = 0.51 of frame b is y = -1.4974 - 0.51 in frame a.
    n_tilde = transform_n_tilde([0.0, 0.0, 1 / 0.51], frame(rot_x(np.pi / 2), [0.651, -1.4974, 0.2]))
    np.testing.assert_allclose(n_tilde, [0.0, -1 / (1.4974 + 0.51), 0.0], atol=1e-12)


def test_transformed_plane_holds_the_transformed_points(rng):
    # Points of the plane in frame b, carried into frame a, lie on the transformed plane.
    n_b = np.array([0.3, -1.0, 3.6])
    point_b, normal_b = point_normal_from_n_tilde(n_b)
    u = np.cross(normal_b, [1.0, 0.0, 0.0])
    v = np.cross(normal_b, u)
    points_b = point_b + rng.uniform(-1, 1, (10, 1)) * u + rng.uniform(-1, 1, (10, 1)) * v
    for R in Rotation.random(5, random_state=rng).as_matrix():
        b2a = frame(R, rng.uniform(-1, 1, 3))
        n_a = transform_n_tilde(n_b, b2a)
        points_a = points_b @ R.T + b2a[:3, 3]
        np.testing.assert_allclose(points_a @ n_a, 1.0, rtol=1e-10)
        assert not np.allclose(n_a, n_b)


def test_distance_along_a_beam_is_where_it_meets_the_plane(rng):
    n_tildes = np.array([[0.3, -1.0, 3.6], [0.0, 0.0, 2.0], [1.0, 0.5, -0.2]])
    origins = rng.uniform(-0.1, 0.1, (3, 3))
    directions = rng.normal(size=(3, 3))
    directions /= np.linalg.norm(directions, axis=1)[:, None]
    d = distances_to_plane(n_tildes, origins, directions)
    assert d.shape == (3,)
    np.testing.assert_allclose(np.einsum("ij,ij->i", n_tildes, origins + d[:, None] * directions), 1.0)
    # A beam along its plane never meets it.
    along = np.cross(n_tildes[1], [1.0, 0.0, 0.0])
    assert not np.isfinite(distances_to_plane(n_tildes[1:2], origins[:1], along[None]))[0]


def test_plate_frame_extent_and_centre():
    normal = np.array([0.0, -0.27, 0.96]) / np.linalg.norm([0.0, -0.27, 0.96])
    plate = Plate(normal, np.array([0.729, 0.737, 0.484]), "tilted", np.array([2.0, 0.0, 0.0]), np.array([0.35, 0.25]))
    x, y = plate.frame()
    np.testing.assert_allclose(x, [1.0, 0.0, 0.0])
    np.testing.assert_allclose(y, np.cross(normal, x))
    np.testing.assert_allclose(plate.y_axis, y)
    np.testing.assert_allclose(plate.centre, plate.point + 0.175 * x + 0.125 * y)
    np.testing.assert_allclose(plate.at([[0.35, 0.0], [0.0, 0.25]]), [plate.point + 0.35 * x, plate.point + 0.25 * y])
    inside = plate.at([[0.01, 0.01], [0.34, 0.24], [0.175, 0.125]])
    outside = plate.at([[-0.01, 0.1], [0.36, 0.1], [0.1, -0.01], [0.1, 0.26]])
    assert plate.contains(np.vstack([inside, outside])).tolist() == [True] * 3 + [False] * 4
    np.testing.assert_allclose(plate.coordinates(inside), [[0.01, 0.01], [0.34, 0.24], [0.175, 0.125]], atol=1e-12)
    # Without an extent every point of the plane is on it; without an x axis the frame is still unit and in-plane.
    unbounded = Plate(normal, plate.point)
    assert unbounded.contains(outside).all() and unbounded.y_axis is None
    np.testing.assert_array_equal(unbounded.centre, plate.point)
    x, y = unbounded.frame()
    np.testing.assert_allclose([x @ x, y @ y, x @ normal, y @ normal, x @ y], [1, 1, 0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(Plate(np.array([0.0, 1.0, 0.0]), plate.point).frame()[0], [0.0, 0.0, 1.0])


def test_plate_arrays_are_read_only_copies():
    normal = np.array([0.0, 0.0, 1.0])
    plate = Plate(normal, [0.5, 0.0, 0.3])
    normal[2] = 5.0
    assert plate.normal[2] == 1.0 and plate.point.dtype == float
    with pytest.raises(ValueError, match="read-only"):
        plate.point[0] = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        plate.name = "moved"


def test_plate_moved_onto_a_calibrated_plane_keeps_its_side_and_frame():
    # A wall facing the robot: its normal points towards the base origin, n~ / |n~| away from it.
    wall = Plate(np.array([-1.0, 0.0, 0.0]), np.array([1.5, -0.2, 0.4]), "wall", np.array([0.0, 1.0, 0.0]),
                 np.array([0.35, 0.25]))
    n_tilde = n_tilde_from_point_normal([1.51, 0.0, 0.0], rot_z(0.01) @ [-1.0, 0.0, 0.0])
    moved = wall.on_plane(n_tilde)
    assert moved.normal @ wall.normal > 0.99 and moved.name == "wall"
    np.testing.assert_allclose(moved.n_tilde, n_tilde)
    np.testing.assert_allclose(moved.point @ n_tilde, 1.0)
    assert abs(moved.x_axis @ moved.normal) < 1e-12
    np.testing.assert_array_equal(moved.size, wall.size)
