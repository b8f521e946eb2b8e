"""`calibrate`: from a profile and samples to a calibration result.

This is the seed's optimization application (7.2) with the statistics it
lacked, and the correction step (5.3, step 4): the new zero-reference counts
to enter into the controller or, for samples of joint angles, the offsets to
add to the angles the controller reports (`CalibrationResult.joint_offsets`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields
from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from .files import json_ready
from .model import ParameterKind, ParameterLayout
from .plane import point_normal_from_n_tilde
from .quality import Quality, assess
from .solver import Fit, SolverOptions, fit_samples

if TYPE_CHECKING:
    from .profile import Profile
    from .samples import JointUnit, SampleSet


def solver_options(profile: Profile) -> SolverOptions:
    """The solver options of a profile's ``[calibration]`` section."""
    settings = profile.calibration
    return SolverOptions(
        max_iterations=settings.max_iterations,
        improvement_limit=settings.improvement_limit,
        outlier_sigma=settings.outlier_sigma,
        eliminate_outliers=settings.eliminate_outliers,
    )


@dataclass(frozen=True, eq=False)
class CalibrationResult(Fit):
    """The fit of a profile's samples, and the controller's new zero references.

    The parameter vector holds joint offsets in rad, the sensor origin in m,
    its angles in rad and the plane vectors in 1/m (see `Fit` for the fit's
    own attributes: `initial`, `parameters`, `std`, `covariance`, ...).

    Attributes
    ----------
    profile : Profile
        The profile calibrated (its nominal values are `initial`).
    samples : SampleSet
        Every loaded sample; `residuals` and `used` have one entry per sample.
    layout : ParameterLayout
        The parameters (`layout.parameters` describes each).
    options : SolverOptions
        The options of the fit.
    out_of_range_rows : tuple of int
        1-based data rows whose reading lies outside the sensor's range,
        rejected before the fit (not in `samples`; `warnings` names their lines).
    """

    profile: Profile
    samples: SampleSet
    layout: ParameterLayout
    options: SolverOptions
    out_of_range_rows: tuple[int, ...] = ()

    @property
    def names(self) -> tuple[str, ...]:
        """Parameter names (`ParameterLayout.names`), shape (n_params,)."""
        return self.layout.names

    @property
    def joints(self) -> tuple[int, ...]:
        """1-based joints calibrated."""
        return self.layout.joints

    @property
    def encoder_zero(self) -> NDArray[np.float64]:
        """New zero-reference counts (float), shape (6,); the profile's for other joints."""
        return self.profile.zero - self.profile.gain * self.layout.offsets(self.parameters)

    @property
    def joint_unit(self) -> JointUnit:
        """What the samples' joint columns hold: counts, or angles in degrees or radians."""
        return self.samples.joint_unit

    @property
    def joint_offsets(self) -> NDArray[np.float64]:
        """Joint-angle offsets ``C @ delta``, rad, shape (6,): the model's joint angle is the reported one plus this.

        What a controller that reports (and corrects) joint angles needs; the
        coupling ``C`` (seed 6.4.1) carries a wrist actuator's offset into the
        joints it drives. 0 for joints no calibrated joint drives.
        """
        return self.profile.coupling @ self.layout.offsets(self.parameters)

    @property
    def offset_joints(self) -> tuple[int, ...]:
        """1-based joints whose `joint_offsets` a calibrated joint drives (through the coupling)."""
        driven = np.abs(self.profile.coupling[:, [j - 1 for j in self.joints]]).sum(axis=1) > 0
        return tuple(int(j) + 1 for j in np.flatnonzero(driven))

    @property
    def joint_offsets_std(self) -> NDArray[np.float64]:
        """1-sigma of `joint_offsets`, rad, shape (6,): ``sqrt(diag(C cov C^T))`` of the offsets' covariance.

        0 for joints not in `offset_joints`; NaN for a joint driven by a
        calibrated joint the data cannot determine, and for every joint of a
        fit without degrees of freedom.
        """
        offsets = self.layout.of_kind(ParameterKind.JOINT_OFFSET)
        index = [p.index for p in offsets]
        joint = [int(p.joint or 0) - 1 for p in offsets]
        covariance = np.zeros((6, 6))
        covariance[np.ix_(joint, joint)] = self.covariance[np.ix_(index, index)]
        C = self.profile.coupling
        std = np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", C, covariance, C), 0.0))
        frozen = [int(p.joint or 0) - 1 for p in offsets if not self.free[p.index]]
        std[np.abs(C[:, frozen]).sum(axis=1) > 0] = np.nan
        if self.dof <= 0:
            std[[j - 1 for j in self.offset_joints]] = np.nan
        return std

    @property
    def encoder_zero_std(self) -> NDArray[np.float64]:
        """1-sigma of `encoder_zero`, counts, shape (6,).

        0 for joints not calibrated; NaN (null in JSON) for a calibrated joint
        the data cannot determine, and for every joint of a fit without
        degrees of freedom.
        """
        std = np.abs(self.profile.gain) * self.layout.offsets(self.std)
        for p in self.layout.of_kind(ParameterKind.JOINT_OFFSET):
            if not self.free[p.index]:
                std[int(p.joint or 0) - 1] = np.nan
        return std

    @cached_property
    def quality(self) -> Quality:
        """The quality gates' findings (`planecal_core.quality.assess`)."""
        return assess(self)

    @property
    def accepted(self) -> bool:
        """A converged fit that passes every quality gate: its numbers may go into the controller."""
        return self.converged and self.success and self.quality.passed

    @property
    def dof(self) -> int:
        """Degrees of freedom of the final fit: samples in use minus free parameters."""
        return self.samples_used - int(self.free.sum())

    @property
    def outlier_rows(self) -> tuple[int, ...]:
        """1-based data rows eliminated as outliers."""
        return tuple(int(row) for row in self.samples.rows[~self.used])

    @property
    def outlier_lines(self) -> tuple[int, ...]:
        """1-based lines of the sample file eliminated as outliers: what an editor and the file's errors count."""
        return tuple(int(line) for line in self.samples.lines[~self.used])

    @property
    def bad_reads(self) -> int:
        return self.samples.bad_reads

    @property
    def warnings(self) -> tuple[str, ...]:
        """The sample file's, and one per unidentifiable parameter."""
        return tuple(self.samples.warnings) + tuple(u.message() for u in self.unidentifiable)

    @cached_property
    def calibrated_profile(self) -> Profile:
        """The profile with the calibrated zero references, sensor and planes."""
        lay = self.layout
        x = self.parameters
        return self.profile.with_calibration(self.encoder_zero, x[lay.origin], x[lay.phi], lay.n_tildes(x),
                                             joints=lay.joints)

    @property
    def corrections(self) -> NDArray[np.float64]:
        """``parameters - initial``, shape (n_params,)."""
        return self.parameters - self.initial

    @property
    def samples_used(self) -> int:
        return int(self.used.sum())

    @property
    def encoder_zero_counts(self) -> NDArray[np.int64]:
        """New zero references rounded to whole counts, shape (6,), int."""
        return np.rint(self.encoder_zero).astype(np.int64)

    @property
    def encoder_zero_hex(self) -> list[str]:
        """New zero references as the controller's hex strings (seed Table 4)."""
        return [format(int(c) & 0xFFFFFFFF, "X") for c in self.encoder_zero_counts]

    def residual_stats(self, initial: bool = False) -> tuple[float, float]:
        """(rms, max abs) in mm of the samples in use."""
        r = (self.initial_residuals if initial else self.residuals)[self.used]
        return float(np.sqrt(np.mean(r**2)) * 1e3), float(np.max(np.abs(r)) * 1e3)

    def _zero_dict(self) -> dict[str, Any]:
        """The correction for the controller: zero-reference counts, or joint offsets in the samples' angle unit."""
        unit = self.joint_unit
        if unit.to_si is None:
            return {
                "encoder_zero_counts": self.encoder_zero.tolist(),
                "encoder_zero_counts_rounded": self.encoder_zero_counts.tolist(),
                "encoder_zero_hex": self.encoder_zero_hex,
                "encoder_zero_std_counts": self.encoder_zero_std.tolist(),
            }
        driven = self.offset_joints
        std = self.joint_offsets_std / unit.to_si
        return {
            f"zero_offsets_{unit.key}": (self.joint_offsets / unit.to_si).tolist(),
            f"zero_offsets_std_{unit.key}": [float(std[j]) if j + 1 in driven else None for j in range(6)],
        }

    def _sensor_dict(self) -> dict[str, Any]:
        """The calibrated sensor by its ``[sensor]`` keys: a laser's origin and phi, a probe's tip."""
        values = self.parameters[self.layout.sensor]
        out, start = {}, 0
        for name, n in self.layout.kind.fields:
            out[name], start = values[start : start + n].tolist(), start + n
        return out

    def to_dict(self) -> dict[str, Any]:
        """The result as the JSON object of ``planecal calibrate --json``: plain values, None for every NaN or inf."""
        rms, mx = self.residual_stats()
        rms0, mx0 = self.residual_stats(initial=True)
        planes = []
        for k, n_tilde in enumerate(self.layout.n_tildes(self.parameters)):
            point, normal = point_normal_from_n_tilde(n_tilde)
            planes.append({
                "n_tilde": n_tilde.tolist(),
                "normal": normal.tolist(),
                "point": self.calibrated_profile.planes[k].point.tolist(),
                "closest_point": point.tolist(),
            })
        return json_ready({
            "success": self.accepted,
            "converged": self.converged,
            "reason": self.reason,
            "quality": self.quality.to_dict(),
            "samples_used": self.samples_used,
            "dof": self.dof,
            "bad_reads": self.bad_reads,
            "outliers": list(self.outlier_rows),
            "outlier_lines": list(self.outlier_lines),
            "out_of_range": list(self.out_of_range_rows),
            "warnings": list(self.warnings),
            "iterations": self.iterations,
            "rms_residual_mm": rms,
            "max_abs_residual_mm": mx,
            "initial": {"rms_residual_mm": rms0, "max_abs_residual_mm": mx0},
            "joints": list(self.joints),
            "joint_unit": self.joint_unit.key,
            **self._zero_dict(),
            "planes": planes,
            "sensor": self._sensor_dict(),
            "parameters": [
                {
                    "name": p.name,
                    "initial": float(self.initial[p.index]),
                    "value": float(self.parameters[p.index]),
                    "correction": float(self.corrections[p.index]),
                    "std": float(self.std[p.index]) if self.free[p.index] and self.dof > 0 else None,
                }
                for p in self.layout.parameters
            ],
            "condition_number": self.condition_number,
            "singular_values": self.singular_values.tolist(),
            "unidentifiable": [u.name for u in self.unidentifiable],
            "unidentifiable_details": [u.message() for u in self.unidentifiable],
            "history": [h.to_dict() for h in self.history],
        })


