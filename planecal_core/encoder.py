"""Encoder model with actuator-to-joint coupling (seed 6.1.1 eq. 6.2, 6.4.1).

``q = C @ ((counts - zero) / gain)``: ``gain`` in counts per radian (may be
negative), ``zero`` the counts at the zero-reference position, ``C`` the
coupling matrix taking actuator angles to joint angles.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

#: The range of an encoder count: the controller's registers are 32-bit signed (seed Table 4's hex).
COUNT_MIN = -(2**31)
COUNT_MAX = 2**31 - 1


def joints_from_counts(counts: ArrayLike, zero: NDArray[np.float64], gain: NDArray[np.float64],
                       coupling: NDArray[np.float64]) -> NDArray[np.float64]:
    """Joint angles from encoder counts (seed eq. 6.2 with coupling, 6.4.1).

    Parameters
    ----------
    counts : ndarray, shape (n_samples, 6) or (6,)
    zero : ndarray, shape (6,)
        Counts at the zero-reference position.
    gain : ndarray, shape (6,)
        Counts per radian.
    coupling : ndarray, shape (6, 6)

    Returns
    -------
    ndarray, same shape as `counts`
        Joint angles, rad.
    """
    actuators = (np.asarray(counts, dtype=float) - zero) / gain
    return actuators @ coupling.T


def counts_from_joints(qs: ArrayLike, zero: NDArray[np.float64], gain: NDArray[np.float64],
                       coupling: NDArray[np.float64]) -> NDArray[np.float64]:
    """Encoder counts (as floats) for joint angles; inverse of `joints_from_counts`.

    ``counts = gain * (C^-1 q) + zero`` (seed 6.4.1).

    Parameters
    ----------
    qs : ndarray, shape (n_samples, 6) or (6,)
        Joint angles, rad.
    zero, gain : ndarray, shape (6,)
    coupling : ndarray, shape (6, 6)

    Returns
    -------
    ndarray, same shape as `qs`
        Counts, unrounded.
    """
    counts = actuators_from_joints(qs, coupling) * gain + zero
    return counts.reshape(np.shape(qs))


def actuators_from_joints(qs: ArrayLike, coupling: NDArray[np.float64]) -> NDArray[np.float64]:
    """Actuator angles ``C^-1 q`` of joint angles (seed 6.4.1): what a controller's joint angles are to the model.

    Parameters
    ----------
    qs : ndarray, shape (n_samples, 6) or (6,)
        Joint angles, rad.
    coupling : ndarray, shape (6, 6)

    Returns
    -------
    ndarray, shape (n_samples, 6)
        rad.
    """
    return np.linalg.solve(coupling, np.atleast_2d(np.asarray(qs, dtype=float)).T).T
