"""Validation: hold-out samples (seed 8.4) and the virtual gauge block (seed 9.3).

Hold-out: calibrate on part of the samples and compare the model error of
the rest with the initial and the updated parameters; a model that only
fits its own samples shows it here.

Gauge block: the calibrated robot measures four points on each of two
parallel faces, fits a plane to each and reports the distance between them.
`measure_gauge_block` does that for real readings; `simulate_gauge_block`
takes the readings on a simulated cell, where the block's true length is
known.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..calibration import CalibrationResult, calibrate
from ..encoder import counts_from_joints, joints_from_counts
from ..errors import FitError, InputError
from ..ik import joints_for_beam
from ..model import SystemModel, actuators_from_samples, beams_from_joints
from ..plane import distances_to_plane, n_tilde_from_point_normal
from ..sensor import beam_from_phi

if TYPE_CHECKING:
    from ..profile import Profile
    from ..samples import SampleSet
    from ..truth import CellTruth

#: Default share of the samples the hold-out fit uses (the seed used 50 of ~180).
DEFAULT_TRAIN_SHARE = 0.3


@dataclass(frozen=True)
class ErrorStats:
    """Model errors (measured minus predicted) of a set of samples, mm."""

    count: int
    rms: float
    max_abs: float
    mean: float
    std: float

    @classmethod
    def of(cls, errors: ArrayLike) -> ErrorStats:
        """The statistics of errors in m, shape (n,)."""
        e = np.asarray(errors) * 1e3
        return cls(len(e), float(np.sqrt(np.mean(e**2))), float(np.max(np.abs(e))), float(e.mean()), float(e.std()))

    def to_dict(self) -> dict[str, Any]:
        return {"count": self.count, "rms_mm": self.rms, "max_abs_mm": self.max_abs, "mean_mm": self.mean,
                "std_mm": self.std}


@dataclass(frozen=True)
class HoldoutResult:
    """Hold-out validation (seed 8.4).

    Attributes
    ----------
    train_rows, test_rows : ndarray, shape (n,), int
        1-based data rows of the fit's and the validation's samples.
    before, after : ErrorStats
        The validation samples' model error with the initial and the
        updated parameters.
    fit : ErrorStats
        The fit's own samples, updated parameters.
    result : CalibrationResult
        The calibration on the training samples.
    errors_before, errors_after : ndarray, shape (n_test,)
        m.
    """

    train_rows: NDArray[np.int64]
    test_rows: NDArray[np.int64]
    before: ErrorStats
    after: ErrorStats
    fit: ErrorStats
    result: CalibrationResult
    errors_before: NDArray[np.float64]
    errors_after: NDArray[np.float64]

    def to_dict(self) -> dict[str, Any]:
        return {"train_samples": len(self.train_rows), "validation_samples": len(self.test_rows),
                "validation_before": self.before.to_dict(), "validation_after": self.after.to_dict(),
                "fit_after": self.fit.to_dict()}


def holdout_validation(profile: Profile, samples: SampleSet, train: int | float = DEFAULT_TRAIN_SHARE,
                       rng: np.random.Generator | None = None,
                       joints: tuple[int, ...] | None = None) -> HoldoutResult:
    """Fit on a random part of the samples, validate on the rest (seed 8.4).

    Parameters
    ----------
    profile : Profile
    samples : SampleSet
    train : int or float
        Number of training samples, or their share in (0, 1).
    rng : numpy.random.Generator, optional
        Default seeded with 0.
    joints : sequence of int, optional

    Returns
    -------
    HoldoutResult

    Raises
    ------
    InputError
        A training share that leaves no sample to fit or none to validate.
    FitError
        The calibration on the training samples failed.
    """
    n = len(samples)
    n_train = int(round(train * n)) if isinstance(train, float) else int(train)
    if not 0 < n_train < n:
        raise InputError(f"hold-out: expected between 1 and {n - 1} training samples of {n}, got {n_train}")
    rng = np.random.default_rng(0) if rng is None else rng
    order = rng.permutation(n)
    train_index, test_index = np.sort(order[:n_train]), np.sort(order[n_train:])
    result = calibrate(profile, samples.subset(train_index), joints)
    if not result.success:
        raise FitError(f"hold-out: the calibration on {n_train} samples failed ({result.reason})")
    model = SystemModel.from_profile(profile, result.joints)
    test = samples.subset(test_index)
    actuators = actuators_from_samples(test, profile)
    before = test.distances - model.distances(result.initial, actuators, test.planes)
    after = test.distances - model.distances(result.parameters, actuators, test.planes)
    return HoldoutResult(
        train_rows=samples.rows[train_index], test_rows=test.rows, before=ErrorStats.of(before),
        after=ErrorStats.of(after), fit=ErrorStats.of(result.residuals[result.used]), result=result,
        errors_before=before, errors_after=after,
    )


def beam_points(profile: Profile, counts: ArrayLike, distances: ArrayLike) -> NDArray[np.float64]:
    """Measured points ``o + d z`` in the base frame under a profile (seed eq. 6.13).

    Parameters
    ----------
    profile : Profile
        The (calibrated) model the robot measures with.
    counts : ndarray, shape (n, 6)
    distances : ndarray, shape (n,)
        m.

    Returns
    -------
    ndarray, shape (n, 3)
    """
    qs = joints_from_counts(np.atleast_2d(counts), profile.zero, profile.gain, profile.coupling)
    origins, directions = beams_from_joints(profile.dh, qs, profile.sensor_origin, beam_from_phi(profile.sensor_phi))
    return origins + np.asarray(distances)[:, None] * directions


def fit_plane(points: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:
    """Least-squares plane through points.

    Parameters
    ----------
    points : ndarray, shape (n, 3), n >= 3

    Returns
    -------
    centroid : ndarray, shape (3,)
    normal : ndarray, shape (3,)
        Unit.
    rms : float
        RMS distance of the points from the plane.
    """
    centroid = points.mean(axis=0)
    _, s, Vt = np.linalg.svd(points - centroid)
    return centroid, Vt[-1], float(s[-1] / np.sqrt(len(points)))


@dataclass(frozen=True)
class GaugeBlock:
    """A block whose two parallel faces are `length` apart.

    Attributes
    ----------
    centre : ndarray, shape (3,)
        Base frame, m.
    axis : ndarray, shape (3,)
        Unit direction from face A to face B.
    length : float
        m.
    half_width : float
        The four points on each face sit at +-`half_width` around its centre, m.
    """

    centre: NDArray[np.float64]
    axis: NDArray[np.float64]
    length: float
    half_width: float = 0.004


@dataclass(frozen=True)
class GaugeMeasurement:
    """A gauge block measured with a model.

    Attributes
    ----------
    length : float
        Mean distance of each face's points from the other face's plane, m.
    parallelism_deg : float
        Angle between the two fitted planes.
    flatness : tuple of float
        RMS distance of each face's points from its plane, m.
    true_length : float or None
    """

    length: float
    parallelism_deg: float
    flatness: tuple[float, float]
    true_length: float | None = None

    @property
    def error(self) -> float | None:
        """Measured minus true length, m, when the true length is known."""
        return None if self.true_length is None else self.length - self.true_length

    def to_dict(self) -> dict[str, Any]:
        return {"length_mm": self.length * 1e3, "parallelism_deg": self.parallelism_deg,
                "flatness_mm": [f * 1e3 for f in self.flatness],
                "true_length_mm": None if self.true_length is None else self.true_length * 1e3,
                "error_mm": None if self.error is None else self.error * 1e3}


def measure_gauge_block(profile: Profile, counts_a: ArrayLike, distances_a: ArrayLike, counts_b: ArrayLike,
                        distances_b: ArrayLike, true_length: float | None = None) -> GaugeMeasurement:
    """Length of a block from readings on its two faces (seed 9.3, "Validation tests").

    Parameters
    ----------
    profile : Profile
        The calibrated model.
    counts_a, counts_b : ndarray, shape (n, 6), n >= 3 (4 in the seed)
    distances_a, distances_b : ndarray, shape (n,)
        m.
    true_length : float, optional

    Returns
    -------
    GaugeMeasurement
    """
    pa = beam_points(profile, counts_a, distances_a)
    pb = beam_points(profile, counts_b, distances_b)
    ca, na, fa = fit_plane(pa)
    cb, nb, fb = fit_plane(pb)
    length = 0.5 * (np.mean(np.abs((pb - ca) @ na)) + np.mean(np.abs((pa - cb) @ nb)))
    angle = float(np.degrees(np.arccos(np.clip(abs(na @ nb), 0.0, 1.0))))
    return GaugeMeasurement(float(length), angle, (fa, fb), true_length)


def gauge_block_poses(profile: Profile, block: GaugeBlock, seeds: ArrayLike,
                      stand_off: float = 0.08) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Encoder counts that aim the beam at four points on each face.

    The beam meets each face square-on from `stand_off`; the robot moves
    with `profile`'s model, as it would in the cell.

    Parameters
    ----------
    profile : Profile
    block : GaugeBlock
    seeds : ndarray, shape (k, 6)
        Joints to start the inverse kinematics from, tried in turn after the
        previous point's solution (e.g. the calibration's poses).

    Returns
    -------
    counts_a, counts_b : ndarray, shape (4, 6), int64

    Raises
    ------
    InputError
        When a point cannot be reached.
    """
    axis = block.axis / np.linalg.norm(block.axis)
    u = np.cross(axis, [0.0, 0.0, 1.0] if abs(axis[2]) < 0.9 else [1.0, 0.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(axis, u)
    beam = beam_from_phi(profile.sensor_phi)
    out = []
    q = None
    for side in (-1.0, 1.0):
        face = block.centre + side * block.length / 2 * axis
        direction = -side * axis
        counts = []
        for du, dv in ((1, 1), (-1, 1), (-1, -1), (1, -1)):
            target = face + block.half_width * (du * u + dv * v)
            q_new = None
            for seed in ([q] if q is not None else []) + list(np.atleast_2d(seeds)):
                q_new = joints_for_beam(profile.dh, profile.sensor_origin, beam, target - stand_off * direction,
                                        direction, seed, profile.joint_limits)
                if q_new is not None:
                    break
            if q_new is None:
                raise InputError(f"gauge block: the face point {np.round(target, 4).tolist()} m cannot be reached "
                                 "with the beam square to the face")
            q = q_new
            counts.append(np.rint(counts_from_joints(q, profile.zero, profile.gain, profile.coupling)))
        out.append(np.array(counts, dtype=np.int64))
    return out[0], out[1]


def simulate_gauge_block(profile: Profile, truth: CellTruth, block: GaugeBlock, seeds: ArrayLike,
                         rng: np.random.Generator | None = None, laser_noise: float = 0.0) -> GaugeMeasurement:
    """Measure a block on a simulated cell with `profile`'s model.

    The robot aims with `profile`; the laser reads the true distance to the
    true faces at the true beam (`truth`); the points are computed with
    `profile` again.

    Parameters
    ----------
    profile : Profile
        The model under test (nominal or calibrated).
    truth : CellTruth
    block : GaugeBlock
    seeds : ndarray, shape (k, 6)
        See `gauge_block_poses`.
    rng : numpy.random.Generator, optional
        Needed when `laser_noise` > 0.
    laser_noise : float
        m.

    Returns
    -------
    GaugeMeasurement
    """
    counts_a, counts_b = gauge_block_poses(profile, block, seeds)
    axis = block.axis / np.linalg.norm(block.axis)
    readings = []
    for side, counts in ((-1.0, counts_a), (1.0, counts_b)):
        n_tilde = n_tilde_from_point_normal(block.centre + side * block.length / 2 * axis, side * axis)
        origins, beams = truth.beams(profile, counts)
        d = distances_to_plane(np.broadcast_to(n_tilde, origins.shape), origins, beams)
        if laser_noise > 0:
            assert rng is not None, "noisy readings need an rng"
            d = d + rng.normal(0.0, laser_noise, len(d))
        readings.append(d)
    return measure_gauge_block(profile, counts_a, readings[0], counts_b, readings[1], true_length=block.length)


#: Directions tried for a block's length, base frame: along x, y, the
#: diagonals between them, then vertical.
BLOCK_AXES = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.7071, 0.7071, 0.0], [0.7071, -0.7071, 0.0],
                       [0.0, 0.0, 1.0]])


def place_gauge_block(profile: Profile, centre: ArrayLike, length: float, seeds: ArrayLike,
                      half_width: float = 0.004) -> GaugeBlock:
    """A gauge block at `centre` whose both faces the robot can measure.

    Tries the directions of `BLOCK_AXES` in turn.

    Parameters
    ----------
    centre : ndarray, shape (3,)
    length : float
        m.
    seeds : ndarray, shape (k, 6)

    Returns
    -------
    GaugeBlock

    Raises
    ------
    InputError
        When no direction lets the beam reach both faces.
    """
    centre = np.asarray(centre, dtype=float)
    for axis in BLOCK_AXES:
        block = GaugeBlock(centre, axis / np.linalg.norm(axis), length, half_width)
        try:
            gauge_block_poses(profile, block, seeds)
        except InputError:
            continue
        return block
    raise InputError(f"gauge block: no direction lets the beam reach both faces of a block at "
                     f"{np.round(centre, 3).tolist()} m")
