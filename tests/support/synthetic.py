"""Synthetic calibration data made by the tests: a hidden truth and its samples.

Poses are found by inverse kinematics for random beam targets on each plate,
so the data look like the sampling run's; readings carry the noise of the
real cell (laser 2 um, joints 2e-5 rad, integer encoder counts).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from planecal_core.encoder import counts_from_joints
from planecal_core.ik import joints_for_beam
from planecal_core.model import SystemModel, actuators_from_counts
from planecal_core.plane import Plate
from planecal_core.profile import Profile
from planecal_core.samples import SampleSet
from planecal_core.sensor import beam_from_phi
from planecal_core.transforms import rot_x, rot_y
from planecal_core.truth import CellTruth

#: The patch of an unbounded plane that poses aim at, from its point, m.
UNBOUNDED_PATCH = np.array([0.2, 0.2])
#: Draws allowed per sample asked for before `make_samples` gives up: most
#: draws succeed, so running out means the poses cannot be reached at all.
ATTEMPTS_PER_SAMPLE = 200


def make_truth(profile: Profile, rng: np.random.Generator, joint_error: float = 2e-3,
               joints: Sequence[int] = (2, 3, 4, 5)) -> CellTruth:
    """A truth near the profile: zero errors on `joints`, a few mm and mrad elsewhere.

    Parameters
    ----------
    profile : Profile
    rng : numpy.random.Generator
    joint_error : float
        Each of `joints`' offsets is uniform in +-`joint_error`, rad.
    joints : sequence of int
        1-based joints with a zero error; the others have none.

    Returns
    -------
    CellTruth
    """
    offsets = np.zeros(6)
    for j in joints:
        offsets[j - 1] = rng.uniform(-joint_error, joint_error)
    origin = profile.sensor_origin + rng.uniform(-5e-3, 5e-3, 3)
    phi = profile.sensor_phi + rng.uniform(-0.01, 0.01, 2)
    plates = []
    for plate in profile.planes:
        turn = rot_x(rng.uniform(-0.01, 0.01)) @ rot_y(rng.uniform(-0.01, 0.01))
        plates.append(Plate(turn @ plate.normal, plate.point + rng.uniform(-2e-3, 2e-3, 3), plate.name,
                            turn @ plate.frame()[0], plate.size))
    return CellTruth(profile.zero - profile.gain * offsets, origin, phi, tuple(plates))


def _patch(plate: Plate) -> NDArray[np.float64]:
    """The size a plate's poses aim within, shape (2,), m."""
    return plate.size if plate.size is not None else UNBOUNDED_PATCH


def find_seed(profile: Profile, plate: Plate, q_guess: NDArray[np.float64]) -> NDArray[np.float64]:
    """Joints that look straight at the plate's centre from 80 mm, shape (6,)."""
    centre = plate.at(_patch(plate) / 2)
    beam = beam_from_phi(profile.sensor_phi)
    for _ in range(50):
        q = joints_for_beam(profile.dh, profile.sensor_origin, beam, centre + 0.08 * plate.normal,
                            -plate.normal, q_guess)
        if q is not None:
            return q
        q_guess = q_guess + np.random.default_rng(0).normal(0, 0.3, 6)
    raise RuntimeError("no seed pose found")


