"""The total system model: encoder counts to a predicted laser distance.

``d = (1 - n~ . o) / (n~ . z)`` (seed eq. 6.14), with the beam origin ``o``
and direction ``z`` carried from the flange frame to the base frame by the
forward kinematics of the encoder model (eq. 6.12, 6.15, 6.16).

The identified parameters form one vector (seed 6.2 and 6.3)::

    x = [delta_j for the calibrated joints j,   # actuator angle offsets, rad
         o_x, o_y, o_z,                          # sensor origin, m, flange frame
         phi_y, phi_z,                           # beam angles, rad
         n~_1 (3), n~_2 (3), ...]                # one plane vector per plane, 1/m

``delta`` is the joint offset scaled to radians (seed 6.3): the corrected
encoder model is ``q = C @ ((counts - zero) / gain + delta)``, so the new
zero reference is ``zero - gain * delta``.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from enum import Enum
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .encoder import actuators_from_joints, joints_from_counts
from .kinematics import flange2base_transforms, link_frames
from .measurement import MeasurementKind
from .sensor import beam_derivative_from_phi, beam_from_phi

if TYPE_CHECKING:
    from .profile import Profile
    from .samples import SampleSet


class ParameterKind(Enum):
    """What a parameter of the model is, and how it is shown.

    Each member carries a short `key` (for JSON), the `unit` it is shown in
    and the `display_scale` from SI to that unit. A new kind of parameter is
    one member here and its block in `ParameterLayout.parameters`: reports,
    identifiability and correlations read everything from the descriptors.
    """

    JOINT_OFFSET = ("joint_offset", "mrad", 1e3)
    SENSOR_ORIGIN = ("sensor_origin", "mm", 1e3)
    SENSOR_ANGLE = ("sensor_angle", "mrad", 1e3)
    PROBE_TIP = ("probe_tip", "mm", 1e3)
    PLANE = ("plane", "1/m", 1.0)

    def __init__(self, key: str, unit: str, display_scale: float) -> None:
        self.key = key
        self.unit = unit
        self.display_scale = display_scale


@dataclass(frozen=True)
class Parameter:
    """One entry of the parameter vector.

    Attributes
    ----------
    index : int
        Position in the parameter vector.
    name : str
        E.g. ``joint2``, ``sensor.o_x``, ``plane1.n_y``.
    kind : ParameterKind
    unit : str
        Unit it is shown in (the vector itself holds SI units and radians).
    display_scale : float
        Factor from the vector's value to `unit`.
    joint : int or None
        1-based joint the parameter belongs to.
    plane : int or None
        0-based plane the parameter belongs to.
    """

    index: int
    name: str
    kind: ParameterKind
    unit: str
    display_scale: float
    joint: int | None = None
    plane: int | None = None


@dataclass(frozen=True)
class ParameterLayout:
    """Where each quantity sits in the parameter vector.

    Attributes
    ----------
    joints : tuple of int
        1-based joints whose offsets are identified.
    n_planes : int
    kind : MeasurementKind
        The sensor's: its parameters follow the joints' (a laser's origin and
        angles, a probe's tip).
    """

    joints: tuple[int, ...]
    n_planes: int
    kind: MeasurementKind = MeasurementKind.LASER

    @property
    def n_joints(self) -> int:
        return len(self.joints)

    @property
    def size(self) -> int:
        return self.n_joints + self.kind.n_sensor + 3 * self.n_planes

    @property
    def sensor(self) -> slice:
        """The sensor's parameters (`MeasurementKind.fields`)."""
        return slice(self.n_joints, self.n_joints + self.kind.n_sensor)

    @property
    def origin(self) -> slice:
        """The beam origin, or the probe's tip: the sensor's first three parameters."""
        return slice(self.n_joints, self.n_joints + 3)

    @property
    def phi(self) -> slice:
        """The beam angles; empty for a probe."""
        return slice(self.n_joints + 3, self.n_joints + self.kind.n_sensor)

    def plane(self, k: int) -> slice:
        """Slice of the 0-based plane `k`'s vector."""
        start = self.n_joints + self.kind.n_sensor + 3 * k
        return slice(start, start + 3)

    @cached_property
    def parameters(self) -> tuple[Parameter, ...]:
        """The descriptor of every parameter, in vector order, shape (size,)."""
        blocks: list[tuple[ParameterKind, str, int | None, int | None]] = [
            (ParameterKind.JOINT_OFFSET, f"joint{j}", j, None) for j in self.joints
        ]
        blocks += _SENSOR_BLOCKS[self.kind]
        blocks += [(ParameterKind.PLANE, f"plane{k + 1}.n_{axis}", None, k)
                   for k in range(self.n_planes) for axis in "xyz"]
        return tuple(Parameter(i, name, kind, kind.unit, kind.display_scale, joint, plane)
                     for i, (kind, name, joint, plane) in enumerate(blocks))

    @property
    def names(self) -> tuple[str, ...]:
        """Parameter names, e.g. ``joint2``, ``sensor.o_x``, ``plane1.n_y``."""
        return tuple(p.name for p in self.parameters)

    def of_kind(self, kind: ParameterKind) -> tuple[Parameter, ...]:
        """The parameters of one kind, in vector order."""
        return tuple(p for p in self.parameters if p.kind is kind)

    def mask(self, kind: ParameterKind) -> NDArray[np.bool_]:
        """True at the parameters of one kind, shape (size,)."""
        return np.array([p.kind is kind for p in self.parameters])

    def pack(self, offsets: ArrayLike, origin: ArrayLike, phi: ArrayLike, n_tildes: ArrayLike) -> NDArray[np.float64]:
        """Parameter vector from its parts.

        Parameters
        ----------
        offsets : ndarray, shape (6,)
            Actuator angle offsets of all six joints, rad.
        origin : ndarray, shape (3,)
            The beam origin, or the probe's tip.
        phi : ndarray, shape (2,), or (0,) for a probe
        n_tildes : ndarray, shape (n_planes, 3)

        Returns
        -------
        ndarray, shape (size,)
        """
        joint_index = [j - 1 for j in self.joints]
        return np.concatenate([np.asarray(offsets)[joint_index], origin, phi, np.ravel(n_tildes)])

    def offsets(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """Actuator offsets of all six joints, shape (6,), zero where not identified.

        Parameters
        ----------
        x : ndarray, shape (size,)
        """
        out = np.zeros(6)
        out[[j - 1 for j in self.joints]] = x[: self.n_joints]
        return out

    def n_tildes(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """Plane vectors, shape (n_planes, 3), of the parameter vector `x` (size,)."""
        return x[self.n_joints + self.kind.n_sensor :].reshape(self.n_planes, 3)


def _sensor_block(kind: ParameterKind, name: str) -> tuple[ParameterKind, str, int | None, int | None]:
    return kind, name, None, None


#: The sensor's parameter descriptors of each kind: (kind, name, joint, plane).
_Block = tuple[ParameterKind, str, int | None, int | None]
_SENSOR_BLOCKS: dict[MeasurementKind, list[_Block]] = {
    MeasurementKind.LASER: [_sensor_block(ParameterKind.SENSOR_ORIGIN, f"sensor.o_{axis}") for axis in "xyz"]
    + [_sensor_block(ParameterKind.SENSOR_ANGLE, f"sensor.phi_{axis}") for axis in "yz"],
    MeasurementKind.PROBE: [_sensor_block(ParameterKind.PROBE_TIP, f"probe.tip_{axis}") for axis in "xyz"],
}


def actuators_from_counts(
    counts: ArrayLike, zero: NDArray[np.float64], gain: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Nominal actuator angles ``(counts - zero) / gain`` (seed eq. 6.2).

    Parameters
    ----------
    counts : ndarray, shape (n_samples, 6)
    zero, gain : ndarray, shape (6,)

    Returns
    -------
    ndarray, shape (n_samples, 6)
        rad.
    """
    return (np.asarray(counts, dtype=float) - zero) / gain


def actuators_from_samples(samples: SampleSet, profile: Profile) -> NDArray[np.float64]:
    """Nominal actuator angles of samples, whatever their joint unit: the model's input.

    Counts go through the profile's encoder model (`actuators_from_counts`,
    seed eq. 6.2); joint angles, as a controller reports them after its
    coupling, through the inverse coupling (`actuators_from_joints`).

    Parameters
    ----------
    samples : SampleSet
    profile : Profile

    Returns
    -------
    ndarray, shape (n_samples, 6)
        rad.
    """
    if samples.joint_unit.is_angle:
        return actuators_from_joints(samples.joints, profile.coupling).reshape(-1, 6)
    return actuators_from_counts(samples.joints, profile.zero, profile.gain)


def joints_from_samples(samples: SampleSet, profile: Profile) -> NDArray[np.float64]:
    """Nominal joint angles of samples, whatever their joint unit, shape (n_samples, 6), rad.

    Counts go through the profile's encoder model (`joints_from_counts`);
    joint angles are taken as they are.
    """
    if samples.joint_unit.is_angle:
        return np.asarray(samples.joints, dtype=float)
    return joints_from_counts(samples.joints, profile.zero, profile.gain, profile.coupling)


def beams_from_joints(
    dh: NDArray[np.float64], qs: NDArray[np.float64], sensor_origin: NDArray[np.float64], beam: NDArray[np.float64],
    base: NDArray[np.float64] | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Beam origins and directions in the base frame, or the world with `base` (seed eq. 6.15, 6.16).

    Parameters
    ----------
    dh : ndarray, shape (6, 4)
    qs : ndarray, shape (n_samples, 6)
        Joint angles, rad.
    sensor_origin : ndarray, shape (3,)
        Beam origin in the flange frame, m.
    beam : ndarray, shape (3,)
        Unit beam direction in the flange frame (`beam_from_phi`).
    base : ndarray, shape (4, 4), optional
        The robot's base frame in the world (`Profile.base`); None: identity.

    Returns
    -------
    origins : ndarray, shape (n_samples, 3)
        m.
    directions : ndarray, shape (n_samples, 3)
    """
    flange2base = flange2base_transforms(dh, qs, base)
    R = flange2base[:, :3, :3]
    return R @ sensor_origin + flange2base[:, :3, 3], R @ beam


#: Samples evaluated at a time: the model's temporaries (a few kB a sample) stay in the cache and their memory
#: bounded, whatever the number of samples.
CHUNK = 8192


@dataclass(frozen=True, eq=False)
class _Geometry:
    """Frames and beams of a chunk of samples, samples last (`kinematics.link_frames`).

    Attributes
    ----------
    frames : ndarray, shape (7, 4, 3, m)
    origins, beams, n_tildes : ndarray, shape (3, m)
        Beam origins (m), directions and the plane vector of each sample, world frame.
    distances : ndarray, shape (m,)
    """

    frames: NDArray[np.float64]
    origins: NDArray[np.float64]
    beams: NDArray[np.float64]
    n_tildes: NDArray[np.float64]
    distances: NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class BeamState:
    """The model evaluated at one parameter vector: what its Jacobian starts from.

    The predicted distances are kept, and the Jacobian when it was asked
    for (computed in the same pass, while each chunk's frames are at hand);
    the frames and beams, a few hundred bytes a sample, are not, so that
    millions of samples fit in memory. The properties below compute them for
    every sample at once: for small sets (tests, single poses).

    Attributes
    ----------
    model : SystemModel
    x : ndarray, shape (size,)
    actuators : ndarray, shape (n_samples, 6)
    planes : ndarray, shape (n_samples,), int
    distances : ndarray, shape (n_samples,)
        Predicted distances, m (eq. 6.14).
    jacobian : ndarray, shape (n_samples, size), or None
        `SystemModel.jacobian` at `x`, if computed with the distances.
    """

    model: SystemModel
    x: NDArray[np.float64]
    actuators: NDArray[np.float64]
    planes: NDArray[np.intp]
    distances: NDArray[np.float64]
    jacobian: NDArray[np.float64] | None = None

    @cached_property
    def _geometry(self) -> _Geometry:
        return self.model._geometry(self.x, self.actuators, self.planes)

    @property
    def frames(self) -> NDArray[np.float64]:
        """Link frames in the world frame, shape (n_samples, 7, 4, 4)."""
        columns = self._geometry.frames
        frames = np.zeros((columns.shape[-1], columns.shape[0], 4, 4))
        frames[:, :, :3, :] = columns.transpose(3, 0, 2, 1)
        frames[:, :, 3, 3] = 1.0
        return frames

    @property
    def origins(self) -> NDArray[np.float64]:
        """Beam origins in the world frame, shape (n_samples, 3), m."""
        return self._geometry.origins.T

    @property
    def beams(self) -> NDArray[np.float64]:
        """Beam directions in the world frame, shape (n_samples, 3)."""
        return self._geometry.beams.T

    @property
    def n_tildes(self) -> NDArray[np.float64]:
        """The plane vector each sample measured, shape (n_samples, 3)."""
        return self._geometry.n_tildes.T

    @property
    def denominators(self) -> NDArray[np.float64]:
        """``n~ . z`` per sample, shape (n_samples,)."""
        return np.einsum("ij,ij->i", self.n_tildes, self.beams)


def chunks(n: int, size: int | None = None) -> Iterator[slice]:
    """Slices of at most `size` (default `CHUNK`) of `n` samples, in order."""
    size = CHUNK if size is None else size
    return (slice(start, min(start + size, n)) for start in range(0, n, size))


class SystemModel:
    """Predicted distances and their parameter Jacobian for one cell.

    Every evaluation runs over the samples in chunks of `CHUNK`: its memory
    is that of its result. Plates live in the world frame; the robot's base
    frame sits in it at `base` (``[robot] base``), fixed: every link frame,
    and so every joint axis of the Jacobian, is carried into the world.

    Parameters
    ----------
    dh : ndarray, shape (6, 4)
    coupling : ndarray, shape (6, 6)
    layout : ParameterLayout
    base : ndarray, shape (4, 4), optional
        The base frame in the world; None: identity.
    """

    def __init__(self, dh: NDArray[np.float64], coupling: NDArray[np.float64], layout: ParameterLayout,
                 base: NDArray[np.float64] | None = None) -> None:
        self.dh = dh
        self.coupling = coupling
        self.layout = layout
        self.base = base

    @staticmethod
    def of(dh: NDArray[np.float64], coupling: NDArray[np.float64], layout: ParameterLayout,
           base: NDArray[np.float64] | None = None) -> SystemModel:
        """The model of the layout's measurement kind (`MODELS`): a `SystemModel` for a laser, a `ProbeModel`."""
        return MODELS[layout.kind](dh, coupling, layout, base)

    @classmethod
    def from_profile(cls, profile: Profile, joints: Sequence[int] | None = None) -> SystemModel:
        """The model of a profile and its sensor's kind, identifying `joints` (1-based; default: the profile's)."""
        layout = ParameterLayout(tuple(joints or profile.joints), len(profile.planes), profile.measurement_kind)
        return cls.of(profile.dh, profile.coupling, layout, profile.base)

    def initial_parameters(self, profile: Profile) -> NDArray[np.float64]:
        """Parameter vector of the profile's nominal values, shape (size,)."""
        n_tildes = np.array([p.n_tilde for p in profile.planes])
        sensor = profile.sensor.vector
        return self.layout.pack(np.zeros(6), sensor[:3], sensor[3:], n_tildes)

    def reachable(self, predicted: NDArray[np.float64]) -> NDArray[np.bool_]:
        """Where a prediction describes a measurement, shape (n,): a beam meeting its plate ahead of the sensor."""
        return predicted > 0  # NaN compares False, without a warning

    def _frames(self, x: NDArray[np.float64], actuators: NDArray[np.float64]) -> NDArray[np.float64]:
        """Every link's frame in the world of the plates (`link_frames`), shape (7, 4, 3, m).

        The joint angles are the actuators' with their offsets, through the coupling (seed 6.1.1, 6.4.1).
        """
        qs = (actuators + self.layout.offsets(x)) @ self.coupling.T
        return link_frames(self.dh, qs, self.base)

    def _geometry(self, x: NDArray[np.float64], actuators: NDArray[np.float64],
                  planes: NDArray[np.intp]) -> _Geometry:
        """Frames, beams and distances of some samples (eq. 6.12-6.16); shapes as `_Geometry`'s."""
        lay = self.layout
        frames = self._frames(x, actuators)
        R, position = frames[-1, :3], frames[-1, 3]
        o, z = x[lay.origin], beam_from_phi(x[lay.phi])
        origins = R[0] * o[0] + R[1] * o[1] + R[2] * o[2] + position
        beams = R[0] * z[0] + R[1] * z[1] + R[2] * z[2]
        n_tildes = lay.n_tildes(x)[planes].T
        with np.errstate(divide="ignore", invalid="ignore"):
            distances = (1.0 - np.sum(n_tildes * origins, axis=0)) / np.sum(n_tildes * beams, axis=0)
        return _Geometry(frames, origins, beams, n_tildes, distances)

    def state(self, x: NDArray[np.float64], actuators: NDArray[np.float64], planes: NDArray[np.intp],
              jacobian: bool = True) -> BeamState:
        """Predicted distances (eq. 6.12-6.16) and, by default, their Jacobian, in one pass over the samples.

        A solver linearizes nearly every state it makes: computing the
        Jacobian here, from the frames of each chunk, saves evaluating the
        kinematics again. `distances` computes the distances alone.

        Parameters
        ----------
        x : ndarray, shape (size,)
        actuators : ndarray, shape (n_samples, 6)
            Nominal actuator angles from `actuators_from_counts`.
        planes : ndarray, shape (n_samples,), int
            0-based plane of each sample.
        jacobian : bool
            Compute the Jacobian too (`BeamState.jacobian`).

        Returns
        -------
        BeamState
        """
        distances = np.empty(len(planes))
        J = np.empty((len(planes), self.layout.size)) if jacobian else None
        for chunk in chunks(len(planes)):
            g = self._geometry(x, actuators[chunk], planes[chunk])
            distances[chunk] = g.distances
            if J is not None:
                J[chunk] = self._jacobian_rows(x, g, planes[chunk]).T
        return BeamState(self, x.copy(), actuators, planes, distances, J)

    def distances(self, x: NDArray[np.float64], actuators: NDArray[np.float64],
                  planes: NDArray[np.intp]) -> NDArray[np.float64]:
        """Predicted distances, shape (n_samples,), m (eq. 6.14); arguments as for `state`."""
        return self.state(x, actuators, planes, jacobian=False).distances

    def jacobian(self, x: NDArray[np.float64], state: BeamState, planes: NDArray[np.intp]) -> NDArray[np.float64]:
        """Analytic Jacobian of the predicted distances (seed 6.2.2).

        With ``p = o + d z`` the measured point and ``s = n~ . z``:

        * ``dd/dq_i = -w_i . ((p - a_i) x n~) / s`` for joint axis ``w_i``
          through ``a_i``, and ``dq/d delta = C`` (eq. 6.23);
        * ``dd/do_flange = -R^T n~ / s``;
        * ``dd/dphi = -d (n~ . R dz/dphi) / s``;
        * ``dd/dn~ = -p / s`` for the sample's own plane, 0 for the others.

        Parameters
        ----------
        x : ndarray, shape (size,)
        state : BeamState
            From `state` at the same `x`.
        planes : ndarray, shape (n_samples,), int

        Returns
        -------
        ndarray, shape (n_samples, size)
            The state's own (`BeamState.jacobian`) when it has one: not to be
            modified.
        """
        if state.jacobian is not None and np.array_equal(x, state.x) and np.array_equal(planes, state.planes):
            return state.jacobian
        J = np.empty((len(planes), self.layout.size))
        for chunk in chunks(len(planes)):
            g = self._geometry(x, state.actuators[chunk], planes[chunk])
            J[chunk] = self._jacobian_rows(x, g, planes[chunk]).T
        return J

    def _jacobian_rows(self, x: NDArray[np.float64], g: _Geometry, planes: NDArray[np.intp]) -> NDArray[np.float64]:
        """`jacobian` of some samples from their geometry, transposed: shape (size, m)."""
        lay = self.layout
        m = len(planes)
        with np.errstate(divide="ignore", invalid="ignore"):
            # A beam parallel to its plane gives inf; the solver refuses such a model before it linearizes it.
            inv_s = 1.0 / np.sum(g.n_tildes * g.beams, axis=0)
            d = g.distances
            points = g.origins + d * g.beams
            Jt = np.empty((lay.size, m))
            # w . ((p - a) x n~) = (p - a) . (n~ x w), all six joints at once on (6, m) blocks.
            nx, ny, nz = g.n_tildes
            wx, wy, wz = g.frames[:6, 2].transpose(1, 0, 2)
            lx, ly, lz = (points - g.frames[:6, 3]).transpose(1, 0, 2)
            dd_dq = lx * (ny * wz - nz * wy) + ly * (nz * wx - nx * wz) + lz * (nx * wy - ny * wx)
            dd_dq *= -inv_s
            joint_index = [j - 1 for j in lay.joints]
            Jt[: lay.n_joints] = self.coupling[:, joint_index].T @ dd_dq
            R = g.frames[-1, :3]
            n_flange = np.sum(R * g.n_tildes[None], axis=1)
            Jt[lay.origin] = -n_flange * inv_s
            Jt[lay.phi] = beam_derivative_from_phi(x[lay.phi]).T @ n_flange * (-d * inv_s)
            dd_dn = -points * inv_s
            for k in range(lay.n_planes):
                Jt[lay.plane(k)] = dd_dn if lay.n_planes == 1 else np.where(planes == k, dd_dn, 0.0)
        return Jt


class ProbeModel(SystemModel):
    """The model of a touch probe: the signed distance of its tip to the plate it touches.

    A row says the tip ``t`` (flange frame) was on plate ``n~``: with the tip
    in the world ``p = R t + o_flange`` and ``u = n~ / |n~|``, the model
    predicts ``s = (1 - n~ . p) / |n~|`` (the distance of p from the plane
    ``n~ . p = 1``, positive on the world origin's side), which the row
    measures as 0. The parameter vector holds the tip in place of the laser's
    origin and angles (`ParameterLayout`, `MeasurementKind.PROBE`).
    """

    def reachable(self, predicted: NDArray[np.float64]) -> NDArray[np.bool_]:
        """Every finite prediction: a tip has a distance to any plane."""
        return np.isfinite(predicted)

    def _geometry(self, x: NDArray[np.float64], actuators: NDArray[np.float64],
                  planes: NDArray[np.intp]) -> _Geometry:
        """Frames, tips (as `origins`), the plates' unit normals (as `beams`) and the tips' distances."""
        lay = self.layout
        frames = self._frames(x, actuators)
        R, position = frames[-1, :3], frames[-1, 3]
        t = x[lay.origin]
        tips = R[0] * t[0] + R[1] * t[1] + R[2] * t[2] + position
        n_tildes = lay.n_tildes(x)[planes].T
        inv_norm = 1.0 / np.sqrt(np.sum(n_tildes * n_tildes, axis=0))
        distances = (1.0 - np.sum(n_tildes * tips, axis=0)) * inv_norm
        return _Geometry(frames, tips, n_tildes * inv_norm, n_tildes, distances)

    def _jacobian_rows(self, x: NDArray[np.float64], g: _Geometry, planes: NDArray[np.intp]) -> NDArray[np.float64]:
        """`jacobian` of some samples from their geometry, transposed: shape (size, m).

        With ``u`` the plate's unit normal and ``s`` the distance:

        * ``ds/dq_i = -u . (w_i x (p - a_i)) = -(p - a_i) . (u x w_i)`` for
          joint axis ``w_i`` through ``a_i``, and ``dq/d delta = C``;
        * ``ds/dt = -R^T u``;
        * ``ds/dn~ = -(p + s u) / |n~|`` for the row's own plate, 0 for the others.
        """
        lay = self.layout
        m = len(planes)
        u, tips, s = g.beams, g.origins, g.distances
        Jt = np.empty((lay.size, m))
        ux, uy, uz = u
        wx, wy, wz = g.frames[:6, 2].transpose(1, 0, 2)
        lx, ly, lz = (tips - g.frames[:6, 3]).transpose(1, 0, 2)
        ds_dq = -(lx * (uy * wz - uz * wy) + ly * (uz * wx - ux * wz) + lz * (ux * wy - uy * wx))
        joint_index = [j - 1 for j in lay.joints]
        Jt[: lay.n_joints] = self.coupling[:, joint_index].T @ ds_dq
        R = g.frames[-1, :3]
        Jt[lay.origin] = -np.sum(R * u[None], axis=1)
        inv_norm = np.sum(u * g.n_tildes, axis=0) / np.sum(g.n_tildes * g.n_tildes, axis=0)
        ds_dn = -(tips + s * u) * inv_norm
        for k in range(lay.n_planes):
            Jt[lay.plane(k)] = ds_dn if lay.n_planes == 1 else np.where(planes == k, ds_dn, 0.0)
        return Jt


#: The model of each measurement kind: the one place that tells them apart.
MODELS: dict[MeasurementKind, type[SystemModel]] = {MeasurementKind.LASER: SystemModel,
                                                     MeasurementKind.PROBE: ProbeModel}
