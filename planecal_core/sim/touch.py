"""The simulated probe cell: the joints at which the true tip touches the true plates.

A probe's sample is a touch: the controller reports its joint angles when
the tip meets the plate. `touch_joints` draws touches on each plate as a
probing run takes them (a point well inside the plate, the probe's axis,
the flange's z, within a cone about the plate's inward normal), solves the
true robot's inverse kinematics for the true tip on the true plate, and
reports the joints as the controller would: through its nominal zero
references, to `REPORTED_DECIMALS` decimals of a degree. The tip meets the
plate within `PROBE_NOISE` (a normal deviation along the plate's normal).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from ..encoder import counts_from_joints, joints_from_counts
from ..ik import joints_for_beam

if TYPE_CHECKING:
    from ..profile import Profile
    from ..truth import CellTruth

#: Standard deviation of where a touch is taken along the plate's normal, m (issue 10: 5 um).
PROBE_NOISE = 5e-6
#: Decimals of a degree the controller reports joint angles with.
REPORTED_DECIMALS = 6
#: The probe's axis in the flange frame.
PROBE_AXIS = np.array([0.0, 0.0, 1.0])
#: Where the inverse kinematics starts looking for each plate's first touch.
Q_GUESS = np.array([0.8, 0.3, 0.3, 0.0, -0.8, 0.0])
#: Draws per touch asked for before a plate is given up.
ATTEMPTS_PER_TOUCH = 50


def touch_joints(profile: Profile, truth: CellTruth, count: int, planes: list[int], rng: np.random.Generator,
                 cone_deg: float = 30.0, noise: float = PROBE_NOISE) -> tuple[NDArray[np.float64], NDArray[np.intp],
                                                                               int]:
    """Touches of the true plates by the true tip, as the controller reports them.

    Parameters
    ----------
    profile : Profile
        The nominal cell (a probe's): its base, DH, encoder model and limits.
    truth : CellTruth
        The real cell: its zero references, tip and plates (world frame).
    count : int
        Touches per plate.
    planes : list of int
        0-based plates, in turn.
    rng : numpy.random.Generator
    cone_deg : float
        Half-angle of the probe's axis about the plate's inward normal.
    noise : float
        m.

    Returns
    -------
    joints_deg : ndarray, shape (n, 6)
        Reported joint angles, degrees.
    touched : ndarray, shape (n,), int
        0-based plate of each touch.
    unreachable : int
        Draws the true robot could not reach within its joint limits.
    """
    world2base = np.linalg.inv(profile.base)
    R, t = world2base[:3, :3], world2base[:3, 3]
    tip = truth.sensor_vector(profile.measurement_kind)
    joints, touched, unreachable = [], [], 0
    for k in planes:
        plate = truth.plates[k]
        x_axis, y_axis = plate.frame()
        size = plate.size if plate.size is not None else np.array([0.2, 0.2])
        q_seed, taken = Q_GUESS, 0
        for _ in range(ATTEMPTS_PER_TOUCH * count):
            if taken == count:
                break
            point = plate.at(rng.uniform(0.1, 0.9, 2) * size) + rng.normal(0.0, noise) * plate.normal
            tilt, azimuth = np.radians(cone_deg) * np.sqrt(rng.uniform()), rng.uniform(0, 2 * np.pi)
            axis = -(np.cos(tilt) * plate.normal
                     + np.sin(tilt) * (np.cos(azimuth) * x_axis + np.sin(azimuth) * y_axis))
            q = joints_for_beam(profile.dh, tip, PROBE_AXIS, R @ point + t, R @ axis, q_seed, profile.joint_limits)
            if q is None:
                unreachable += 1
                continue
            joints.append(q)
            touched.append(k)
            q_seed, taken = q, taken + 1
    true_q = np.array(joints).reshape(-1, 6)
    # The encoders see the true joints; the controller turns them into angles with its nominal zero.
    counts = counts_from_joints(true_q, truth.encoder_zero, profile.gain, profile.coupling)
    reported = np.degrees(joints_from_counts(counts, profile.zero, profile.gain, profile.coupling))
    return np.round(reported, REPORTED_DECIMALS).astype(np.float64), np.array(touched, dtype=np.intp), unreachable
