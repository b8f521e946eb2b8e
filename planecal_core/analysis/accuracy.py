"""Positioning accuracy on a simulated cell: what a calibration buys in mm.

The controller turns a commanded flange position into joints with its
nominal kinematics and into counts with its zero references; the robot then
really stands where the true zero references put it. Before calibration the
controller holds the profile's zero references, after it the calibrated
ones, rounded to whole counts as they are entered.

* `flange_errors`: the flange position error at given joints.
* `iso9283`: the five poses P1-P5 on the diagonals of a test cube's
  measuring plane (seed 3.2-3.3, ISO 9283 fig. 15), ``cycles`` visits each
  with joint repeatability noise, and the positioning accuracy ``AP_p``
  (seed eq. 3.1, 3.2) of each pose, with the distance accuracy ``AD_p``
  between every pair of poses. A turn of the whole robot about its base
  axis (an error of joint 1, which this method cannot see, seed 6.2)
  changes ``AP_p`` but no distance.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ..encoder import counts_from_joints
from ..errors import InputError
from ..ik import joints_for_beam
from ..kinematics import flange2base_transforms
from ..model import joints_from_samples

if TYPE_CHECKING:
    from ..calibration import CalibrationResult
    from ..profile import Profile
    from ..truth import CellTruth

#: Joint repeatability noise of a visit, rad (the simulated cell's joint noise).
JOINT_NOISE = 2e-5
#: ISO 9283: P2-P5 sit this share of the diagonal from the measuring plane's corners.
DIAGONAL_SHARE = 0.1


def flange_errors(profile: Profile, controller_zero: NDArray[np.float64], truth: CellTruth,
                  qs: NDArray[np.float64]) -> NDArray[np.float64]:
    """Flange position errors of commanded joints.

    Parameters
    ----------
    profile : Profile
    controller_zero : ndarray, shape (6,)
        Zero references the controller uses, counts.
    truth : CellTruth
    qs : ndarray, shape (n, 6)
        Joints the controller commands, rad.

    Returns
    -------
    ndarray, shape (n, 3)
        Attained minus commanded flange position, m.
    """
    counts = np.rint(counts_from_joints(qs, controller_zero, profile.gain, profile.coupling))
    commanded = flange2base_transforms(profile.dh, qs)[:, :3, 3]
    return truth.flange_positions(profile, counts) - commanded


@dataclass(frozen=True)
class IsoCube:
    """An ISO 9283 test cube, edges parallel to the base axes.

    Attributes
    ----------
    centre : ndarray, shape (3,)
        m.
    edge : float
        m.
    direction : ndarray, shape (3,)
        The flange z axis at every pose, base frame.
    """

    centre: NDArray[np.float64]
    edge: float
    direction: NDArray[np.float64]

    def positions(self) -> NDArray[np.float64]:
        """P1 (the centre) to P5 on the diagonals of the measuring plane, shape (5, 3).

        The measuring plane is the diagonal plane through the cube's edges at
        (-x, -y) and (+x, +y); P2-P5 sit `DIAGONAL_SHARE` of each diagonal
        from its corners.
        """
        h = self.edge / 2
        corners = self.centre + h * np.array([[-1, -1, -1], [1, 1, -1], [1, 1, 1], [-1, -1, 1]], dtype=float)
        opposite = corners[[2, 3, 0, 1]]
        return np.vstack([self.centre, corners + DIAGONAL_SHARE * (opposite - corners)])


def cube_in_volume(profile: Profile, qs: NDArray[np.float64], share: float = 0.8) -> IsoCube:
    """The largest test cube centred in the flange positions' bounding box.

    Parameters
    ----------
    qs : ndarray, shape (n, 6)
        The calibration's poses, joint angles in rad (they span the calibrated volume).
    share : float
        Of the box's smallest extent taken as the edge.

    Returns
    -------
    IsoCube
    """
    frames = flange2base_transforms(profile.dh, qs)
    p = frames[:, :3, 3]
    lo, hi = p.min(axis=0), p.max(axis=0)
    z = frames[:, :3, 2].mean(axis=0)
    return IsoCube((lo + hi) / 2, float(share * np.min(hi - lo)), z / np.linalg.norm(z))


def joints_for_positions(profile: Profile, positions: NDArray[np.float64], direction: NDArray[np.float64],
                         seeds: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Nominal inverse kinematics: flange at each position, flange z along `direction`.

    Parameters
    ----------
    positions : ndarray, shape (n, 3)
    direction : ndarray, shape (3,)
    seeds : ndarray, shape (k, 6)
        Start joints; the nearest (by nominal flange position) is tried first.

    Returns
    -------
    qs : ndarray, shape (m, 6)
    reached : ndarray, shape (n,), bool
    """
    seed_positions = flange2base_transforms(profile.dh, seeds)[:, :3, 3]
    out, reached = [], np.zeros(len(positions), dtype=bool)
    for i, p in enumerate(positions):
        for k in np.argsort(np.linalg.norm(seed_positions - p, axis=1))[:3]:
            q = joints_for_beam(profile.dh, np.zeros(3), np.array([0.0, 0.0, 1.0]), p, direction, seeds[k],
                                profile.joint_limits)
            if q is not None:
                out.append(q)
                reached[i] = True
                break
    return np.array(out).reshape(-1, 6), reached


