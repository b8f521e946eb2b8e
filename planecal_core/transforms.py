"""Rigid-body transforms: rotations, cross products and the DH link.

All functions work on SI units and radians. Batched functions take a leading
sample axis and follow numpy broadcasting.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray


def cross(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Cross products along the last axis, ``a x b``.

    `numpy.cross` spends more time checking axes than multiplying on the
    small batches of this package.

    Parameters
    ----------
    a, b : ndarray, shape (..., 3)

    Returns
    -------
    ndarray, shape (..., 3)
    """
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def rot_y(angle: float) -> NDArray[np.float64]:
    """Rotation about the y axis (seed appendix B).

    Parameters
    ----------
    angle : float, radians

    Returns
    -------
    ndarray, shape (3, 3)
    """
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(angle: float) -> NDArray[np.float64]:
    """Rotation about the z axis (seed appendix B).

    Parameters
    ----------
    angle : float, radians

    Returns
    -------
    ndarray, shape (3, 3)
    """
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_x(angle: float) -> NDArray[np.float64]:
    """Rotation about the x axis (seed appendix B).

    Parameters
    ----------
    angle : float, radians

    Returns
    -------
    ndarray, shape (3, 3)
    """
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def dh_transforms(d: ArrayLike, a: ArrayLike, alpha: ArrayLike, theta: ArrayLike) -> NDArray[np.float64]:
    """Standard Denavit-Hartenberg link transforms (seed 2.2.1).

    ``T = Rot_z(theta) Trans_z(d) Trans_x(a) Rot_x(alpha)``.

    Parameters
    ----------
    d, a, alpha, theta : ndarray, shape (...)
        Link offset (m), link length (m), link twist (rad) and the joint's
        total angle (rad), broadcast together.

    Returns
    -------
    ndarray, shape (..., 4, 4)
        Transform of link i's frame in link i-1's frame.
    """
    d, a, alpha, theta = np.broadcast_arrays(d, a, alpha, theta)
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(alpha), np.sin(alpha)
    T = np.zeros(theta.shape + (4, 4))
    T[..., 0, 0] = ct
    T[..., 0, 1] = -st * ca
    T[..., 0, 2] = st * sa
    T[..., 0, 3] = a * ct
    T[..., 1, 0] = st
    T[..., 1, 1] = ct * ca
    T[..., 1, 2] = -ct * sa
    T[..., 1, 3] = a * st
    T[..., 2, 1] = sa
    T[..., 2, 2] = ca
    T[..., 2, 3] = d
    T[..., 3, 3] = 1.0
    return T


def transform_from_xyz_rpy(xyz: ArrayLike, rpy: ArrayLike) -> NDArray[np.float64]:
    """Homogeneous transform of a translation and roll-pitch-yaw angles.

    ``T = [Rz(rz) Ry(ry) Rx(rx), xyz; 0, 1]``: the robot's base frame in
    the world (``[robot] base``, issue 10 contract 3).

    Parameters
    ----------
    xyz : array-like, shape (3,)
        m.
    rpy : array-like, shape (3,)
        (rx, ry, rz), rad.

    Returns
    -------
    ndarray, shape (4, 4)
    """
    rx, ry, rz = np.asarray(rpy, dtype=float)
    T = np.eye(4)
    T[:3, :3] = rot_z(rz) @ rot_y(ry) @ rot_x(rx)
    T[:3, 3] = xyz
    return T
