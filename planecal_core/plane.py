"""The calibration plane as a normalized plane vector (seed 6.1.2, eq. 6.11).

A plane is ``n~ . p = 1`` for every point p on it, with ``n~ = n / (n . p0)``.
A plane through the origin of its frame has no such vector.
"""

from __future__ import annotations

import numpy as np

from .errors import ModelError

#: Closest approach to the base origin that a plane may have, m.
MIN_PLANE_DISTANCE = 1e-3


def n_tilde_from_point_normal(point, normal):
    """Normalized plane vector from a point and a normal (seed 6.4.2).

    ``n~ = n / (p . n)`` with a unit normal n.

    Parameters
    ----------
    point : array-like, shape (3,)
        A point on the plane, m.
    normal : array-like, shape (3,)
        Any non-zero normal.

    Returns
    -------
    ndarray, shape (3,)
        1/m.

    Raises
    ------
    ModelError
        If the plane passes within `MIN_PLANE_DISTANCE` of the origin.
    """
    n = np.asarray(normal, dtype=float)
    n = n / np.linalg.norm(n)
    distance = float(np.dot(point, n))
    if abs(distance) < MIN_PLANE_DISTANCE:
        raise ModelError(
            f"plane through point {list(np.round(point, 4))} passes {abs(distance) * 1e3:.3g} mm "
            "from the base origin: the normalized plane vector cannot describe it "
            "(move the plate or its frame away from the origin)"
        )
    return n / distance


def point_normal_from_n_tilde(n_tilde):
    """Closest point to the origin and unit normal (seed appendix D).

    ``p = n~ / |n~|^2``, ``n = n~ / |n~|``; the normal points from the origin
    towards the plane.

    Parameters
    ----------
    n_tilde : array-like, shape (3,)

    Returns
    -------
    point : ndarray, shape (3,)
    normal : ndarray, shape (3,)
    """
    n_tilde = np.asarray(n_tilde, dtype=float)
    norm = np.linalg.norm(n_tilde)
    return n_tilde / norm**2, n_tilde / norm


def project_onto_plane(points, n_tilde):
    """Orthogonal projection of points onto the plane ``n~ . p = 1``.

    Parameters
    ----------
    points : ndarray, shape (..., 3)
    n_tilde : ndarray, shape (3,)

    Returns
    -------
    ndarray, shape (..., 3)
    """
    points = np.asarray(points, dtype=float)
    excess = 1.0 - points @ n_tilde
    return points + excess[..., None] * n_tilde / np.dot(n_tilde, n_tilde)


def transform_n_tilde(n_tilde, b2a):
    """Express a plane given in frame b in frame a (seed appendix D).

    Parameters
    ----------
    n_tilde : array-like, shape (3,)
        The plane in frame b.
    b2a : ndarray, shape (4, 4)
        Frame b in frame a.

    Returns
    -------
    ndarray, shape (3,)
        The plane in frame a.
    """
    point, normal = point_normal_from_n_tilde(n_tilde)
    point_a = b2a[:3, :3] @ point + b2a[:3, 3]
    return n_tilde_from_point_normal(point_a, b2a[:3, :3] @ normal)
