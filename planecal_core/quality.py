"""Quality gates of a calibration: whether its numbers may go into a controller.

A fit that converged can still be a confident wrong answer: too few samples
for its parameters, one pose read over and over, a joint the data hardly
determine. `assess` checks a `CalibrationResult` against the gates below and
gives a frozen `Quality`: ``failed`` findings mean the result must not be
used (``planecal calibrate`` exits 1 and does not save it without
``--force``), ``warnings`` are shown but do not stop it (real data carry
model error).

=====================  =======  ====================================================
gate                   outcome  when
=====================  =======  ====================================================
``NOT_CONVERGED``      failed   the fit stopped before converging, or diverged
``DEGREES_OF_FREEDOM`` failed   fewer samples in use than twice the free parameters
``REPEATED_ROWS``      failed   fewer distinct rows than twice the parameters
                       warning  some rows repeat another exactly
``JOINT_STD``          failed   a calibrated joint's std above ``[calibration]
                                max_std_counts`` (default 100 counts; the shipped
                                example gives 0.3-2.4), or no std at all (no
                                degrees of freedom)
``UNIDENTIFIABLE``     warning  a calibrated joint the data cannot determine (left
                                at its initial value, named)
``RESIDUAL_RMS``       warning  residual rms above `RMS_WARNING_FACTOR` times the
                                expected noise `EXPECTED_NOISE_MM`
``CONDITION_NUMBER``   warning  condition number of the scaled Jacobian above
                                `CONDITION_WARNING`
``OUTLIERS``           warning  more than `OUTLIER_SHARE_WARNING` of the samples
                                eliminated as outliers
=====================  =======  ====================================================

The condition number only warns: a direction of the sensor or plane
parameters that the data barely determine costs nothing unless it reaches a
joint offset, and then the joint's std says so (and fails its gate).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from typing import TYPE_CHECKING, Any

import numpy as np

from .model import ParameterKind

if TYPE_CHECKING:
    from .calibration import CalibrationResult
    from .profile import Profile

#: The noise of one reading the residuals are held against, mm (the ZS-LD80's repeatability is
#: about 0.25 um; joint deflections and model error add to it on a real cell).
EXPECTED_NOISE_MM = 0.01
#: Residual rms above this many times `EXPECTED_NOISE_MM` is a warning.
RMS_WARNING_FACTOR = 5.0
#: Condition number of the column-scaled Jacobian above which the result warns (the solver freezes
#: a direction at 1e8, `solver.NULL_RCOND`).
CONDITION_WARNING = 1e6
#: A share of samples eliminated as outliers above which the result warns.
OUTLIER_SHARE_WARNING = 0.1


class QualityStatus(Enum):
    """The verdict on a calibration."""

    OK = "ok"
    WARNINGS = "warnings"
    FAILED = "failed"


class GateKind(Enum):
    """What a finding is about (see the module's table)."""

    NOT_CONVERGED = "not_converged"
    DEGREES_OF_FREEDOM = "degrees_of_freedom"
    REPEATED_ROWS = "repeated_rows"
    JOINT_STD = "joint_std"
    UNIDENTIFIABLE = "unidentifiable"
    RESIDUAL_RMS = "residual_rms"
    CONDITION_NUMBER = "condition_number"
    OUTLIERS = "outliers"


@dataclass(frozen=True)
class Gate:
    """One finding: its kind and one sentence for the user."""

    kind: GateKind
    message: str


@dataclass(frozen=True)
class Quality:
    """The findings of `assess`.

    Attributes
    ----------
    failed : tuple of Gate
        Reasons the result must not be used.
    warnings : tuple of Gate
        What the user should know, that does not stop the result.
    """

    failed: tuple[Gate, ...] = ()
    warnings: tuple[Gate, ...] = ()

    @property
    def status(self) -> QualityStatus:
        if self.failed:
            return QualityStatus.FAILED
        return QualityStatus.WARNINGS if self.warnings else QualityStatus.OK

    @property
    def passed(self) -> bool:
        """No gate failed."""
        return not self.failed

    def reason(self) -> str:
        """The failed gates' messages as one line ("" when none failed)."""
        return "; ".join(g.message for g in self.failed)

    def to_dict(self) -> dict[str, Any]:
        """``{"status": "ok" | "warnings" | "failed", "warnings": [...], "failed": [...]}``."""
        return {"status": self.status.value, "warnings": [g.message for g in self.warnings],
                "failed": [g.message for g in self.failed]}


def distinct_rows(result: CalibrationResult) -> int:
    """The number of distinct (joints, distance, plane) rows among the samples in use."""
    samples = result.samples
    table = np.column_stack([samples.joints, samples.distances, samples.planes])[result.used]
    return int(len(np.unique(table, axis=0))) if len(table) else 0


def assess(result: CalibrationResult, profile: Profile | None = None) -> Quality:
    """Check a calibration against the quality gates (the module's table).

    Parameters
    ----------
    result : CalibrationResult
    profile : Profile, optional
        Whose ``[calibration] max_std_counts`` applies (default: the result's).

    Returns
    -------
    Quality
    """
    profile = result.profile if profile is None else profile
    failed: list[Gate] = []
    warnings: list[Gate] = []
    if not result.converged:
        failed.append(Gate(GateKind.NOT_CONVERGED, f"not converged: {result.reason}"))
    n_used, n_free, n_params = result.samples_used, int(result.free.sum()), len(result.free)
    if n_used < 2 * n_free:
        failed.append(Gate(GateKind.DEGREES_OF_FREEDOM,
                           f"{n_used} samples for {n_free} free parameters: at least {2 * n_free} are needed "
                           "(as many beyond the parameters as there are parameters) for a standard deviation "
                           "to mean something"))
    distinct = distinct_rows(result)
    if distinct < n_used:
        message = f"{n_used - distinct} of the {n_used} samples in use repeat another row exactly"
        if distinct < 2 * n_params:
            failed.append(Gate(GateKind.REPEATED_ROWS, f"{message}: {distinct} distinct rows cannot determine "
                                                       f"{n_params} parameters (at least {2 * n_params} needed)"))
        else:
            warnings.append(Gate(GateKind.REPEATED_ROWS, f"{message} (a file appended twice?)"))
    limit = profile.calibration.max_std_counts
    unidentifiable = {u.parameter.index: u for u in result.unidentifiable}
    std_counts = result.encoder_zero_std
    for p in result.layout.of_kind(ParameterKind.JOINT_OFFSET):
        j = int(p.joint or 0)
        if p.index in unidentifiable:
            warnings.append(Gate(GateKind.UNIDENTIFIABLE, unidentifiable[p.index].message()))
            continue
        std = float(std_counts[j - 1])
        if not np.isfinite(std):
            if n_used <= n_free:
                continue  # the degrees-of-freedom gate says it
            failed.append(Gate(GateKind.JOINT_STD, f"joint {j}: no standard deviation (no degrees of freedom)"))
        elif std > limit:
            unit = result.joint_unit
            # The limit is in counts; from angles the std is shown in their unit too (through the gain).
            angle = ("" if unit.to_si is None else
                     f" ({std / abs(float(result.profile.gain[j - 1])) / unit.to_si:.3g} {unit.key})")
            failed.append(Gate(GateKind.JOINT_STD, f"joint {j}: std {std:.3g} counts{angle} is above the limit of "
                                                   f"{limit:g} counts ([calibration] max_std_counts)"))
    rms_mm, _ = result.residual_stats()
    if rms_mm > RMS_WARNING_FACTOR * EXPECTED_NOISE_MM:
        warnings.append(Gate(GateKind.RESIDUAL_RMS,
                             f"residual rms {rms_mm:.3g} mm is above {RMS_WARNING_FACTOR:g} times the expected "
                             f"noise of {EXPECTED_NOISE_MM:g} mm: model error, or a disturbed cell"))
    condition = result.condition_number
    if not condition <= CONDITION_WARNING:
        warnings.append(Gate(GateKind.CONDITION_NUMBER,
                             f"condition number {condition:.3g} of the scaled Jacobian is above {CONDITION_WARNING:g}: "
                             "some parameters are barely determined (see their std)"))
    n_samples = len(result.used)
    outliers = n_samples - n_used
    if outliers > OUTLIER_SHARE_WARNING * n_samples:
        warnings.append(Gate(GateKind.OUTLIERS, f"{outliers} of {n_samples} samples eliminated as outliers"))
    return Quality(tuple(failed), tuple(warnings))


__all__ = ["CONDITION_WARNING", "EXPECTED_NOISE_MM", "OUTLIER_SHARE_WARNING",
           "RMS_WARNING_FACTOR", "Gate", "GateKind", "Quality", "QualityStatus", "assess", "distinct_rows"]
