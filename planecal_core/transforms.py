"""Rigid-body transforms: rotations, homogeneous matrices and the DH link.

All functions work on SI units and radians. Batched functions take a leading
sample axis and follow numpy broadcasting.
"""

from __future__ import annotations

import numpy as np


def cross_matrix(v):
    """Cross-product matrix ``[v]x`` so that ``[v]x @ b == v x b`` (seed 6.2.2).

    Parameters
    ----------
    v : array-like, shape (3,)

    Returns
    -------
    ndarray, shape (3, 3)
    """
    x, y, z = v
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def cross(a, b):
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


def rot_y(angle):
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


def rot_z(angle):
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


def rot_x(angle):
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


def transform_from(R, p):
    """Homogeneous transform from a rotation and a translation.

    Parameters
    ----------
    R : array-like, shape (..., 3, 3)
    p : array-like, shape (..., 3)

    Returns
    -------
    ndarray, shape (..., 4, 4)
    """
    R = np.asarray(R, dtype=float)
    p = np.asarray(p, dtype=float)
    shape = np.broadcast_shapes(R.shape[:-2], p.shape[:-1])
    T = np.zeros(shape + (4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = p
    T[..., 3, 3] = 1.0
    return T


def invert_transform(T):
    """Inverse of a rigid homogeneous transform.

    Parameters
    ----------
    T : ndarray, shape (..., 4, 4)

    Returns
    -------
    ndarray, shape (..., 4, 4)
    """
    R = T[..., :3, :3]
    p = T[..., :3, 3]
    Rt = np.swapaxes(R, -1, -2)
    return transform_from(Rt, -np.einsum("...ij,...j->...i", Rt, p))


def dh_transforms(d, a, alpha, theta):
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


def rpy_from_matrix(R):
    """Roll, pitch and yaw (x-y-z fixed axes, ``R = Rz(yaw) Ry(pitch) Rx(roll)``).

    Parameters
    ----------
    R : ndarray, shape (3, 3)

    Returns
    -------
    ndarray, shape (3,)
        (roll, pitch, yaw) in radians.
    """
    pitch = np.arcsin(np.clip(-R[2, 0], -1.0, 1.0))
    roll = np.arctan2(R[2, 1], R[2, 2])
    yaw = np.arctan2(R[1, 0], R[0, 0])
    return np.array([roll, pitch, yaw])


def matrix_from_rpy(rpy):
    """Rotation matrix from roll, pitch and yaw, inverse of `rpy_from_matrix`.

    Parameters
    ----------
    rpy : array-like, shape (3,)

    Returns
    -------
    ndarray, shape (3, 3)
    """
    roll, pitch, yaw = rpy
    return rot_z(yaw) @ rot_y(pitch) @ rot_x(roll)
