"""The hidden ground truth of a simulated cell, as plain arrays.

Validation on a simulated cell compares what the calibrated model says with
what really happens. "Really" is this truth: the encoders' true zero
references, the true sensor mount and the true plates, on the profile's
robot (DH, gains and coupling are taken as exact). Two JSON forms are read:
``examples/mc70_truth.json``'s ::

    {"encoder_zero_counts": [6 numbers], "sensor_origin": [3], "sensor_phi": [2],
     "n_tildes": [[3], ...]}

and the simulated cell's (`planecal_core.sim.CellTruth.to_dict`), with
``encoder_zero`` and ``planes: [{"n_tilde": [3], ...}, ...]``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..encoder import joints_from_counts
from ..errors import InputError
from ..kinematics import flange2base_transforms
from ..model import ParameterLayout, SystemModel, actuators_from_counts, beams_from_joints
from ..sensor import beam_from_phi

_SHAPES = {"encoder_zero_counts": (6,), "sensor_origin": (3,), "sensor_phi": (2,), "n_tildes": (None, 3)}
#: The simulated cell's names for the same quantities.
_SIM_KEYS = {"encoder_zero_counts": "encoder_zero"}


@dataclass
class GroundTruth:
    """What a simulated cell really is.

    Attributes
    ----------
    zero : ndarray, shape (6,)
        True zero-reference counts.
    sensor_origin : ndarray, shape (3,)
        True beam origin, flange frame, m.
    sensor_phi : ndarray, shape (2,)
        True beam angles, rad.
    n_tildes : ndarray, shape (n_planes, 3)
        True plane vectors, base frame, 1/m.
    """

    zero: np.ndarray
    sensor_origin: np.ndarray
    sensor_phi: np.ndarray
    n_tildes: np.ndarray

    def offsets(self, profile):
        """True actuator offsets against the profile's zero, shape (6,), rad (seed 6.3)."""
        return (profile.zero - self.zero) / profile.gain

    def parameters(self, profile):
        """The true parameter vector with all six joints, and its layout.

        Returns
        -------
        x : ndarray, shape (6 + 5 + 3 * n_planes,)
        layout : ParameterLayout
        """
        layout = ParameterLayout((1, 2, 3, 4, 5, 6), len(self.n_tildes))
        return layout.pack(self.offsets(profile), self.sensor_origin, self.sensor_phi, self.n_tildes), layout

    def joints(self, profile, counts):
        """True joint angles of encoder readings, shape (n, 6), rad."""
        return joints_from_counts(counts, self.zero, profile.gain, profile.coupling)

    def flange_positions(self, profile, counts):
        """True flange positions of encoder readings, shape (n, 3), m."""
        return flange2base_transforms(profile.dh, self.joints(profile, np.atleast_2d(counts)))[:, :3, 3]

    def beams(self, profile, counts):
        """True beam origins and directions in the base frame.

        Parameters
        ----------
        counts : ndarray, shape (n, 6)

        Returns
        -------
        origins, directions : ndarray, shape (n, 3)
        """
        return beams_from_joints(profile.dh, self.joints(profile, np.atleast_2d(counts)), self.sensor_origin,
                                 beam_from_phi(self.sensor_phi))

    def distances(self, profile, counts, planes, rng=None, laser_noise=0.0):
        """True laser readings on the cell's plates (seed eq. 6.14), m.

        Parameters
        ----------
        counts : ndarray, shape (n, 6)
        planes : ndarray, shape (n,), int
            0-based plate of each reading.
        rng : numpy.random.Generator, optional
            Needed when `laser_noise` > 0.
        laser_noise : float
            Standard deviation of the reading, m.

        Returns
        -------
        ndarray, shape (n,)
        """
        x, layout = self.parameters(profile)
        model = SystemModel(profile.dh, profile.coupling, layout)
        actuators = actuators_from_counts(counts, profile.zero, profile.gain)
        d = model.distances(x, actuators, np.asarray(planes))
        if laser_noise > 0:
            d = d + rng.normal(0.0, laser_noise, len(d))
        return d

    def to_dict(self):
        return {
            "encoder_zero_counts": self.zero.tolist(),
            "sensor_origin": self.sensor_origin.tolist(),
            "sensor_phi": self.sensor_phi.tolist(),
            "n_tildes": np.atleast_2d(self.n_tildes).tolist(),
        }


def truth_from_dict(data, source="<truth>"):
    """Validate a truth document (see the module docstring).

    Raises
    ------
    InputError
        Naming the key that is missing or malformed.
    """
    if not isinstance(data, dict):
        raise InputError(f"{source}: expected a JSON object with {', '.join(_SHAPES)}")
    data = dict(data)
    for ours, theirs in _SIM_KEYS.items():
        if ours not in data and theirs in data:
            data[ours] = data[theirs]
    if "n_tildes" not in data and isinstance(data.get("planes"), list):
        try:
            data["n_tildes"] = [p["n_tilde"] for p in data["planes"]]
        except (TypeError, KeyError):
            raise InputError(f"{source}: planes: expected a list of objects with n_tilde") from None
    arrays = {}
    for key, shape in _SHAPES.items():
        if key not in data:
            raise InputError(f"{source}: {key}: missing")
        try:
            value = np.array(data[key], dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"{source}: {key}: expected numbers, got {data[key]!r}") from None
        if value.ndim != len(shape) or any(s is not None and s != v for s, v in zip(shape, value.shape)):
            want = "x".join("N" if s is None else str(s) for s in shape)
            raise InputError(f"{source}: {key}: expected an array of {want} numbers, got shape {value.shape}")
        if not np.all(np.isfinite(value)):
            raise InputError(f"{source}: {key}: expected finite numbers")
        arrays[key] = value
    return GroundTruth(arrays["encoder_zero_counts"], arrays["sensor_origin"], arrays["sensor_phi"], arrays["n_tildes"])


def load_truth(path):
    """Load a cell's truth JSON (e.g. ``examples/mc70_truth.json``).

    Returns
    -------
    GroundTruth
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise InputError(f"{path}: cannot read truth file: {exc.strerror or exc}") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"{path}: not a JSON truth file: {exc}") from None
    return truth_from_dict(data, str(path))


def check_truth(truth, profile, source="truth"):
    """Raise InputError when the truth's plates do not match the profile's."""
    if len(truth.n_tildes) != len(profile.planes):
        raise InputError(
            f"{source}: n_tildes has {len(truth.n_tildes)} plane(s), the profile has {len(profile.planes)}"
        )


def ground_truth_from_sim(sim_truth):
    """The `GroundTruth` of a simulated cell's truth (`planecal_core.sim.CellTruth`)."""
    return GroundTruth(np.array(sim_truth.encoder_zero, dtype=float), np.array(sim_truth.sensor_origin, dtype=float),
                       np.array(sim_truth.sensor_phi, dtype=float), np.array([p.n_tilde for p in sim_truth.plates]))
