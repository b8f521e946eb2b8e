"""Compensate joint targets for the calibrated robot: ``planecal compensate``.

A target taught or computed with the nominal model means the flange pose
the nominal model gives it (its DH table and encoder model). The
calibrated model puts the flange elsewhere at the same counts; the
compensated target is the counts at which the calibrated model puts the
flange where the nominal one meant (RoboDK's program filtering), found by
damped least squares on the 6-D pose error from the target itself
(`solve_flange_poses`).

A controller that accepts only new zero references gets part of that
correction: the counts shifted by the new zeros (`zero_offset_counts`).
What is left after that shift is what needs compensation of the targets;
with an offsets-only calibration it is nothing.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from ..encoder import counts_from_joints, joints_from_counts
from ..files import atomic_write
from ..kinematics import flange2base_transforms, geometric_jacobians
from ..samples import load_poses, pose_file_text

if TYPE_CHECKING:
    from ..profile import Profile
    from ..samples import PoseSet

#: Pose error below which the inverse kinematics has converged: m and rad.
POSITION_TOLERANCE = 1e-9
ORIENTATION_TOLERANCE = 1e-9
MAX_IK_ITERATIONS = 100
#: Damping of the least-squares step, m^2 (and rad^2): small against the
#: squared singular values away from a singularity, so the steps stay Gauss-Newton's.
IK_DAMPING = 1e-8
#: Largest joint step of one iteration, rad.
MAX_IK_STEP = 0.3


def flange_poses(profile: Profile, counts: NDArray[np.float64]) -> NDArray[np.float64]:
    """Flange poses of the profile's model at encoder counts.

    Parameters
    ----------
    profile : Profile
    counts : ndarray, shape (n, 6)
        Float counts allowed.

    Returns
    -------
    ndarray, shape (n, 4, 4)
    """
    return flange2base_transforms(profile.dh, joints_from_counts(counts, profile.zero, profile.gain,
                                                                 profile.coupling))


def pose_errors(targets: NDArray[np.float64], poses: NDArray[np.float64]) -> NDArray[np.float64]:
    """Pose errors ``[p_target - p, rotvec(R_target R^T)]``, base frame.

    Parameters
    ----------
    targets, poses : ndarray, shape (n, 4, 4)

    Returns
    -------
    ndarray, shape (n, 6)
        Position error (m) and the rotation vector that turns each pose into
        its target (rad), the twist a geometric Jacobian's ``[v; w]`` moves.
    """
    turn = targets[:, :3, :3] @ poses[:, :3, :3].transpose(0, 2, 1)
    return np.concatenate([targets[:, :3, 3] - poses[:, :3, 3], Rotation.from_matrix(turn).as_rotvec()], axis=1)


@dataclass(frozen=True)
class PoseSolution:
    """Joint angles that put the flange at target poses.

    Attributes
    ----------
    qs : ndarray, shape (n, 6)
        rad; the last iterate where not converged.
    converged : ndarray, shape (n,), bool
    errors : ndarray, shape (n, 6)
        `pose_errors` of the targets at `qs`.
    iterations : int
    """

    qs: NDArray[np.float64]
    converged: NDArray[np.bool_]
    errors: NDArray[np.float64]
    iterations: int


def solve_flange_poses(dh: NDArray[np.float64], targets: NDArray[np.float64], q_seed: NDArray[np.float64],
                       max_iterations: int = MAX_IK_ITERATIONS) -> PoseSolution:
    """Joint angles that put the flange at target poses: damped least squares, all rows at once.

    Each iteration steps ``dq = J^T (J J^T + lambda I)^-1 e`` on the geometric
    Jacobian (`geometric_jacobians`) and the 6-D pose error `pose_errors`,
    rows already within `POSITION_TOLERANCE` and `ORIENTATION_TOLERANCE`
    left alone. A target the arm cannot reach, or one at a singularity
    whose error lies along the lost direction, does not converge.

    Parameters
    ----------
    dh : ndarray, shape (6, 4)
    targets : ndarray, shape (n, 4, 4)
        Flange poses, base frame.
    q_seed : ndarray, shape (n, 6)
        Where each row starts, rad.
    max_iterations : int

    Returns
    -------
    PoseSolution
    """
    qs = np.array(q_seed, dtype=float)
    iteration = 0
    while True:
        errors = pose_errors(targets, flange2base_transforms(dh, qs))
        converged = ((np.linalg.norm(errors[:, :3], axis=1) < POSITION_TOLERANCE)
                     & (np.linalg.norm(errors[:, 3:], axis=1) < ORIENTATION_TOLERANCE))
        if converged.all() or iteration == max_iterations:
            return PoseSolution(qs, converged, errors, iteration)
        iteration += 1
        active = ~converged
        J = geometric_jacobians(dh, qs[active])
        JJt = J @ J.transpose(0, 2, 1) + IK_DAMPING * np.eye(6)
        steps = (J.transpose(0, 2, 1) @ np.linalg.solve(JJt, errors[active][..., None]))[..., 0]
        largest = np.max(np.abs(steps), axis=1, keepdims=True)
        qs[active] += steps * np.minimum(1.0, MAX_IK_STEP / np.maximum(largest, 1e-300))


def zero_offset_counts(targets: NDArray[np.float64], calibrated: Profile, nominal: Profile) -> NDArray[np.float64]:
    """The counts a controller sends for targets once it holds the calibrated zero references.

    Entering new zero references shifts every joint's counts by the change
    of its zero, whatever the gain and the coupling.

    Parameters
    ----------
    targets : ndarray, shape (n, 6)
    calibrated, nominal : Profile

    Returns
    -------
    ndarray, shape (n, 6)
        Float counts.
    """
    return targets + (calibrated.zero - nominal.zero)


@dataclass(frozen=True)
class PoseErrorSummary:
    """Pose errors of a set of rows: position mm, orientation mrad.

    Attributes
    ----------
    position_rms, position_max : float
        mm.
    orientation_rms, orientation_max : float
        mrad.
    """

    position_rms: float
    position_max: float
    orientation_rms: float
    orientation_max: float

    @classmethod
    def of(cls, position_mm: NDArray[np.float64], orientation_mrad: NDArray[np.float64]) -> PoseErrorSummary:
        """The summary of per-row errors, shapes (n,), (n,), n > 0."""
        return cls(float(np.sqrt(np.mean(position_mm**2))), float(np.max(position_mm)),
                   float(np.sqrt(np.mean(orientation_mrad**2))), float(np.max(orientation_mrad)))

    def to_dict(self) -> dict[str, float]:
        return {"position_rms_mm": self.position_rms, "position_max_mm": self.position_max,
                "orientation_rms_mrad": self.orientation_rms, "orientation_max_mrad": self.orientation_max}


def _norms(errors: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Position (mm) and orientation (mrad) error of each row of `pose_errors`, shapes (n,), (n,)."""
    return np.linalg.norm(errors[:, :3], axis=1) * 1e3, np.linalg.norm(errors[:, 3:], axis=1) * 1e3


