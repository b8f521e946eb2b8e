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

from dataclasses import dataclass

import numpy as np

from .kinematics import flange2base_transforms, joint_axes, link2base_transforms
from .plane import distances_to_plane
from .sensor import beam_derivative_from_phi, beam_from_phi


@dataclass(frozen=True)
class ParameterLayout:
    """Where each quantity sits in the parameter vector.

    Attributes
    ----------
    joints : tuple of int
        1-based joints whose offsets are identified.
    n_planes : int
    """

    joints: tuple
    n_planes: int

    @property
    def n_joints(self):
        return len(self.joints)

    @property
    def size(self):
        return self.n_joints + 5 + 3 * self.n_planes

    @property
    def origin(self):
        return slice(self.n_joints, self.n_joints + 3)

    @property
    def phi(self):
        return slice(self.n_joints + 3, self.n_joints + 5)

    def plane(self, k):
        start = self.n_joints + 5 + 3 * k
        return slice(start, start + 3)

    @property
    def names(self):
        """Parameter names, e.g. ``joint2``, ``sensor.o_x``, ``plane1.n_y``."""
        names = [f"joint{j}" for j in self.joints]
        names += ["sensor.o_x", "sensor.o_y", "sensor.o_z", "sensor.phi_y", "sensor.phi_z"]
        for k in range(self.n_planes):
            names += [f"plane{k + 1}.n_x", f"plane{k + 1}.n_y", f"plane{k + 1}.n_z"]
        return names

    def pack(self, offsets, origin, phi, n_tildes):
        """Parameter vector from its parts.

        Parameters
        ----------
        offsets : ndarray, shape (6,)
            Actuator angle offsets of all six joints, rad.
        origin : ndarray, shape (3,)
        phi : ndarray, shape (2,)
        n_tildes : ndarray, shape (n_planes, 3)

        Returns
        -------
        ndarray, shape (size,)
        """
        joint_index = [j - 1 for j in self.joints]
        return np.concatenate([np.asarray(offsets)[joint_index], origin, phi, np.ravel(n_tildes)])

    def offsets(self, x):
        """Actuator offsets of all six joints, shape (6,), zero where not identified."""
        out = np.zeros(6)
        out[[j - 1 for j in self.joints]] = x[: self.n_joints]
        return out

    def n_tildes(self, x):
        """Plane vectors, shape (n_planes, 3)."""
        return x[self.n_joints + 5 :].reshape(self.n_planes, 3)


def actuators_from_counts(counts, zero, gain):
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


def beams_from_joints(dh, qs, sensor_origin, beam):
    """Beam origins and directions in the base frame (seed eq. 6.15, 6.16).

    Parameters
    ----------
    dh : ndarray, shape (6, 4)
    qs : ndarray, shape (n_samples, 6)
        Joint angles, rad.
    sensor_origin : ndarray, shape (3,)
        Beam origin in the flange frame, m.
    beam : ndarray, shape (3,)
        Unit beam direction in the flange frame (`beam_from_phi`).

    Returns
    -------
    origins : ndarray, shape (n_samples, 3)
        m.
    directions : ndarray, shape (n_samples, 3)
    """
    flange2base = flange2base_transforms(dh, qs)
    R = flange2base[:, :3, :3]
    return R @ sensor_origin + flange2base[:, :3, 3], R @ beam


@dataclass
class BeamState:
    """Everything the model and its Jacobian share for one parameter vector.

    Attributes
    ----------
    frames : ndarray, shape (n_samples, 7, 4, 4)
        Link frames in the base frame.
    origins : ndarray, shape (n_samples, 3)
        Beam origins in the base frame, m.
    beams : ndarray, shape (n_samples, 3)
        Beam directions in the base frame.
    n_tildes : ndarray, shape (n_samples, 3)
        The plane vector each sample measured.
    distances : ndarray, shape (n_samples,)
        Predicted distances, m (eq. 6.14).
    """

    frames: np.ndarray
    origins: np.ndarray
    beams: np.ndarray
    n_tildes: np.ndarray
    distances: np.ndarray

    @property
    def denominators(self):
        """``n~ . z`` per sample, shape (n_samples,)."""
        return np.einsum("ij,ij->i", self.n_tildes, self.beams)


