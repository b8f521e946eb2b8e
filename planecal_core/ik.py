"""Inverse kinematics for a beam: joints that put the sensor where asked.

The sensor needs only 5 constraints (origin and beam direction); the
rotation about the beam is left free, and damped least squares from the
seed pose keeps it close to where the robot already is.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .kinematics import geometric_jacobians, link2base_transforms
from .model import beams_from_joints


def beam_in_base(dh: NDArray[np.float64], q: ArrayLike, sensor_origin: NDArray[np.float64],
                 beam: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Beam origin and direction in the base frame for one joint vector.

    Parameters
    ----------
    dh : ndarray, shape (6, 4)
    q : ndarray, shape (6,)
    sensor_origin : ndarray, shape (3,)
        Flange frame, m.
    beam : ndarray, shape (3,)
        Unit direction, flange frame.

    Returns
    -------
    origin : ndarray, shape (3,)
    direction : ndarray, shape (3,)
    """
    origins, directions = beams_from_joints(dh, np.asarray(q, dtype=float)[None, :], sensor_origin, beam)
    return origins[0], directions[0]


def joints_for_beam(dh: NDArray[np.float64], sensor_origin: NDArray[np.float64], beam: NDArray[np.float64],
                    origin_target: NDArray[np.float64], beam_target: NDArray[np.float64], q_seed: ArrayLike,
                    limits: NDArray[np.float64] | None = None,
                    tolerance: float = 1e-9, max_iterations: int = 100) -> NDArray[np.float64] | None:
    """Joint angles that put the beam origin at a point, pointing along a direction.

    Damped least squares on the geometric Jacobian (Nakamura-Hanafusa), from
    `q_seed`.

    Parameters
    ----------
    dh : ndarray, shape (6, 4)
    sensor_origin : ndarray, shape (3,)
    beam : ndarray, shape (3,)
    origin_target : ndarray, shape (3,)
        Wanted beam origin in the base frame, m.
    beam_target : ndarray, shape (3,)
        Wanted unit beam direction in the base frame.
    q_seed : ndarray, shape (6,)
    limits : ndarray, shape (6, 2), optional
        Joint limits, rad; a solution outside them is rejected.

    Returns
    -------
    ndarray, shape (6,) or None
        None when no solution within `tolerance` (m and rad) is found.
    """
    q = np.array(q_seed, dtype=float)
    damping = 1e-4
    for _ in range(max_iterations):
        frames = link2base_transforms(dh, q[None, :])[0]
        R, p = frames[-1, :3, :3], frames[-1, :3, 3]
        o = R @ sensor_origin + p
        z = R @ beam
        error = np.concatenate([origin_target - o, np.cross(z, beam_target)])
        if np.linalg.norm(error) < tolerance and np.dot(z, beam_target) > 0:
            if limits is not None and np.any((q < limits[:, 0]) | (q > limits[:, 1])):
                return None
            return q
        J = geometric_jacobians(dh, q[None, :])[0]
        # The beam origin moves as v + w x (o - p) with the flange's twist (v, w).
        Jb = np.vstack([J[:3] + np.cross(J[3:].T, o - p).T, J[3:]])
        dq = Jb.T @ np.linalg.solve(Jb @ Jb.T + damping * np.eye(6), error)
        step = np.max(np.abs(dq))
        if step > 0.3:
            dq *= 0.3 / step
        q = q + dq
    return None
