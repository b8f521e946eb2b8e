"""Plain-text tables of a calibration result, for the terminal and reports."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .model import ParameterKind

if TYPE_CHECKING:
    from .calibration import CalibrationResult

#: (name, unit, initial, updated, correction, std) in display units.
ParameterRow = tuple[str, str, float, float, float, float | None]
#: (joint, old counts, new counts, new rounded, hex, std counts).
ZeroRow = tuple[int, float, float, int, str, float | None]


def parameter_rows(result: CalibrationResult) -> list[ParameterRow]:
    """Rows (name, unit, initial, updated, correction, std) in each parameter's display unit.

    ``std`` is None for a parameter the data cannot determine, NaN for a
    fit without degrees of freedom.
    """
    rows = []
    for p in result.layout.parameters:
        k = p.display_scale
        std = result.std[p.index] * k if result.free[p.index] else None
        rows.append((p.name, p.unit, result.initial[p.index] * k, result.parameters[p.index] * k,
                     result.corrections[p.index] * k, std))
    return rows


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
    heading = ("zero-reference counts to enter into the controller:" if result.accepted else
               "zero-reference counts (do NOT enter them into the controller: the result is not accepted):")
    lines += ["", heading,
              f"{'joint':<7}{'old':>12}{'new':>16}{'rounded':>11}{'hex':>9}{'std':>10}"]
    for joint, old, new, rounded, hx, std in zero_rows(result):
        std_text = _std_text(std, "-", ".2f")
        lines.append(f"q{joint:<6}{old:>12.0f}{new:>16.3f}{rounded:>11d}{hx:>9}{std_text:>10}")
    if result.unidentifiable:
        lines.append("")
        lines += [f"not identifiable: {u.message()}" for u in result.unidentifiable]
    if result.outlier_rows:
        lines.append(f"outlier rows: {', '.join(map(str, result.outlier_rows))}")
    if result.out_of_range_rows:
        lines.append(f"rows out of the sensor's range: {', '.join(map(str, result.out_of_range_rows))}")
    return "\n".join(lines)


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