def _share(before: float, after: float) -> float | None:
    """Share of an error that a correction removes; None when there was none to remove."""
    return 1.0 - after / before if before > 0 else None


@dataclass(frozen=True, eq=False)
class CompensateRequest:
    """Targets to compensate.

    Attributes
    ----------
    targets : Path
        A pose file (``q1 .. q6 plane``) or a sample file; counts, in the nominal model's terms.
    calibrated : Profile
        The calibrated robot (its DH, zero, gain and coupling).
    nominal : Profile
        What the targets were taught or computed with.
    """

    targets: Path
    calibrated: Profile
    nominal: Profile


@dataclass(frozen=True, eq=False)
class Compensation:
    """Compensated targets and what is left of the error, per row.

    The errors are the calibrated model's flange pose against the nominal
    model's pose of the original target: *uncompensated* with the original
    counts, *zero offsets only* with the counts shifted by the new zero
    references (`zero_offset_counts`), *exact* with the inverse kinematics'
    float counts and *written* with them rounded to whole counts.

    Attributes
    ----------
    request : CompensateRequest
    poses : PoseSet
        The targets as loaded.
    counts : ndarray, shape (n, 6), int64
        Compensated targets, rounded; where the inverse kinematics did not
        converge, the zero-offset counts (see `converged`).
    exact_counts : ndarray, shape (n, 6)
        The inverse kinematics' float counts.
    converged : ndarray, shape (n,), bool
    within_limits : ndarray, shape (n,), bool
        `counts` inside the calibrated profile's joint limits.
    uncompensated, zero_only, exact, written : ndarray, shape (n, 6)
        `pose_errors` of the four.
    iterations : int
    """

    request: CompensateRequest
    poses: PoseSet
    counts: NDArray[np.int64]
    exact_counts: NDArray[np.float64]
    converged: NDArray[np.bool_]
    within_limits: NDArray[np.bool_]
    uncompensated: NDArray[np.float64]
    zero_only: NDArray[np.float64]
    exact: NDArray[np.float64]
    written: NDArray[np.float64]
    iterations: int

    @property
    def flagged(self) -> NDArray[np.bool_]:
        """Rows not compensated (no convergence) or outside the joint limits, shape (n,)."""
        return ~self.converged | ~self.within_limits

    @property
    def zero_offset_shift(self) -> NDArray[np.float64]:
        """Counts the new zero references add to every target, shape (6,)."""
        return self.request.calibrated.zero - self.request.nominal.zero

    @property
    def beyond_zero_offsets(self) -> NDArray[np.float64]:
        """Largest count change per joint beyond the zero-offset shift, converged rows, shape (6,)."""
        extra = self.exact_counts - zero_offset_counts(self.poses.counts.astype(float), self.request.calibrated,
                                                       self.request.nominal)
        return np.max(np.abs(extra[self.converged]), axis=0) if self.converged.any() else np.zeros(6)

    def summary(self, errors: NDArray[np.float64]) -> PoseErrorSummary:
        return PoseErrorSummary.of(*_norms(errors))

    def zero_offsets_share(self) -> tuple[float | None, float | None]:
        """Share of the rms position and orientation error that the zero offsets alone remove."""
        before, after = self.summary(self.uncompensated), self.summary(self.zero_only)
        return (_share(before.position_rms, after.position_rms),
                _share(before.orientation_rms, after.orientation_rms))

    def status(self, i: int) -> str:
        """``ok``, ``not converged`` or ``outside joint limits`` (both joined) of row `i`."""
        flags = ([] if self.converged[i] else ["not converged: zero offsets only"]) + (
            [] if self.within_limits[i] else ["outside joint limits"])
        return "; ".join(flags) or "ok"

    def row_dicts(self) -> list[dict[str, Any]]:
        rows = []
        norms = {name: _norms(getattr(self, name)) for name in ("uncompensated", "zero_only", "exact", "written")}
        for i in range(len(self.counts)):
            row: dict[str, Any] = {"line": int(self.poses.lines[i]), "counts": self.counts[i].tolist(),
                                   "converged": bool(self.converged[i]),
                                   "within_limits": bool(self.within_limits[i])}
            for name, (position, orientation) in norms.items():
                row[name] = {"position_mm": float(position[i]), "orientation_mrad": float(orientation[i])}
            rows.append(row)
        return rows

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of ``planecal compensate --json`` (without where it was written)."""
        position_share, orientation_share = self.zero_offsets_share()
        r = self.request
        return {
            "targets": str(r.targets),
            "profile": None if r.calibrated.path is None else str(r.calibrated.path),
            "nominal": None if r.nominal.path is None else str(r.nominal.path),
            "rows": len(self.counts),
            "converged_rows": int(self.converged.sum()),
            "not_converged_lines": self.poses.lines[~self.converged].tolist(),
            "outside_limits_lines": self.poses.lines[~self.within_limits].tolist(),
            "uncompensated": self.summary(self.uncompensated).to_dict(),
            "zero_offsets_only": self.summary(self.zero_only).to_dict(),
            "compensated_exact": self.summary(self.exact).to_dict(),
            "compensated": self.summary(self.written).to_dict(),
            "zero_offsets_share": {"position": position_share, "orientation": orientation_share},
            "zero_offset_shift_counts": self.zero_offset_shift.tolist(),
            "beyond_zero_offsets_max_counts": self.beyond_zero_offsets.tolist(),
            "iterations": self.iterations,
            "per_row": self.row_dicts(),
            "warnings": list(self.poses.warnings),
        }

    def text(self) -> str:
        """The report ``planecal compensate`` prints."""
        n = len(self.counts)
        lines = [f"{n} targets of {self.request.targets}: {int(self.converged.sum())} compensated, "
                 f"{int((~self.converged).sum())} not converged, {int((~self.within_limits).sum())} outside the "
                 "joint limits"]
        for label, errors in (("uncompensated", self.uncompensated), ("zero offsets only", self.zero_only),
                              ("compensated (whole counts)", self.written)):
            s = self.summary(errors)
            lines.append(f"  {label:<27} position rms {s.position_rms:.4f} mm, max {s.position_max:.4f} mm; "
                         f"orientation rms {s.orientation_rms:.4f} mrad, max {s.orientation_max:.4f} mrad")
        position_share, orientation_share = self.zero_offsets_share()
        lines.append("the zero offsets carry " + ", ".join(
            f"{'n/a' if share is None else f'{share:.1%}'} of the {what} error"
            for what, share in (("position", position_share), ("orientation", orientation_share))))
        beyond = self.beyond_zero_offsets
        lines.append("compensation beyond the zero offsets, largest per joint: "
                     + " ".join(f"{c:.1f}" for c in beyond) + " counts")
        for i in np.flatnonzero(self.flagged):
            lines.append(f"  {self.poses.where(int(i))}: {self.status(int(i))}")
        return "\n".join(lines)

    def file_text(self, is_csv: bool = False) -> str:
        """The corrected pose file: a pose file (CSV with `is_csv`) whose comments give each row's remaining error."""
        r = self.request
        position, orientation = _norms(self.written)
        zero_position, zero_orientation = _norms(self.zero_only)
        return pose_file_text(self.counts, self.poses.planes, is_csv, [
            f"planecal compensate: {r.targets} for {r.calibrated.path or 'the calibrated profile'}, "
            f"taught with {r.nominal.path or 'the nominal profile'}",
            "before each row: its target's line, the remaining predicted flange error (position mm, orientation "
            "mrad), the error with zero offsets alone, and its status"], [
            f"line {self.poses.lines[i]}: {position[i]:.6f} mm {orientation[i]:.6f} mrad; zero offsets alone "
            f"{zero_position[i]:.6f} mm {zero_orientation[i]:.6f} mrad; {self.status(i)}"
            for i in range(len(self.counts))])