def calibrate(
    profile: Profile, samples: SampleSet, joints: Sequence[int] | None = None, *, options: SolverOptions | None = None
) -> CalibrationResult:
    """Calibrate the joint zero offsets, the planes and the sensor mount.

    Parameters
    ----------
    profile : Profile
    samples : SampleSet
    joints : sequence of int, optional
        1-based joints to calibrate (default: the profile's).
    options : SolverOptions, optional
        Default: the profile's (`solver_options`).

    Returns
    -------
    CalibrationResult

    Raises
    ------
    InputError
        When a sample names a plane the profile lacks.
    FitError
        When the samples cannot be fitted (see `solver.identify`).
    """
    options = solver_options(profile) if options is None else options
    samples, out_of_range = within_range(samples, profile)
    model, fit = fit_samples(profile, samples, joints, options)
    return CalibrationResult(**{f.name: getattr(fit, f.name) for f in fields(Fit)}, profile=profile, samples=samples,
                             layout=model.layout, options=options, out_of_range_rows=out_of_range)


def within_range(samples: SampleSet, profile: Profile) -> tuple[SampleSet, tuple[int, ...]]:
    """The samples whose reading lies within the sensor's range; the others named in its warnings.

    A reading the sensor cannot give (``Dm = 10`` for a 65-95 mm sensor, or
    ``1e308``) is a typo or a fault, not a sample: it is rejected before the
    fit, whatever the outlier options.

    Returns
    -------
    samples : SampleSet
        `samples` itself when every reading is in range.
    rows : tuple of int
        1-based data rows rejected.
    """
    if not profile.measurement_kind.reads_distance:
        return samples, ()  # a touch has no reading to be out of range
    lo, hi = profile.sensor_range
    outside = ~((samples.distances >= lo) & (samples.distances <= hi))
    if not outside.any():
        return samples, ()
    warnings = list(samples.warnings)
    for i in np.flatnonzero(outside):
        warnings.append(f"{samples.where(int(i))}: Dm = {samples.distances[i] * 1e3:g} mm is outside the sensor's "
                        f"range [{lo * 1e3:g}, {hi * 1e3:g}] mm (sensor.range_mm); row excluded")
    kept = samples.subset(~outside)
    kept.warnings = warnings
    return kept, tuple(int(row) for row in samples.rows[outside])
