"""Synthetic calibration data made by the tests: a hidden truth and its samples.

Poses are found by inverse kinematics for random beam targets on each plate,
so the data look like the sampling run's; readings carry the noise of the
real cell (laser 2 um, joints 2e-5 rad, integer encoder counts).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planecal_core.encoder import counts_from_joints
from planecal_core.ik import joints_for_beam
from planecal_core.model import SystemModel, actuators_from_counts
from planecal_core.plane import n_tilde_from_point_normal
from planecal_core.samples import SampleSet
from planecal_core.sensor import beam_from_phi
from planecal_core.transforms import rot_x, rot_y


@dataclass
class Truth:
    offsets: np.ndarray      # (6,) actuator offsets, rad
    origin: np.ndarray       # (3,)
    phi: np.ndarray          # (2,)
    n_tildes: np.ndarray     # (n_planes, 3)

    def zero(self, profile):
        return profile.zero - profile.gain * self.offsets


def make_truth(profile, rng, joint_error=2e-3, joints=(2, 3, 4, 5)):
    offsets = np.zeros(6)
    for j in joints:
        offsets[j - 1] = rng.uniform(-joint_error, joint_error)
    origin = profile.sensor_origin + rng.uniform(-5e-3, 5e-3, 3)
    phi = profile.sensor_phi + rng.uniform(-0.01, 0.01, 2)
    n_tildes = []
    for plane in profile.planes:
        normal = rot_x(rng.uniform(-0.01, 0.01)) @ rot_y(rng.uniform(-0.01, 0.01)) @ plane.normal
        n_tildes.append(n_tilde_from_point_normal(plane.point + rng.uniform(-2e-3, 2e-3, 3), normal))
    return Truth(offsets, origin, phi, np.array(n_tildes))


def plate_frame(plane):
    x = plane.x_axis if plane.x_axis is not None else np.cross([0.0, 1.0, 0.0], plane.normal)
    x = x - np.dot(x, plane.normal) * plane.normal
    x /= np.linalg.norm(x)
    return x, np.cross(plane.normal, x)


def find_seed(profile, plane, q_guess):
    """Joints that look straight at the plate's centre from 80 mm."""
    x, y = plate_frame(plane)
    size = plane.size if plane.size is not None else np.array([0.2, 0.2])
    centre = plane.point + x * size[0] / 2 + y * size[1] / 2
    beam = beam_from_phi(profile.sensor_phi)
    for _ in range(50):
        q = joints_for_beam(profile.dh, profile.sensor_origin, beam, centre + 0.08 * plane.normal,
                            -plane.normal, q_guess)
        if q is not None:
            return q
        q_guess = q_guess + np.random.default_rng(0).normal(0, 0.3, 6)
    raise RuntimeError("no seed pose found")


def make_samples(profile, truth, rng, n, planes=None, cone_deg=30.0, q_guess=None,
                 laser_noise=2e-6, joint_noise=2e-5):
    """Random poses on each plate and their noisy readings under `truth`."""
    planes = list(range(len(profile.planes))) if planes is None else planes
    beam = beam_from_phi(profile.sensor_phi)
    lo, hi = profile.sensor_range
    model = SystemModel.from_profile(profile, joints=(1, 2, 3, 4, 5, 6))
    x_true = model.layout.pack(truth.offsets, truth.origin, truth.phi, truth.n_tildes)
    counts, distances, plane_idx = [], [], []
    seeds = {}
    for k in planes:
        guess = q_guess if q_guess is not None else np.array([0.8, 0.3, 0.3, 0.0, -0.8, 0.0])
        seeds[k] = find_seed(profile, profile.planes[k], guess)
    per_plane = [n // len(planes) + (1 if i < n % len(planes) else 0) for i in range(len(planes))]
    for k, count in zip(planes, per_plane):
        plane = profile.planes[k]
        x_axis, y_axis = plate_frame(plane)
        size = plane.size if plane.size is not None else np.array([0.2, 0.2])
        q_prev = seeds[k]
        taken = 0
        while taken < count:
            target = plane.point + x_axis * rng.uniform(0.1, 0.9) * size[0] + y_axis * rng.uniform(0.1, 0.9) * size[1]
            tilt = np.radians(cone_deg) * np.sqrt(rng.uniform())
            az = rng.uniform(0, 2 * np.pi)
            direction = -(np.cos(tilt) * plane.normal + np.sin(tilt) * (np.cos(az) * x_axis + np.sin(az) * y_axis))
            dist = rng.uniform(lo + 3e-3, hi - 3e-3)
            q = joints_for_beam(profile.dh, profile.sensor_origin, beam, target - dist * direction, direction,
                                q_prev, profile.joint_limits)
            if q is None:
                continue
            q_true = q + rng.normal(0, joint_noise, 6)
            c = np.rint(counts_from_joints(q_true, truth.zero(profile), profile.gain, profile.coupling))
            a = actuators_from_counts(c[None, :], profile.zero, profile.gain)
            d = model.distances(x_true, a, np.array([k]))[0] + rng.normal(0, laser_noise)
            if not lo <= d <= hi:
                continue
            counts.append(c.astype(np.int64))
            distances.append(d)
            plane_idx.append(k)
            q_prev = q
            taken += 1
    n_total = len(distances)
    return SampleSet(np.array(counts), np.array(distances), np.array(plane_idx), np.arange(1, n_total + 1))


def write_samples(path, samples):
    """Write a SampleSet as a text sample file with the plane column."""
    from planecal_core.samples import format_row, header_line

    with open(path, "w", encoding="utf-8") as f:
        f.write(header_line())
        for c, d, k in zip(samples.counts, samples.distances, samples.planes):
            f.write(format_row(c, d * 1e3, k + 1))
    return path
