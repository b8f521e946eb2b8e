"""`calibrate`: from a profile and samples to a calibration result.

This is the seed's optimization application (7.2) with the statistics it
lacked, and the correction step (5.3, step 4): the new zero-reference counts
to enter into the controller.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .plane import point_normal_from_n_tilde
from .solver import correlation_from_covariance, fit_samples


@dataclass
class CalibrationResult:
    """Parameters, statistics and the controller's new zero references.

    Attributes
    ----------
    names : list of str
        Parameter names (`ParameterLayout.names`).
    initial, parameters, corrections, std : ndarray, shape (n_params,)
        Joint offsets in rad, sensor origin in m, angles in rad, plane
        vectors in 1/m.
    covariance, correlation : ndarray, shape (n_params, n_params)
    singular_values : ndarray, shape (n_free,)
        Of the column-scaled Jacobian.
    encoder_zero : ndarray, shape (6,)
        New zero-reference counts (float); the profile's for other joints.
    encoder_zero_std : ndarray, shape (6,)
        1-sigma, counts; 0 for joints not calibrated.
    residuals, initial_residuals : ndarray, shape (n_samples,)
        Measured minus predicted distance, m, for every loaded sample.
    used : ndarray, shape (n_samples,), bool
    outlier_rows : list of int
        1-based data rows eliminated as outliers.
    """

    names: list
    initial: np.ndarray
    parameters: np.ndarray
    std: np.ndarray
    covariance: np.ndarray
    singular_values: np.ndarray
    condition_number: float
    encoder_zero: np.ndarray
    encoder_zero_std: np.ndarray
    residuals: np.ndarray
    initial_residuals: np.ndarray
    used: np.ndarray
    outlier_rows: list
    bad_reads: int
    warnings: list
    iterations: int
    converged: bool
    success: bool
    reason: str
    history: list
    unidentifiable: list
    profile: object = None
    layout: object = None
    samples: object = None
    joints: tuple = ()

    @property
    def correlation(self):
        free = np.array([name not in {u.name for u in self.unidentifiable} for name in self.names])
        return correlation_from_covariance(self.covariance, free)

    @cached_property
    def calibrated_profile(self):
        """The profile with the calibrated zero references, sensor and planes."""
        lay = self.layout
        x = self.parameters
        return self.profile.with_calibration(self.encoder_zero, x[lay.origin], x[lay.phi], lay.n_tildes(x),
                                             joints=lay.joints)

    @property
    def corrections(self):
        return self.parameters - self.initial

    @property
    def samples_used(self):
        return int(self.used.sum())

    @property
    def encoder_zero_counts(self):
        """New zero references rounded to whole counts, shape (6,), int."""
        return np.rint(self.encoder_zero).astype(np.int64)

    @property
    def encoder_zero_hex(self):
        """New zero references as the controller's hex strings (seed Table 4)."""
        return [format(int(c) & 0xFFFFFFFF, "X") for c in self.encoder_zero_counts]

    def residual_stats(self, initial=False):
        """(rms, max abs) in mm of the samples in use."""
        r = (self.initial_residuals if initial else self.residuals)[self.used]
        return float(np.sqrt(np.mean(r**2)) * 1e3), float(np.max(np.abs(r)) * 1e3)

    def to_dict(self):
        """The result as the JSON object of ``planecal calibrate --json``."""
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
        frozen = {u.name for u in self.unidentifiable}
        return {
            "success": self.success,
            "converged": self.converged,
            "reason": self.reason,
            "samples_used": self.samples_used,
            "bad_reads": self.bad_reads,
            "outliers": list(self.outlier_rows),
            "warnings": list(self.warnings),
            "iterations": self.iterations,
            "rms_residual_mm": rms,
            "max_abs_residual_mm": mx,
            "initial": {"rms_residual_mm": rms0, "max_abs_residual_mm": mx0},
            "joints": list(self.joints),
            "encoder_zero_counts": self.encoder_zero.tolist(),
            "encoder_zero_counts_rounded": self.encoder_zero_counts.tolist(),
            "encoder_zero_hex": self.encoder_zero_hex,
            "encoder_zero_std_counts": self.encoder_zero_std.tolist(),
            "planes": planes,
            "sensor": {
                "origin": self.parameters[self.layout.origin].tolist(),
                "phi": self.parameters[self.layout.phi].tolist(),
            },
            "parameters": [
                {
                    "name": name,
                    "initial": float(self.initial[i]),
                    "value": float(self.parameters[i]),
                    "correction": float(self.corrections[i]),
                    "std": None if name in frozen else float(self.std[i]),
                }
                for i, name in enumerate(self.names)
            ],
            "condition_number": self.condition_number,
            "singular_values": self.singular_values.tolist(),
            "unidentifiable": [u.name for u in self.unidentifiable],
            "unidentifiable_details": [u.message() for u in self.unidentifiable],
            "history": [h.to_dict() for h in self.history],
        }


def calibrate(profile, samples, joints=None, **options):
    """Calibrate the joint zero offsets, the planes and the sensor mount.

    Parameters
    ----------
    profile : Profile
    samples : SampleSet
    joints : sequence of int, optional
        1-based joints to calibrate (default: the profile's).
    **options
        ``max_iterations``, ``improvement_limit``, ``outlier_sigma``,
        ``eliminate_outliers``; defaults from the profile's ``[calibration]``.

    Returns
    -------
    CalibrationResult
    """
    defaults = profile.calibration
    settings = {k: getattr(defaults, k) for k in ("max_iterations", "improvement_limit", "outlier_sigma",
                                                  "eliminate_outliers")}
    settings.update({k: v for k, v in options.items() if v is not None})
    model, fit = fit_samples(profile, samples, joints, **settings)
    lay = model.layout
    deltas = lay.offsets(fit.x)
    delta_std = lay.offsets(fit.std)
    zero = profile.zero - profile.gain * deltas
    return CalibrationResult(
        names=lay.names,
        initial=fit.x0,
        parameters=fit.x,
        std=fit.std,
        covariance=fit.covariance,
        singular_values=fit.singular_values,
        condition_number=fit.condition_number,
        encoder_zero=zero,
        encoder_zero_std=np.abs(profile.gain) * delta_std,
        residuals=fit.residuals,
        initial_residuals=fit.initial_residuals,
        used=fit.used,
        outlier_rows=[int(row) for row in samples.rows[~fit.used]],
        bad_reads=samples.bad_reads,
        warnings=list(samples.warnings) + [u.message() for u in fit.unidentifiable],
        iterations=fit.iterations,
        converged=fit.converged,
        success=fit.success,
        reason=fit.reason,
        history=fit.history,
        unidentifiable=fit.unidentifiable,
        profile=profile,
        layout=lay,
        samples=samples,
        joints=lay.joints,
    )