def compensate(request: CompensateRequest, poses: PoseSet) -> Compensation:
    """Compensate targets already loaded from ``request.targets``.

    Returns
    -------
    Compensation
        Rows that do not converge or leave the joint limits are flagged, not raised.
    """
    calibrated, nominal = request.calibrated, request.nominal
    targets = poses.counts.astype(float)
    wanted = flange_poses(nominal, targets)
    q_nominal = joints_from_counts(targets, nominal.zero, nominal.gain, nominal.coupling)
    # The nominal joints are the zero offsets' answer: the inverse kinematics starts there.
    solution = solve_flange_poses(calibrated.dh, wanted, q_nominal)
    exact_counts = counts_from_joints(solution.qs, calibrated.zero, calibrated.gain, calibrated.coupling)
    zero_counts = zero_offset_counts(targets, calibrated, nominal)
    chosen = np.where(solution.converged[:, None], exact_counts, zero_counts)
    counts = np.rint(chosen).astype(np.int64)
    q_written = joints_from_counts(counts, calibrated.zero, calibrated.gain, calibrated.coupling)
    limits = calibrated.joint_limits
    within = np.all((q_written >= limits[:, 0]) & (q_written <= limits[:, 1]), axis=1)
    return Compensation(
        request=request, poses=poses, counts=counts, exact_counts=exact_counts, converged=solution.converged,
        within_limits=within, uncompensated=pose_errors(wanted, flange_poses(calibrated, targets)),
        zero_only=pose_errors(wanted, flange_poses(calibrated, zero_counts)), exact=solution.errors,
        written=pose_errors(wanted, flange_poses(calibrated, counts.astype(float))), iterations=solution.iterations,
    )


def compensate_file(request: CompensateRequest) -> Compensation:
    """Load the request's targets (checked against the nominal profile) and compensate them.

    Raises
    ------
    InputError
        A target file that cannot be read.
    """
    return compensate(request, load_poses(request.targets, request.nominal))


def write_corrected(compensation: Compensation, path: str | Path, overwrite: bool = False) -> Path:
    """Write the corrected pose file (`Compensation.file_text`) through `atomic_write`.

    Raises
    ------
    InputError
        The file exists and `overwrite` is False, or it cannot be written.
    """
    path = Path(path)
    atomic_write(path, compensation.file_text(path.suffix.lower() == ".csv"), what="corrected pose file",
                 overwrite=overwrite)
    return path


__all__ = ["CompensateRequest", "Compensation", "PoseErrorSummary", "PoseSolution", "compensate", "compensate_file",
           "flange_poses", "pose_errors", "solve_flange_poses", "write_corrected", "zero_offset_counts"]
