"""Forward kinematics and the manipulator Jacobian of a standard-DH arm.

The DH table has one row per joint, ``(d, a, alpha, theta)``, where ``theta``
is the joint's fixed angle offset: joint i turns by ``q_i + theta_i``
(seed 2.2.1, 6.1.1 eq. 6.1).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .transforms import cross, dh_transforms

D, A, ALPHA, THETA = range(4)


def link_frames(dh: NDArray[np.float64], qs: ArrayLike,
                base: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
    """The top three rows of every link's frame in the world frame, column by column, samples last.

    The layout of the model's vectorised evaluation: each column of each
    frame is a contiguous ``(3, n_samples)`` block, so that a batch costs a
    few dozen whole-array operations per joint whatever its size.

    Parameters
    ----------
    dh : ndarray, shape (n_joints, 4)
        Rows ``(d, a, alpha, theta)``, m and rad.
    qs : ndarray, shape (n_samples, n_joints)
        Joint angles, rad.
    base : ndarray, shape (4, 4), optional
        The robot's base frame in the world (``[robot] base``); None: the
        world is the base frame.

    Returns
    -------
    ndarray, shape (n_joints + 1, 4, 3, n_samples)
        ``[i, k]`` is column k (x, y, z axis, origin) of frame i; frame 0 is
        the base itself, frame ``n_joints`` the flange.
    """
    qs = np.atleast_2d(np.asarray(qs, dtype=float))
    n_samples, n_joints = qs.shape
    angles = (qs + dh[:, THETA]).T
    cosines, sines = np.cos(angles), np.sin(angles)
    frames = np.empty((n_joints + 1, 4, 3, n_samples))
    # Each link turns and moves the previous frame's own axes: a base that starts the chain carries every frame.
    frames[0] = (np.eye(4, 3) if base is None else base[:3].T)[:, :, None]
    scratch = np.empty((3, n_samples))
    for i in range(n_joints):
        # Link i is Rot_z(q + theta) Trans_z(d) Trans_x(a) Rot_x(alpha): turn the previous frame's x and y
        # axes by the joint angle, then its new y and its z by alpha, and move along z by d and x by a.
        x, y, z, origin = frames[i]
        new_x, new_y, new_z, new_origin = frames[i + 1]
        c, s = cosines[i], sines[i]
        d, a, alpha = dh[i, D], dh[i, A], dh[i, ALPHA]
        ca, sa = np.cos(alpha), np.sin(alpha)
        np.multiply(c, x, out=new_x)
        new_x += s * y
        np.multiply(c, y, out=scratch)
        scratch -= s * x
        np.multiply(ca, scratch, out=new_y)
        new_y += sa * z
        np.multiply(ca, z, out=new_z)
        new_z -= sa * scratch
        np.multiply(d, z, out=new_origin)
        new_origin += origin
        new_origin += a * new_x
    return frames


def link2base_transforms(dh: NDArray[np.float64], qs: ArrayLike,
                         base: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
    """Frames of every link in the base frame (or, with `base`, in the world).

    For a few poses at a time (inverse kinematics, the collision check):
    a stack of 4x4 products takes fewer numpy calls than `link_frames`, which
    the model's batches of thousands use.

    Parameters
    ----------
    dh : ndarray, shape (n_joints, 4)
        Rows ``(d, a, alpha, theta)``, m and rad.
    qs : ndarray, shape (n_samples, n_joints)
        Joint angles, rad.
    base : ndarray, shape (4, 4), optional
        The base frame in the world; None: identity.

    Returns
    -------
    ndarray, shape (n_samples, n_joints + 1, 4, 4)
        Frame 0 is the base itself, frame ``n_joints`` is the flange.
    """
    qs = np.atleast_2d(qs)
    n_samples, n_joints = qs.shape
    # Each link is Rot_z(q + theta) X with a constant X: only its first two
    # rows depend on the joint angle.
    constants = dh_transforms(dh[:, D], dh[:, A], dh[:, ALPHA], np.zeros(n_joints))
    angles = qs + dh[:, THETA]
    c, s = np.cos(angles)[..., None], np.sin(angles)[..., None]
    links = np.empty((n_samples, n_joints, 4, 4))
    links[:, :, 2:] = constants[:, 2:]
    links[:, :, 0] = c * constants[:, 0] - s * constants[:, 1]
    links[:, :, 1] = s * constants[:, 0] + c * constants[:, 1]
    frames = np.empty((n_samples, n_joints + 1, 4, 4))
    frames[:, 0] = np.eye(4) if base is None else base
    for i in range(n_joints):
        np.matmul(frames[:, i], links[:, i], out=frames[:, i + 1])
    return frames


def flange2base_transforms(dh: NDArray[np.float64], qs: ArrayLike,
                           base: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
    """Flange pose in the base frame (or, with `base`, the world) for a batch of joint vectors (eq. 6.1).

    Parameters
    ----------
    dh : ndarray, shape (n_joints, 4)
    qs : ndarray, shape (n_samples, n_joints)
    base : ndarray, shape (4, 4), optional
        The base frame in the world; None: identity.

    Returns
    -------
    ndarray, shape (n_samples, 4, 4)
    """
    return link2base_transforms(dh, qs, base)[:, -1]


def flange2base(dh: NDArray[np.float64], q: ArrayLike) -> NDArray[np.float64]:
    """Flange pose in the base frame for one joint vector (eq. 6.1).

    Parameters
    ----------
    dh : ndarray, shape (n_joints, 4)
    q : ndarray, shape (n_joints,)

    Returns
    -------
    ndarray, shape (4, 4)
    """
    return flange2base_transforms(dh, np.asarray(q, dtype=float)[None, :])[0]


def joint_axes(frames: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Axis directions and points of every joint in the base frame.

    Joint i turns about the z axis of frame i-1 (standard DH).

    Parameters
    ----------
    frames : ndarray, shape (n_samples, n_joints + 1, 4, 4)
        From `link2base_transforms`.

    Returns
    -------
    axes : ndarray, shape (n_samples, n_joints, 3)
        Unit axis directions.
    points : ndarray, shape (n_samples, n_joints, 3)
        A point on each axis (the origin of frame i-1).
    """
    return frames[:, :-1, :3, 2], frames[:, :-1, :3, 3]


def geometric_jacobians(dh: NDArray[np.float64], qs: ArrayLike) -> NDArray[np.float64]:
    """Geometric manipulator Jacobian of the flange, base frame (seed 6.2.2).

    Column i is ``[z_i x (o_flange - o_i); z_i]`` so that
    ``[v; w] = J @ dq``.

    Parameters
    ----------
    dh : ndarray, shape (n_joints, 4)
    qs : ndarray, shape (n_samples, n_joints)

    Returns
    -------
    ndarray, shape (n_samples, 6, n_joints)
    """
    frames = link2base_transforms(dh, qs)
    axes, points = joint_axes(frames)
    o_flange = frames[:, -1, :3, 3]
    linear = cross(axes, o_flange[:, None, :] - points)
    return np.concatenate([linear, axes], axis=2).transpose(0, 2, 1)
