"""Random sensor poses in front of a plate (seed 7.1.2, "random sensor pose").

A pose is a laser point on the plate, a beam direction within a cone about
the plate's normal, and a distance in the sensor's range (or a fixed one);
the beam origin is the point moved back along the beam by that distance.
Inverse kinematics (`planecal_core.ik`) finds the joints, seeded from the
previous pose, within the joint limits.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from ..ik import joints_for_beam
from ..sensor import beam_from_phi

if TYPE_CHECKING:
    from ..profile import Profile

#: The patch of an unbounded plane (a plate without a size) that poses aim at, from its point, m.
UNBOUNDED_PATCH = np.array([0.2, 0.2])


@dataclass(frozen=True)
class BeamTarget:
    """Where the beam should be.

    Attributes
    ----------
    point : ndarray, shape (3,)
        Laser point on the plate, base frame, m.
    direction : ndarray, shape (3,)
        Unit beam direction, base frame.
    distance : float
        From the beam origin to the point, m.
    plane : int
        0-based plane index.
    """

    point: NDArray[np.float64]
    direction: NDArray[np.float64]
    distance: float
    plane: int

    @property
    def origin(self) -> NDArray[np.float64]:
        """Where the beam starts, shape (3,), base frame, m."""
        return self.point - self.distance * self.direction


class PoseGenerator:
    """Draws random beam targets and solves them for joints.

    Parameters
    ----------
    profile : Profile
    rng : numpy.random.Generator
    cone_deg : float
        Half-angle of the cone of beam directions about the normal; 0 keeps
        the beam perpendicular.
    fixed_distance_mm : float
        0 for random distances in the sensor's range less the margin.
    """

    def __init__(self, profile: Profile, rng: np.random.Generator, cone_deg: float = 30.0,
                 fixed_distance_mm: float = 0.0) -> None:
        settings = profile.sampling
        self.profile = profile
        self.rng = rng
        self.cone = np.radians(cone_deg)
        self.fixed = fixed_distance_mm * 1e-3
        margin = settings.distance_margin_mm * 1e-3
        lo, hi = profile.sensor_range
        self.distance_range = (lo + margin, hi - margin) if hi - lo > 2 * margin else (lo, hi)
        self.edge = settings.edge_margin_mm * 1e-3
        self.beam = beam_from_phi(profile.sensor_phi)

    def _extent(self, k: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Plate `k`'s size and the margin kept from its edges, shapes (2,), (2,), m."""
        plate = self.profile.planes[k]
        size = plate.size if plate.size is not None else UNBOUNDED_PATCH
        edge = np.minimum(self.edge, size / 4)
        return size, edge

    def centre_target(self, k: int) -> BeamTarget:
        """Perpendicular to plate `k`'s centre at mid-range."""
        plate = self.profile.planes[k]
        size, _ = self._extent(k)
        distance = self.fixed or float(np.mean(self.profile.sensor_range))
        return BeamTarget(plate.at(size / 2), -plate.normal, distance, k)

    def random_target(self, k: int) -> BeamTarget:
        """A random laser point, direction and distance on plate `k`."""
        plate = self.profile.planes[k]
        x_axis, y_axis = plate.frame()
        size, edge = self._extent(k)
        point = plate.at(self.rng.uniform(edge, size - edge))
        # Uniform over the cone's solid angle.
        tilt = np.arccos(1.0 - self.rng.uniform() * (1.0 - np.cos(self.cone)))
        azimuth = self.rng.uniform(0.0, 2.0 * np.pi)
        side = np.cos(azimuth) * x_axis + np.sin(azimuth) * y_axis
        direction = -(np.cos(tilt) * plate.normal + np.sin(tilt) * side)
        distance = self.fixed or self.rng.uniform(*self.distance_range)
        return BeamTarget(point, direction, float(distance), k)

    def solve(self, target: BeamTarget, q_seed: NDArray[np.float64]) -> NDArray[np.float64] | None:
        """Joints putting the beam on `target`, or None.

        Parameters
        ----------
        target : BeamTarget
        q_seed : ndarray, shape (6,)

        Returns
        -------
        ndarray, shape (6,) or None
        """
        p = self.profile
        return joints_for_beam(p.dh, p.sensor_origin, self.beam, target.origin, target.direction, q_seed,
                               p.joint_limits)

    def view_pose(self, k: int, seeds: Sequence[NDArray[np.float64]], attempts: int = 40) -> NDArray[np.float64] | None:
        """Joints looking straight at plate `k`'s centre, from the first seed that works.

        Parameters
        ----------
        k : int
        seeds : list of ndarray, shape (6,)
            Tried in order, then perturbed at random.

        Returns
        -------
        ndarray, shape (6,) or None
        """
        target = self.centre_target(k)
        for seed in seeds:
            q = self.solve(target, seed)
            if q is not None:
                return q
        base = seeds[0] if seeds else np.zeros(6)
        for _ in range(attempts):
            q = self.solve(target, base + self.rng.normal(0.0, 0.5, 6))
            if q is not None:
                return q
        return None
