"""The calibration plane as a normalized plane vector (seed 6.1.2, eq. 6.11), and the plate.

A plane is ``n~ . p = 1`` for every point p on it, with ``n~ = n / (n . p0)``.
A plane through the origin of its frame has no such vector. A beam from
``o`` along ``z`` meets it at the distance ``d = (1 - n~ . o) / (n~ . z)``
(seed eq. 6.14, `distances_to_plane`).

`Plate` is the one plate type of the code base: the profile's plates, the
simulated cell's true ones and the truth files' all are plates, with a
frame in the plane and, when known, an extent. It knows no file format:
the documents' plate tables are read and checked by
`planecal_core.profile.PlateTable`, which becomes a plate.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import ModelError

#: Closest approach to the base origin that a plane may have, m.
MIN_PLANE_DISTANCE = 1e-3


def n_tilde_from_point_normal(point: ArrayLike, normal: ArrayLike) -> NDArray[np.float64]:
    """Normalized plane vector from a point and a normal (seed 6.4.2).

    ``n~ = n / (p . n)`` with a unit normal n.

    Parameters
    ----------
    point : array-like, shape (3,)
        A point on the plane, m.
    normal : array-like, shape (3,)
        Any non-zero normal.

    Returns
    -------
    ndarray, shape (3,)
        1/m.

    Raises
    ------
    ModelError
        If the plane passes within `MIN_PLANE_DISTANCE` of the origin.
    """
    point = np.asarray(point, dtype=float)
    n = np.asarray(normal, dtype=float)
    n = n / np.linalg.norm(n)
    distance = float(np.dot(point, n))
    if abs(distance) < MIN_PLANE_DISTANCE:
        raise ModelError(
            f"plane through point {list(np.round(point, 4))} passes {abs(distance) * 1e3:.3g} mm "
            "from the base origin: the normalized plane vector cannot describe it "
            "(move the plate or its frame away from the origin)"
        )
    return n / distance


def point_normal_from_n_tilde(n_tilde: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Closest point to the origin and unit normal (seed appendix D).

    ``p = n~ / |n~|^2``, ``n = n~ / |n~|``; the normal points from the origin
    towards the plane.

    Parameters
    ----------
    n_tilde : array-like, shape (3,)

    Returns
    -------
    point : ndarray, shape (3,)
    normal : ndarray, shape (3,)
    """
    n_tilde = np.asarray(n_tilde, dtype=float)
    norm = np.linalg.norm(n_tilde)
    return n_tilde / norm**2, n_tilde / norm


def project_onto_plane(points: ArrayLike, n_tilde: NDArray[np.float64]) -> NDArray[np.float64]:
    """Orthogonal projection of points onto the plane ``n~ . p = 1``.

    Parameters
    ----------
    points : ndarray, shape (..., 3)
    n_tilde : ndarray, shape (3,)

    Returns
    -------
    ndarray, shape (..., 3)
    """
    points = np.asarray(points, dtype=float)
    excess = 1.0 - points @ n_tilde
    return points + excess[..., None] * n_tilde / np.dot(n_tilde, n_tilde)


def transform_n_tilde(n_tilde: ArrayLike, b2a: NDArray[np.float64]) -> NDArray[np.float64]:
    """Express a plane given in frame b in frame a (seed appendix D).

    Parameters
    ----------
    n_tilde : array-like, shape (3,)
        The plane in frame b.
    b2a : ndarray, shape (4, 4)
        Frame b in frame a.

    Returns
    -------
    ndarray, shape (3,)
        The plane in frame a.
    """
    point, normal = point_normal_from_n_tilde(n_tilde)
    point_a = b2a[:3, :3] @ point + b2a[:3, 3]
    return n_tilde_from_point_normal(point_a, b2a[:3, :3] @ normal)


def distances_to_plane(n_tildes: NDArray[np.float64], origins: NDArray[np.float64],
                       directions: NDArray[np.float64]) -> NDArray[np.float64]:
    """Distance along each beam to its plane, ``d = (1 - n~ . o) / (n~ . z)`` (seed eq. 6.14).

    Negative behind the beam's origin; inf or nan for a beam parallel to
    its plane.

    Parameters
    ----------
    n_tildes : ndarray, shape (n, 3)
        The plane of each beam, 1/m.
    origins : ndarray, shape (n, 3)
        Beam origins, m.
    directions : ndarray, shape (n, 3)
        Unit beam directions.

    Returns
    -------
    ndarray, shape (n,)
        m.
    """
    numer = 1.0 - np.einsum("ij,ij->i", n_tildes, origins)
    denom = np.einsum("ij,ij->i", n_tildes, directions)
    with np.errstate(divide="ignore", invalid="ignore"):
        return numer / denom


