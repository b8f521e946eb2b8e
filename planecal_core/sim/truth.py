"""The simulated cell's hidden ground truth: a profile plus seeded errors.

What the real cell hides from its profile: the joints' zero errors, where the
plates really are and how the sensor is really mounted. `make_truth` draws
them; `CellTruth.to_dict` is the JSON a test or demo compares a calibration
against.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from ..errors import InputError
from ..plane import n_tilde_from_point_normal


@dataclass
class Plate:
    """A plate in the base frame.

    Attributes
    ----------
    point : ndarray, shape (3,)
        Corner, m.
    normal : ndarray, shape (3,)
        Unit normal, on the side the sensor measures from.
    x_axis : ndarray, shape (3,)
        Unit direction of the length, in the plate.
    size : ndarray, shape (2,) or None
        (length, width), m; None for an unbounded plane.
    """

    point: np.ndarray
    normal: np.ndarray
    x_axis: np.ndarray
    size: np.ndarray | None

    @property
    def y_axis(self):
        return np.cross(self.normal, self.x_axis)

    @property
    def n_tilde(self):
        return n_tilde_from_point_normal(self.point, self.normal)


def plate_from_plane(plane):
    """A `Plate` for a profile `Plane`, completing a missing x axis."""
    normal = plane.normal / np.linalg.norm(plane.normal)
    x = plane.x_axis if plane.x_axis is not None else np.cross([0.0, 1.0, 0.0], normal)
    if np.linalg.norm(x) < 1e-9:
        x = np.cross([1.0, 0.0, 0.0], normal)
    x = x - np.dot(x, normal) * normal
    return Plate(np.array(plane.point, float), normal, x / np.linalg.norm(x),
                 None if plane.size is None else np.array(plane.size, float))


@dataclass
class CellTruth:
    """The real cell behind a profile.

    Attributes
    ----------
    offsets : ndarray, shape (6,)
        Actuator angle offsets, rad, in the model's convention
        ``q = C ((counts - zero) / gain + offsets)``.
    encoder_zero : ndarray, shape (6,)
        True zero-reference counts, ``zero - gain * offsets``.
    sensor_origin : ndarray, shape (3,)
        m, flange frame.
    sensor_phi : ndarray, shape (2,)
        rad.
    plates : list of Plate
    seed : int or None
    """

    offsets: np.ndarray
    encoder_zero: np.ndarray
    sensor_origin: np.ndarray
    sensor_phi: np.ndarray
    plates: list
    seed: int | None = None

    def to_dict(self):
        return {
            "seed": self.seed,
            "offsets": self.offsets.tolist(),
            "encoder_zero": self.encoder_zero.tolist(),
            "sensor_origin": self.sensor_origin.tolist(),
            "sensor_phi": self.sensor_phi.tolist(),
            "planes": [
                {"point": p.point.tolist(), "normal": p.normal.tolist(), "x_axis": p.x_axis.tolist(),
                 "size": None if p.size is None else p.size.tolist(), "n_tilde": p.n_tilde.tolist()}
                for p in self.plates
            ],
        }

    def write_json(self, path):
        path = Path(path)
        try:
            path.write_text(json.dumps(self.to_dict(), indent=2) + "\n", encoding="utf-8")
        except OSError as exc:
            raise InputError(f"{path}: cannot write truth: {exc.strerror or exc}") from None

    @classmethod
    def from_dict(cls, data):
        plates = [Plate(np.array(p["point"]), np.array(p["normal"]), np.array(p["x_axis"]),
                        None if p["size"] is None else np.array(p["size"])) for p in data["planes"]]
        return cls(np.array(data["offsets"]), np.array(data["encoder_zero"]), np.array(data["sensor_origin"]),
                   np.array(data["sensor_phi"]), plates, data.get("seed"))

    @classmethod
    def read_json(cls, path):
        try:
            return cls.from_dict(json.loads(Path(path).read_text(encoding="utf-8")))
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise InputError(f"{path}: not a truth file: {exc}") from None


def _random_ball(rng, radius):
    direction = rng.normal(size=3)
    return direction / np.linalg.norm(direction) * radius * rng.uniform() ** (1 / 3)


def make_truth(profile, seed=None, joint_error=3e-3, plate_shift=2e-3, plate_tilt=0.02,
               sensor_shift=0.01, sensor_tilt=0.02):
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
        The beam origin moves by up to this distance, m.
    sensor_tilt : float
        Each beam angle changes by up to this much, rad.

    Returns
    -------
    CellTruth
    """
    rng = np.random.default_rng(seed)
    offsets = rng.uniform(-joint_error, joint_error, 6)
    plates = []
    for plane in profile.planes:
        nominal = plate_from_plane(plane)
        tilt = rng.uniform(-plate_tilt, plate_tilt, 3)
        axis = tilt[0] * nominal.x_axis + tilt[1] * nominal.y_axis + tilt[2] * nominal.normal
        R = Rotation.from_rotvec(axis).as_matrix()
        plates.append(Plate(nominal.point + rng.uniform(-plate_shift, plate_shift, 3), R @ nominal.normal,
                            R @ nominal.x_axis, nominal.size))
    return CellTruth(
        offsets=offsets,
        encoder_zero=profile.zero - profile.gain * offsets,
        sensor_origin=profile.sensor_origin + _random_ball(rng, sensor_shift),
        sensor_phi=profile.sensor_phi + rng.uniform(-sensor_tilt, sensor_tilt, 2),
        plates=plates,
        seed=seed,
    )
