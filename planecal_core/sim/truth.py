"""Drawing the simulated cell's hidden truth: a profile plus seeded errors.

What the real cell hides from its profile: the joints' zero errors, where the
plates really are and how the sensor is really mounted. `make_truth` draws
them as a `planecal_core.truth.CellTruth`, the truth a test or demo compares
a calibration against (`planecal_core.truth.save_truth` writes it).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from ..plane import Plate
from ..truth import CellTruth

if TYPE_CHECKING:
    from ..profile import Profile


def _random_ball(rng: np.random.Generator, radius: float) -> NDArray[np.float64]:
    """A point uniform in the ball of `radius` about the origin, shape (3,)."""
    direction = rng.normal(size=3)
    return direction / np.linalg.norm(direction) * radius * rng.uniform() ** (1 / 3)


def make_truth(profile: Profile, seed: int | None = None, joint_error: float = 3e-3, plate_shift: float = 2e-3,
               plate_tilt: float = 0.02, sensor_shift: float = 0.01, sensor_tilt: float = 0.02) -> CellTruth:
    """Draw the hidden errors of a cell.

    Parameters
    ----------
    profile : Profile
        The nominal cell.
    seed : int or None
    joint_error : float
        Each joint's zero error is uniform in +-`joint_error`, rad.
    plate_shift : float
        Each plate moves uniformly by up to this much per axis, m.
    plate_tilt : float
        Each plate turns about its in-plane axes by up to this much, rad.
    sensor_shift : float
        The beam origin (or a probe's tip) moves by up to this distance, m.
    sensor_tilt : float
        Each beam angle changes by up to this much, rad.

    Returns
    -------
    CellTruth
    """
    rng = np.random.default_rng(seed)
    offsets = rng.uniform(-joint_error, joint_error, 6)
    plates = []
    for plate in profile.planes:
        x_axis, y_axis = plate.frame()
        tilt = rng.uniform(-plate_tilt, plate_tilt, 3)
        R = Rotation.from_rotvec(tilt[0] * x_axis + tilt[1] * y_axis + tilt[2] * plate.normal).as_matrix()
        plates.append(Plate(R @ plate.normal, plate.point + rng.uniform(-plate_shift, plate_shift, 3), plate.name,
                            R @ x_axis, plate.size))
    # The kind's sensor parameters (a laser's origin and angles, a probe's tip), drawn in their order.
    def shifted(v: NDArray[np.float64]) -> NDArray[np.float64]:
        return v + _random_ball(rng, sensor_shift)

    draw = {"origin": shifted, "tip": shifted, "phi": lambda v: v + rng.uniform(-sensor_tilt, sensor_tilt, len(v))}
    sensor: dict[str, Any] = {"sensor_origin": None, "sensor_phi": None}
    sensor.update({f"sensor_{name}": draw[name](getattr(profile.sensor, name))
                   for name, _ in profile.measurement_kind.fields})
    return CellTruth(encoder_zero=profile.zero - profile.gain * offsets, plates=tuple(plates), seed=seed, **sensor)