@dataclass(frozen=True)
class Plate:
    """A plate (or an unbounded plane) in the world frame (the robot's base frame unless ``[robot] base`` moves it).

    Its length runs along `x_axis` from `point`, its width along
    ``normal x x_axis``. The fields are also the keys of a profile's
    ``[[plane]]`` table and of a truth file's plane
    (`planecal_core.profile.PlateTable`); arrays are stored as read-only
    float copies.

    Attributes
    ----------
    normal : ndarray, shape (3,)
        Unit normal, on the side the sensor measures from (a document may
        hold any non-zero normal: it is normalized on reading).
    point : ndarray, shape (3,)
        The plate's corner when `size` is given, else any point of the plane, m.
    name : str
    x_axis : ndarray, shape (3,) or None
        Direction of the plate's length, in the plane (as the document gives
        it: `frame` gives the unit axes); None when unknown.
    size : ndarray, shape (2,) or None
        (length, width), m; None for an unbounded plane.
    """

    normal: NDArray[np.float64]
    point: NDArray[np.float64]
    name: str = ""
    x_axis: NDArray[np.float64] | None = None
    size: NDArray[np.float64] | None = None

    def __post_init__(self) -> None:
        # Read-only copies: a plate can be shared without being changed behind its back.
        for name in ("normal", "point", "x_axis", "size"):
            value = getattr(self, name)
            if value is not None:
                array = np.array(value, dtype=float)
                array.flags.writeable = False
                object.__setattr__(self, name, array)

    @property
    def n_tilde(self) -> NDArray[np.float64]:
        """Normalized plane vector, shape (3,), 1/m (seed eq. 6.11).

        Raises
        ------
        ModelError
            If the plane passes within `MIN_PLANE_DISTANCE` of the base origin.
        """
        return n_tilde_from_point_normal(self.point, self.normal)

    def frame(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Unit axes of the plate's length and width, shapes (3,), (3,).

        Without an `x_axis` the length runs along ``y x normal`` (or
        ``x x normal`` on a plane normal to y), so every plate has a frame.
        """
        normal = self.normal / np.linalg.norm(self.normal)
        x = self.x_axis if self.x_axis is not None else np.cross([0.0, 1.0, 0.0], normal)
        if np.linalg.norm(x) < 1e-9:
            x = np.cross([1.0, 0.0, 0.0], normal)
        x = x - np.dot(x, normal) * normal
        x = x / np.linalg.norm(x)
        return x, np.cross(normal, x)

    @property
    def y_axis(self) -> NDArray[np.float64] | None:
        """Unit direction of the width, shape (3,); None without an `x_axis`."""
        return None if self.x_axis is None else self.frame()[1]

    def at(self, uv: ArrayLike) -> NDArray[np.float64]:
        """Points of the plane at plate coordinates (along the length, along the width).

        Parameters
        ----------
        uv : array-like, shape (..., 2)
            m from `point`.

        Returns
        -------
        ndarray, shape (..., 3)
        """
        uv = np.asarray(uv, dtype=float)
        x, y = self.frame()
        return self.point + uv[..., 0, None] * x + uv[..., 1, None] * y

    def coordinates(self, points: ArrayLike) -> NDArray[np.float64]:
        """Plate coordinates of points (projected onto the plane).

        Parameters
        ----------
        points : array-like, shape (n, 3)

        Returns
        -------
        ndarray, shape (n, 2)
            Along the length and the width from `point`, m.
        """
        x, y = self.frame()
        offsets = np.asarray(points, dtype=float) - self.point
        return np.stack([offsets @ x, offsets @ y], axis=-1)

    def contains(self, points: ArrayLike) -> NDArray[np.bool_]:
        """Whether points lie within the plate's extent (always, for an unbounded plane).

        Parameters
        ----------
        points : array-like, shape (n, 3)
            Points on the plane.

        Returns
        -------
        ndarray, shape (n,), bool
        """
        points = np.atleast_2d(points)
        if self.size is None:
            return np.ones(len(points), dtype=bool)
        uv = self.coordinates(points)
        return np.all((uv >= 0) & (uv <= self.size), axis=1)

    @property
    def centre(self) -> NDArray[np.float64]:
        """The plate's centre, shape (3,), m; `point` for an unbounded plane."""
        return self.point if self.size is None else self.at(self.size / 2)

    def on_plane(self, n_tilde: NDArray[np.float64]) -> Plate:
        """The plate moved onto the plane `n_tilde` (a calibrated one).

        Its point is projected onto the plane and its x axis turned into it;
        the normal stays on the side the sensor measures from.

        Parameters
        ----------
        n_tilde : ndarray, shape (3,)
            1/m.

        Returns
        -------
        Plate
        """
        normal = n_tilde / np.linalg.norm(n_tilde)
        # n~ fixes the plane but not its side: n~ / |n~| points away from the
        # base origin, which for a wall facing the robot is the plate's back.
        if np.dot(normal, self.normal) < 0:
            normal = -normal
        x_axis = self.x_axis
        if x_axis is not None:
            x_axis = x_axis - np.dot(x_axis, normal) * normal
        return replace(self, normal=normal, point=project_onto_plane(self.point, n_tilde), x_axis=x_axis)

    def transformed(self, b2a: NDArray[np.float64]) -> Plate:
        """The plate given in frame b, in frame a.

        Parameters
        ----------
        b2a : ndarray, shape (4, 4)
            Frame b in frame a.

        Returns
        -------
        Plate
        """
        R = b2a[:3, :3]
        x_axis = None if self.x_axis is None else R @ self.x_axis
        return replace(self, normal=R @ self.normal, point=R @ self.point + b2a[:3, 3], x_axis=x_axis)

    def problems(self) -> list[tuple[str, str]]:
        """What makes the plate unusable for the model, as (key, message) pairs ("" for the whole plate)."""
        out = []
        try:
            _ = self.n_tilde  # raises for a plate the model cannot use
        except ModelError as exc:
            out.append(("", str(exc)))
        if self.x_axis is not None and abs(np.dot(self.x_axis, self.normal)) > 0.99 * np.linalg.norm(self.x_axis):
            out.append(("x_axis", "expected a direction along the plate, got one along its normal"))
        return out
