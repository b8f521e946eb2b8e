"""Laser distance sensor model (seed 6.1.2, eq. 6.5-6.8).

The sensor is a point ``origin`` and a beam direction in the flange frame.
The direction is ``Rot_z(phi_z) Rot_y(phi_y) z_flange``, written from the
two angles ``phi = (phi_y, phi_z)``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray


def beam_from_phi(phi: NDArray[np.float64] | Sequence[float]) -> NDArray[np.float64]:
    """Unit beam direction in the flange frame (seed eq. 6.7).

    ``z = [cos(pz) sin(py), sin(pz) sin(py), cos(py)]``.

    Parameters
    ----------
    phi : array-like, shape (2,)
        (pitch about flange y, roll about flange z), rad.

    Returns
    -------
    ndarray, shape (3,)
    """
    py, pz = phi
    return np.array([np.cos(pz) * np.sin(py), np.sin(pz) * np.sin(py), np.cos(py)])


def beam_derivative_from_phi(phi: NDArray[np.float64] | Sequence[float]) -> NDArray[np.float64]:
    """Derivative of the beam direction with respect to ``phi`` (seed 6.2.2).

    Parameters
    ----------
    phi : array-like, shape (2,)

    Returns
    -------
    ndarray, shape (3, 2)
        Columns ``dz/dphi_y`` and ``dz/dphi_z``.
    """
    py, pz = phi
    return np.array(
        [
            [np.cos(pz) * np.cos(py), -np.sin(pz) * np.sin(py)],
            [np.sin(pz) * np.cos(py), np.cos(pz) * np.sin(py)],
            [-np.sin(py), 0.0],
        ]
    )