@dataclass(frozen=True)
class PoseAccuracy:
    """ISO 9283 pose accuracy of one controller state.

    Attributes
    ----------
    ap : ndarray, shape (5,)
        Positioning accuracy AP_p of P1-P5, m (seed eq. 3.1).
    ap_xyz : ndarray, shape (5, 3)
        AP_x, AP_y, AP_z, m.
    ad : dict
        Distance accuracy AD_p of each pair ``"P2-P4"``, m.
    """

    ap: NDArray[np.float64]
    ap_xyz: NDArray[np.float64]
    ad: dict[str, float]

    @property
    def ap_max(self) -> float:
        """The largest AP_p, m."""
        return float(self.ap.max())

    @property
    def ad_max(self) -> float:
        """The largest AD_p, m."""
        return float(max(self.ad.values()))

    def to_dict(self) -> dict[str, Any]:
        return {"ap_mm": (self.ap * 1e3).tolist(), "ap_max_mm": self.ap_max * 1e3,
                "ap_xyz_mm": (self.ap_xyz * 1e3).tolist(),
                "ad_mm": {k: v * 1e3 for k, v in self.ad.items()}, "ad_max_mm": self.ad_max * 1e3}


@dataclass(frozen=True)
class AccuracyTest:
    """Before and after calibration, on the same poses.

    Attributes
    ----------
    cube : IsoCube
    before, after : PoseAccuracy
    grid_before, grid_after : ndarray, shape (n_grid,)
        Flange position error magnitude over the grid, m.
    grid_points : int
        Grid positions reached (of those asked).
    """

    cube: IsoCube
    before: PoseAccuracy
    after: PoseAccuracy
    grid_before: NDArray[np.float64]
    grid_after: NDArray[np.float64]
    grid_points: int

    def to_dict(self) -> dict[str, Any]:
        def stats(e: NDArray[np.float64]) -> dict[str, float]:
            return {"mean_mm": float(e.mean() * 1e3), "rms_mm": float(np.sqrt(np.mean(e**2)) * 1e3),
                    "max_mm": float(e.max() * 1e3)}

        return {
            "cube": {"centre_m": self.cube.centre.tolist(), "edge_m": self.cube.edge,
                     "positions_m": self.cube.positions().tolist()},
            "iso9283_before": self.before.to_dict(), "iso9283_after": self.after.to_dict(),
            "grid_points": self.grid_points,
            "grid_before": stats(self.grid_before), "grid_after": stats(self.grid_after),
        }