class SystemModel:
    """Predicted distances and their parameter Jacobian for one cell.

    Parameters
    ----------
    dh : ndarray, shape (6, 4)
    coupling : ndarray, shape (6, 6)
    layout : ParameterLayout
    """

    def __init__(self, dh, coupling, layout):
        self.dh = dh
        self.coupling = coupling
        self.layout = layout

    @classmethod
    def from_profile(cls, profile, joints=None):
        """The model of a profile, identifying `joints` (default: the profile's)."""
        layout = ParameterLayout(tuple(joints or profile.joints), len(profile.planes))
        return cls(profile.dh, profile.coupling, layout)

    def initial_parameters(self, profile):
        """Parameter vector of the profile's nominal values, shape (size,)."""
        n_tildes = np.array([p.n_tilde for p in profile.planes])
        return self.layout.pack(np.zeros(6), profile.sensor_origin, profile.sensor_phi, n_tildes)

    def state(self, x, actuators, planes):
        """Beam origins, directions and predicted distances (eq. 6.12-6.16).

        Parameters
        ----------
        x : ndarray, shape (size,)
        actuators : ndarray, shape (n_samples, 6)
            Nominal actuator angles from `actuators_from_counts`.
        planes : ndarray, shape (n_samples,), int
            0-based plane of each sample.

        Returns
        -------
        BeamState
        """
        lay = self.layout
        qs = (actuators + lay.offsets(x)) @ self.coupling.T
        frames = link2base_transforms(self.dh, qs)
        R = frames[:, -1, :3, :3]
        origins = R @ x[lay.origin] + frames[:, -1, :3, 3]
        beams = R @ beam_from_phi(x[lay.phi])
        n_tildes = lay.n_tildes(x)[planes]
        return BeamState(frames, origins, beams, n_tildes, distances_to_plane(n_tildes, origins, beams))

    def distances(self, x, actuators, planes):
        """Predicted distances, shape (n_samples,), m (eq. 6.14)."""
        return self.state(x, actuators, planes).distances

    def jacobian(self, x, state, planes):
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
        """
        lay = self.layout
        n = len(planes)
        s = state.denominators
        d = state.distances
        points = state.origins + d[:, None] * state.beams
        R = state.frames[:, -1, :3, :3]
        J = np.zeros((n, lay.size))

        axes, axis_points = joint_axes(state.frames)
        # w . ((p - a) x n~) = (p - a) . (n~ x w), written out per component:
        # on (n_samples, 6) slices this is several times faster than np.cross.
        wx, wy, wz = axes[..., 0], axes[..., 1], axes[..., 2]
        nx, ny, nz = (state.n_tildes[:, k, None] for k in range(3))
        lx, ly, lz = (points[:, k, None] - axis_points[..., k] for k in range(3))
        triple = lx * (ny * wz - nz * wy) + ly * (nz * wx - nx * wz) + lz * (nx * wy - ny * wx)
        dd_dq = -triple / s[:, None]
        joint_index = [j - 1 for j in lay.joints]
        J[:, : lay.n_joints] = dd_dq @ self.coupling[:, joint_index]

        n_flange = np.einsum("nji,nj->ni", R, state.n_tildes)
        J[:, lay.origin] = -n_flange / s[:, None]
        J[:, lay.phi] = -(d / s)[:, None] * (n_flange @ beam_derivative_from_phi(x[lay.phi]))
        plane_columns = lay.plane(0).start + 3 * planes[:, None] + np.arange(3)
        J[np.arange(n)[:, None], plane_columns] = -points / s[:, None]
        return J
