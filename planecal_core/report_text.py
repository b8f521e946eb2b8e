"""Plain-text tables of a calibration result, for the terminal and reports."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .model import ParameterKind
from .samples import JointUnit

if TYPE_CHECKING:
    from .calibration import CalibrationResult

#: (name, unit, initial, updated, correction, std) in display units.
ParameterRow = tuple[str, str, float, float, float, float | None]
#: (joint, old counts, new counts, new rounded, hex, std counts).
ZeroRow = tuple[int, float, float, int, str, float | None]
#: (joint, offset, std) in the samples' angle unit.
OffsetRow = tuple[int, float, float | None]


def parameter_rows(result: CalibrationResult) -> list[ParameterRow]:
    """Rows (name, unit, initial, updated, correction, std) in each parameter's display unit.

    ``std`` is None for a parameter the data cannot determine, NaN for a
    fit without degrees of freedom. Joint offsets of samples in degrees are
    shown in degrees.
    """
    rows = []
    in_degrees = result.joint_unit is JointUnit.DEGREES
    for p in result.layout.parameters:
        unit, k = p.unit, p.display_scale
        if in_degrees and p.kind is ParameterKind.JOINT_OFFSET:
            unit, k = "deg", 180.0 / np.pi
        std = result.std[p.index] * k if result.free[p.index] else None
        rows.append((p.name, unit, result.initial[p.index] * k, result.parameters[p.index] * k,
                     result.corrections[p.index] * k, std))
    return rows


def offset_rows(result: CalibrationResult) -> list[OffsetRow]:
    """Rows (joint, offset, std) of the joints a calibrated joint drives, in the samples' angle unit.

    The offsets are `CalibrationResult.joint_offsets`; ``std`` is NaN for a
    joint the data cannot determine or a fit without degrees of freedom.
    """
    scale = 1.0 / (result.joint_unit.to_si or 1.0)
    std = result.joint_offsets_std
    return [(j, float(result.joint_offsets[j - 1] * scale), float(std[j - 1] * scale)) for j in result.offset_joints]


def zero_rows(result: CalibrationResult) -> list[ZeroRow]:
    """Rows (joint, old counts, new counts, new rounded, hex, std counts) of the six joints.

    ``std`` is None for a joint not calibrated or not identifiable, NaN
    for a fit without degrees of freedom.
    """
    calibrated = {p.joint for p in result.layout.of_kind(ParameterKind.JOINT_OFFSET) if result.free[p.index]}
    rows = []
    for j in range(6):
        rows.append((
            j + 1,
            float(result.profile.zero[j]),
            float(result.encoder_zero[j]),
            int(result.encoder_zero_counts[j]),
            result.encoder_zero_hex[j],
            float(result.encoder_zero_std[j]) if (j + 1) in calibrated else None,
        ))
    return rows


def _std_text(std: float | None, missing: str, digits: str) -> str:
    if std is None:
        return missing
    return f"{std:{digits}}" if np.isfinite(std) else "no dof"


def quality_lines(result: CalibrationResult) -> list[str]:
    """``quality: ok`` (or ``warnings``, ``failed``) and one line per finding."""
    quality = result.quality
    return ([f"quality: {quality.status.value}"] + [f"  failed: {g.message}" for g in quality.failed]
            + [f"  warning: {g.message}" for g in quality.warnings])


def calibration_tables(result: CalibrationResult) -> str:
    """The human-readable report of ``planecal calibrate``."""
    rms0, max0 = result.residual_stats(initial=True)
    rms, mx = result.residual_stats()
    lines = [
        f"{result.reason}",
        *quality_lines(result),
        f"samples used {result.samples_used}, bad reads {result.bad_reads}, outliers {len(result.outlier_rows)}, "
        f"iterations {result.iterations}",
        f"model error  initial: rms {rms0:.4f} mm, max {max0:.4f} mm   updated: rms {rms:.4f} mm, max {mx:.4f} mm",
        f"condition number of the scaled Jacobian: {result.condition_number:.4g}",
        "",
        f"{'parameter':<14}{'unit':>6}{'initial':>14}{'updated':>14}{'correction':>14}{'std':>12}",
    ]
    for name, unit, initial, value, corr, std in parameter_rows(result):
        std_text = _std_text(std, "not ident.", ".4g")
        lines.append(f"{name:<14}{unit:>6}{initial:>14.6f}{value:>14.6f}{corr:>14.6f}{std_text:>12}")
    lines += ["", *_correction_lines(result)]
    if result.unidentifiable:
        lines.append("")
        lines += [f"not identifiable: {u.message()}" for u in result.unidentifiable]
    if result.outlier_rows:
        lines.append(f"outliers at lines {', '.join(map(str, result.outlier_lines))} of "
                     f"{result.samples.path or 'the samples'} (data rows {', '.join(map(str, result.outlier_rows))})")
    if result.out_of_range_rows:
        lines.append(f"rows out of the sensor's range: {', '.join(map(str, result.out_of_range_rows))}")
    return "\n".join(lines)


def _correction_lines(result: CalibrationResult) -> list[str]:
    """The table of what goes into the controller: zero-reference counts, or joint offsets in the angle unit."""
    unit = result.joint_unit
    if unit.is_angle:
        heading = (f"joint offsets in {unit.key} to enter into the controller" if result.accepted else
                   f"joint offsets in {unit.key} (do NOT enter them into the controller: the result is not accepted)")
        # Degrees to 1e-6, radians to 1e-8: both well below the std of a good fit.
        digits = ".6f" if unit is JointUnit.DEGREES else ".8f"
        lines = [f"{heading}; the true joint angle is the reported one plus the offset:",
                 f"{'joint':<9}{'offset':>14}{'std':>12}"]
        for joint, offset, std in offset_rows(result):
            lines.append(f"{unit.column(joint):<9}{offset:>14{digits}}{_std_text(std, '-', digits):>12}")
        return lines
    heading = ("zero-reference counts to enter into the controller:" if result.accepted else
               "zero-reference counts (do NOT enter them into the controller: the result is not accepted):")
    lines = [heading, f"{'joint':<7}{'old':>12}{'new':>16}{'rounded':>11}{'hex':>9}{'std':>10}"]
    for joint, old, new, rounded, hx, std in zero_rows(result):
        std_text = _std_text(std, "-", ".2f")
        lines.append(f"q{joint:<6}{old:>12.0f}{new:>16.3f}{rounded:>11d}{hx:>9}{std_text:>10}")
    return lines


def histogram_counts(values: ArrayLike, bins: int = 20) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Histogram of the finite values.

    Parameters
    ----------
    values : array-like, shape (n,)
    bins : int

    Returns
    -------
    counts : ndarray, shape (bins,)
    edges : ndarray, shape (bins + 1,)
    """
    values = np.asarray(values, dtype=float)
    return np.histogram(values[np.isfinite(values)], bins=bins)
