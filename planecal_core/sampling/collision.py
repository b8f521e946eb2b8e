"""The collision check of a sampling path (seed 9.3).

Along the whole joint-space path, not only at its end: the sensor head and
the flange adapter (boxes in the flange frame, ``[sensor] head_box`` and
``adapter_box``) against each plate (a slab of ``plate_thickness`` behind its
surface) and its table (``[collision] table_box``, base frame), and the arm's
joints and the tool boxes against the floor (``floor_z``). Every box grows
by ``margin``. Oriented boxes are tested with the separating-axis theorem.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from ..kinematics import link2base_transforms

if TYPE_CHECKING:
    from ..profile import Profile

#: Largest joint change between two checked poses of a path, rad.
PATH_RESOLUTION = 0.004


@dataclass(frozen=True)
class Box:
    """An oriented box.

    Attributes
    ----------
    centre : ndarray, shape (3,)
    axes : ndarray, shape (3, 3)
        Columns are the box's unit axes.
    half : ndarray, shape (3,)
        Half extents along the axes.
    name : str
    """

    centre: NDArray[np.float64]
    axes: NDArray[np.float64]
    half: NDArray[np.float64]
    name: str


def boxes_overlap(ca: NDArray[np.float64], Ra: NDArray[np.float64], ha: NDArray[np.float64], cb: NDArray[np.float64],
                  Rb: NDArray[np.float64], hb: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Whether oriented boxes overlap, for a batch of poses of box A.

    Parameters
    ----------
    ca : ndarray, shape (n, 3)
    Ra : ndarray, shape (n, 3, 3)
    ha : ndarray, shape (3,)
    cb : ndarray, shape (3,)
    Rb : ndarray, shape (3, 3)
    hb : ndarray, shape (3,)

    Returns
    -------
    ndarray, shape (n,), bool
    """
    C = np.einsum("nji,jk->nik", Ra, Rb)
    t = np.einsum("nji,nj->ni", Ra, cb - ca)
    absC = np.abs(C) + 1e-12
    separated = np.any(np.abs(t) > ha + absC @ hb, axis=1)
    tb = np.einsum("ni,nij->nj", t, C)
    separated |= np.any(np.abs(tb) > np.einsum("i,nij->nj", ha, absC) + hb, axis=1)
    for i in range(3):
        i1, i2 = (i + 1) % 3, (i + 2) % 3
        for j in range(3):
            j1, j2 = (j + 1) % 3, (j + 2) % 3
            ra = ha[i1] * absC[:, i2, j] + ha[i2] * absC[:, i1, j]
            rb = hb[j1] * absC[:, i, j2] + hb[j2] * absC[:, i, j1]
            separated |= np.abs(t[:, i2] * C[:, i1, j] - t[:, i1] * C[:, i2, j]) > ra + rb
    return ~separated


class CollisionModel:
    """The tool, the obstacles and the floor of one cell.

    Parameters
    ----------
    profile : Profile
    """

    def __init__(self, profile: Profile) -> None:
        settings = profile.collision
        self.enabled = settings.enabled
        self.dh = profile.dh
        self.margin = settings.margin
        self.floor_z = settings.floor_z
        self.tools: list[tuple[NDArray[np.float64], NDArray[np.float64], str]] = []
        for box, name in ((profile.sensor.head_box, "sensor head"), (profile.sensor.adapter_box, "flange adapter")):
            if box is not None:
                lo, hi = np.sort(box, axis=0)
                self.tools.append(((lo + hi) / 2, (hi - lo) / 2 + self.margin, name))
        self.obstacles: list[Box] = []
        thickness = settings.plate_thickness
        for k, plate in enumerate(profile.planes):
            if plate.size is None:
                continue
            x_axis, y_axis = plate.frame()
            axes = np.column_stack([x_axis, y_axis, plate.normal])
            # The slab lies behind the surface the sensor measures.
            centre = plate.centre - plate.normal * thickness / 2
            half = np.array([plate.size[0] / 2, plate.size[1] / 2, thickness / 2])
            self.obstacles.append(Box(centre, axes, half, f"plate {k + 1}"))
        if settings.table_box is not None:
            lo, hi = np.sort(settings.table_box, axis=0)
            self.obstacles.append(Box((lo + hi) / 2, np.eye(3), (hi - lo) / 2, "table"))

    def collisions(self, qs: NDArray[np.float64]) -> list[str]:
        """What hits what at each pose.

        Parameters
        ----------
        qs : ndarray, shape (n_poses, 6)

        Returns
        -------
        list of str
            One description per colliding pose, in pose order ("" when free);
            its length is n_poses.
        """
        qs = np.atleast_2d(qs)
        hits = [""] * len(qs)
        if not self.enabled:
            return hits
        frames = link2base_transforms(self.dh, qs)
        R, p = frames[:, -1, :3, :3], frames[:, -1, :3, 3]
        low = self.floor_z + self.margin
        # Frame 1 sits on the base; the later joints and the flange can reach the floor.
        joint_z = frames[:, 2:, 2, 3]
        for n in np.flatnonzero(np.any(joint_z < low, axis=1)):
            hits[n] = f"arm joint {int(np.argmin(joint_z[n])) + 2} vs floor"
        for centre, half, name in self.tools:
            centres = R @ centre + p
            corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half
            corner_z = centres[:, 2, None] + np.einsum("nj,cj->nc", R[:, 2, :], corners)
            for n in np.flatnonzero(np.min(corner_z, axis=1) < self.floor_z):
                hits[n] = hits[n] or f"{name} vs floor"
            for box in self.obstacles:
                for n in np.flatnonzero(boxes_overlap(centres, R, half, box.centre, box.axes, box.half)):
                    hits[n] = hits[n] or f"{name} vs {box.name}"
        return hits

    def path_collision(self, q_from: NDArray[np.float64], q_to: NDArray[np.float64],
                       resolution: float = PATH_RESOLUTION) -> str | None:
        """The first collision on the joint-space path, or None.

        The step generator's path is linear in counts and hence in joint
        angles, so it is checked at poses no more than `resolution` apart.

        Parameters
        ----------
        q_from, q_to : ndarray, shape (6,)

        Returns
        -------
        str or None
            e.g. ``"sensor head vs table at 40% of the path"``.
        """
        n = max(2, int(np.ceil(np.max(np.abs(q_to - q_from)) / resolution)) + 1)
        s = np.linspace(0.0, 1.0, n)
        hits = self.collisions(q_from + s[:, None] * (q_to - q_from))
        for fraction, hit in zip(s, hits):
            if hit:
                return f"{hit} at {fraction:.0%} of the path"
        return None