def pose_accuracy(profile: Profile, controller_zero: NDArray[np.float64], truth: CellTruth, qs: NDArray[np.float64],
                  cycles: int = 30, rng: np.random.Generator | None = None,
                  joint_noise: float = JOINT_NOISE) -> PoseAccuracy:
    """AP_p and AD_p of commanded poses visited `cycles` times (seed 3.2, eq. 3.1-3.2).

    Parameters
    ----------
    profile : Profile
    controller_zero : ndarray, shape (6,)
        Zero references the controller uses, counts.
    truth : CellTruth
    qs : ndarray, shape (n_poses, 6)
        Commanded joints of P1..Pn (nominal kinematics), rad.
    cycles : int
        Visits of each pose (ISO 9283: 30).
    rng : numpy.random.Generator, optional
    joint_noise : float
        Repeatability noise on each joint per visit, rad.

    Returns
    -------
    PoseAccuracy
    """
    rng = np.random.default_rng(0) if rng is None else rng
    counts = np.rint(counts_from_joints(qs, controller_zero, profile.gain, profile.coupling))
    commanded = flange2base_transforms(profile.dh, qs)[:, :3, 3]
    true_q = truth.joints(profile, counts)
    visits = true_q[None, :, :] + rng.normal(0.0, joint_noise, (cycles,) + true_q.shape)
    attained = flange2base_transforms(profile.dh, visits.reshape(-1, 6))[:, :3, 3].reshape(cycles, len(qs), 3)
    barycentre = attained.mean(axis=0)
    ap_xyz = barycentre - commanded
    ad = {}
    for i, k in combinations(range(len(qs)), 2):
        d_c = np.linalg.norm(commanded[i] - commanded[k])
        d_mean = np.linalg.norm(attained[:, i] - attained[:, k], axis=1).mean()
        ad[f"P{i + 1}-P{k + 1}"] = float(abs(d_mean - d_c))
    return PoseAccuracy(np.linalg.norm(ap_xyz, axis=1), ap_xyz, ad)


def accuracy_test(result: CalibrationResult, truth: CellTruth, cube: IsoCube | None = None, grid: int = 3,
                  cycles: int = 30, rng: np.random.Generator | None = None) -> AccuracyTest:
    """ISO 9283 test cube and flange error grid, before and after a calibration.

    Parameters
    ----------
    result : CalibrationResult
        Its samples' poses define the calibrated volume and seed the
        inverse kinematics.
    truth : CellTruth
    cube : IsoCube, optional
        Default `cube_in_volume` of the samples.
    grid : int
        Grid points per axis of the cube's volume.
    cycles : int
    rng : numpy.random.Generator, optional

    Returns
    -------
    AccuracyTest
    """
    profile = result.profile
    rng = np.random.default_rng(0) if rng is None else rng
    seeds = joints_from_samples(result.samples, profile)[result.used]
    cube = cube_in_volume(profile, seeds) if cube is None else cube
    qs, reached = joints_for_positions(profile, cube.positions(), cube.direction, seeds)
    if not reached.all():
        missing = ", ".join(f"P{i + 1}" for i in np.flatnonzero(~reached))
        raise InputError(f"ISO 9283 test cube: {missing} cannot be reached with the flange along "
                         f"{np.round(cube.direction, 3).tolist()}; choose a smaller cube")
    after_zero = result.encoder_zero_counts.astype(float)
    before = pose_accuracy(profile, profile.zero, truth, qs, cycles, rng)
    after = pose_accuracy(profile, after_zero, truth, qs, cycles, rng)
    steps = (np.arange(grid) / max(grid - 1, 1) - 0.5) * cube.edge
    points = cube.centre + np.stack(np.meshgrid(steps, steps, steps, indexing="ij"), axis=-1).reshape(-1, 3)
    grid_qs, _ = joints_for_positions(profile, points, cube.direction, seeds)
    return AccuracyTest(
        cube, before, after,
        np.linalg.norm(flange_errors(profile, profile.zero, truth, grid_qs), axis=1),
        np.linalg.norm(flange_errors(profile, after_zero, truth, grid_qs), axis=1),
        len(grid_qs),
    )