def make_samples(profile: Profile, truth: CellTruth, rng: np.random.Generator, n: int,
                 planes: Sequence[int] | None = None, cone_deg: float = 30.0,
                 q_guess: NDArray[np.float64] | None = None, laser_noise: float = 2e-6,
                 joint_noise: float = 2e-5) -> SampleSet:
    """Random poses on each plate and their noisy readings under `truth`.

    Parameters
    ----------
    profile : Profile
        The nominal cell the poses are planned with.
    truth : CellTruth
        The cell that gives the readings.
    rng : numpy.random.Generator
    n : int
        Samples in all, shared out over `planes`.
    planes : sequence of int, optional
        0-based planes (default all).
    cone_deg : float
        Half-angle of the beam directions about the normal.
    q_guess : ndarray, shape (6,), optional
        Where the inverse kinematics starts looking for each plate.
    laser_noise : float
        m.
    joint_noise : float
        rad.

    Returns
    -------
    SampleSet

    Raises
    ------
    RuntimeError
        When a plate's poses cannot be found within `ATTEMPTS_PER_SAMPLE`
        draws per sample.
    """
    planes = list(range(len(profile.planes))) if planes is None else planes
    beam = beam_from_phi(profile.sensor_phi)
    lo, hi = profile.sensor_range
    x_true, layout = truth.parameters(profile)
    model = SystemModel(profile.dh, profile.coupling, layout)
    counts, distances, plane_idx = [], [], []
    seeds = {}
    for k in planes:
        guess = q_guess if q_guess is not None else np.array([0.8, 0.3, 0.3, 0.0, -0.8, 0.0])
        seeds[k] = find_seed(profile, profile.planes[k], guess)
    per_plane = [n // len(planes) + (1 if i < n % len(planes) else 0) for i in range(len(planes))]
    for k, count in zip(planes, per_plane):
        plate = profile.planes[k]
        x_axis, y_axis = plate.frame()
        size = _patch(plate)
        q_prev = seeds[k]
        taken = 0
        for _ in range(ATTEMPTS_PER_SAMPLE * count):
            if taken == count:
                break
            target = plate.at(rng.uniform(0.1, 0.9, 2) * size)
            tilt = np.radians(cone_deg) * np.sqrt(rng.uniform())
            az = rng.uniform(0, 2 * np.pi)
            direction = -(np.cos(tilt) * plate.normal + np.sin(tilt) * (np.cos(az) * x_axis + np.sin(az) * y_axis))
            dist = rng.uniform(lo + 3e-3, hi - 3e-3)
            q = joints_for_beam(profile.dh, profile.sensor_origin, beam, target - dist * direction, direction,
                                q_prev, profile.joint_limits)
            if q is None:
                continue
            q_true = q + rng.normal(0, joint_noise, 6)
            c = np.rint(counts_from_joints(q_true, truth.encoder_zero, profile.gain, profile.coupling))
            a = actuators_from_counts(c[None, :], profile.zero, profile.gain)
            d = model.distances(x_true, a, np.array([k]))[0] + rng.normal(0, laser_noise)
            if not lo <= d <= hi:
                continue
            counts.append(c.astype(np.int64))
            distances.append(d)
            plane_idx.append(k)
            q_prev = q
            taken += 1
        if taken < count:
            raise RuntimeError(f"plane {k + 1}: only {taken} of {count} samples found in "
                               f"{ATTEMPTS_PER_SAMPLE * count} draws")
    n_total = len(distances)
    return SampleSet(np.array(counts), np.array(distances), np.array(plane_idx), np.arange(1, n_total + 1))


def write_samples(path: str | Path, samples: SampleSet) -> str | Path:
    """Write a SampleSet as a text sample file with the plane column."""
    from planecal_core.samples import format_row, header_line

    with open(path, "w", encoding="utf-8") as f:
        f.write(header_line())
        for c, d, k in zip(samples.counts, samples.distances, samples.planes):
            f.write(format_row(c, d * 1e3, k + 1))
    return path


def _digits(values: NDArray[np.int64], width: int) -> NDArray[np.uint8]:
    """ASCII of non-negative integers, right-aligned in `width` bytes, leading zeros as NUL, shape (n, width).

    The last digit is always kept (0 is ``"0"``); NUL bytes are dropped by `format_sample_rows`.
    """
    powers = 10 ** np.arange(width - 1, -1, -1, dtype=np.int64)
    digits = (values[:, None] // powers) % 10
    significant = (values[:, None] >= powers) | (powers == 1)
    return np.where(significant, digits + ord("0"), 0).astype(np.uint8)


def format_sample_rows(counts: NDArray[np.int64], distances_mm: NDArray[np.float64],
                       planes: NDArray[np.intp]) -> bytes:
    """Data lines of a text sample file, vectorised: ``q1..q6 Dm plane`` tab-separated, Dm with 5 decimals.

    The bytes `format_row` writes for each row (``"0"`` for a bad read), tens of
    times faster for millions of rows.

    Parameters
    ----------
    counts : ndarray, shape (n, 6), int
        Within +-9,999,999,999.
    distances_mm : ndarray, shape (n,)
        Non-negative.
    planes : ndarray, shape (n,), int
        1-based.
    """
    n = len(distances_mm)
    tab, newline, dot = np.uint8(9), np.uint8(10), np.uint8(ord("."))
    parts: list[NDArray[np.uint8]] = []
    for j in range(6):
        c = counts[:, j].astype(np.int64)
        sign = np.where(c < 0, np.uint8(ord("-")), np.uint8(0))[:, None]
        parts += [sign, _digits(np.abs(c), 10), np.full((n, 1), tab)]
    scaled = np.rint(np.asarray(distances_mm) * 1e5).astype(np.int64)
    whole, frac = scaled // 100_000, scaled % 100_000
    frac_digits = ((frac[:, None] // 10 ** np.arange(4, -1, -1)) % 10 + ord("0")).astype(np.uint8)
    # A bad read is written "0", as format_row does.
    fraction = np.concatenate([np.full((n, 1), dot), frac_digits], axis=1)
    frac_part = np.where(np.asarray(distances_mm)[:, None] == 0, 0, fraction)
    parts += [_digits(whole, 10), frac_part.astype(np.uint8), np.full((n, 1), tab),
              _digits(np.asarray(planes, dtype=np.int64), 10), np.full((n, 1), newline)]
    table = np.concatenate(parts, axis=1)
    return table[table != 0].tobytes()


def write_large_samples(path: str | Path, profile: Profile, truth: CellTruth, base_counts: NDArray[np.int64],
                        n_rows: int, rng: np.random.Generator, spread: float = 0.01,
                        laser_noise: float = 2e-6, chunk: int = 500_000) -> int:
    """Write a big single-plane sample file around given poses, fast: the benchmark's millions of rows.

    Each row is a base pose with every joint moved by a normal draw of
    `spread` rad, read under `truth` with laser noise; rows outside the
    sensor's range (less 1 mm at each end) are drawn again.

    Parameters
    ----------
    path : str or Path
    profile, truth
        The nominal and the true cell (one plane).
    base_counts : ndarray, shape (n_base, 6), int
        Poses on the plate, e.g. the example file's.
    n_rows : int
    rng : numpy.random.Generator
    spread : float
        rad.
    laser_noise : float
        m.
    chunk : int
        Rows made and written at a time.

    Returns
    -------
    int
        Bytes written.
    """
    lo, hi = profile.sensor_range
    base_q = truth.joints(profile, base_counts)
    written = 0
    with open(path, "wb") as f:
        f.write(b"q1\tq2\tq3\tq4\tq5\tq6\tDm\tplane\n# synthetic: write_large_samples\n")
        done = 0
        while done < n_rows:
            m = min(chunk, n_rows - done)
            q = base_q[rng.integers(0, len(base_q), 2 * m)] + rng.normal(0.0, spread, (2 * m, 6))
            counts = np.rint(counts_from_joints(q, truth.encoder_zero, profile.gain, profile.coupling)).astype(np.int64)
            planes = np.zeros(len(counts), dtype=np.intp)
            d = truth.distances(profile, counts, planes, rng, laser_noise)
            keep = np.flatnonzero((d > lo + 1e-3) & (d < hi - 1e-3))[:m]
            block = format_sample_rows(counts[keep], d[keep] * 1e3, planes[keep] + 1)
            f.write(block)
            written += len(block)
            done += len(keep)
    return written
