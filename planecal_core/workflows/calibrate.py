"""Calibrate a sample file: ``planecal calibrate`` and the Optimize screen."""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..calibration import CalibrationResult, calibrate, solver_options
from ..errors import FitError
from ..profile import save_profile
from ..report_text import calibration_tables
from ..samples import load_samples
from ..solver import SolverOptions

if TYPE_CHECKING:
    from ..profile import Profile
    from ..samples import SampleSet


@dataclass(frozen=True)
class SolverOverrides:
    """The solver options a user set; None leaves the base's (the profile's ``[calibration]``).

    The fields are `SolverOptions`'s, by name.
    """

    max_iterations: int | None = None
    improvement_limit: float | None = None
    outlier_sigma: float | None = None
    eliminate_outliers: bool | None = None

    def apply(self, base: SolverOptions) -> SolverOptions:
        """`base` with the options set here."""
        given = {f.name: getattr(self, f.name) for f in fields(self) if getattr(self, f.name) is not None}
        return replace(base, **given)

    @classmethod
    def with_threshold(cls, threshold: float, improvement_limit: float | None = None,
                       max_iterations: int | None = None) -> SolverOverrides:
        """The overrides of one outlier control where 0 means off (the Optimize screen's).

        A threshold of 0 turns elimination off and leaves the base's sigma; any
        other turns it on at that many standard deviations.
        """
        return cls(max_iterations=max_iterations, improvement_limit=improvement_limit,
                   outlier_sigma=threshold if threshold > 0 else None, eliminate_outliers=threshold > 0)


def outlier_threshold(options: SolverOptions) -> float:
    """The outlier control's value of `options`: their sigma, or 0 when elimination is off."""
    return options.outlier_sigma if options.eliminate_outliers else 0.0


@dataclass(frozen=True, eq=False)
class CalibrateRequest:
    """A sample file to calibrate.

    Attributes
    ----------
    profile : Profile
    samples : Path
        The sample file (text or ``.csv``).
    joints : tuple of int, optional
        1-based joints to calibrate (default: the profile's).
    options : SolverOptions, optional
        The solver's options before `overrides` (default: the profile's,
        `planecal_core.calibration.solver_options`).
    overrides : SolverOverrides
        What the user set.
    """

    profile: Profile
    samples: Path
    joints: tuple[int, ...] | None = None
    options: SolverOptions | None = None
    overrides: SolverOverrides = SolverOverrides()

    @property
    def solver_options(self) -> SolverOptions:
        """The options the fit runs with."""
        return self.overrides.apply(solver_options(self.profile) if self.options is None else self.options)


@dataclass(frozen=True, eq=False)
class CalibrationOutcome:
    """A calibrated sample file.

    Attributes
    ----------
    request : CalibrateRequest
    result : CalibrationResult
        The fit; ``result.samples`` holds every sample loaded.
    """

    request: CalibrateRequest
    result: CalibrationResult

    @property
    def samples(self) -> SampleSet:
        return self.result.samples

    @property
    def success(self) -> bool:
        return self.result.success

    @property
    def reason(self) -> str:
        """How the fit ended (converged, or why not)."""
        return self.result.reason

    @property
    def warnings(self) -> tuple[str, ...]:
        """The sample file's warnings and one per unidentifiable parameter."""
        return self.result.warnings

    def text(self) -> str:
        """The tables ``planecal calibrate`` prints: parameters, zero references, what is not identifiable."""
        return calibration_tables(self.result)

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of ``planecal calibrate --json``."""
        return self.result.to_dict()


def fit_samples(request: CalibrateRequest, samples: SampleSet) -> CalibrationOutcome:
    """Calibrate samples already loaded from ``request.samples``.

    Raises
    ------
    InputError
        A sample of a plane the profile lacks.
    FitError
        Samples that cannot be fitted.
    """
    result = calibrate(request.profile, samples, request.joints, options=request.solver_options)
    return CalibrationOutcome(request, result)


def calibrate_file(request: CalibrateRequest) -> CalibrationOutcome:
    """Load the request's sample file and calibrate it.

    An unsuccessful fit (the solver's `reason` says why) is an outcome, not
    an error: its tables still show where it stopped.

    Raises
    ------
    InputError
        A sample file that cannot be read.
    FitError
        Samples that cannot be fitted at all (too few, a beam pointing away from its plate).
    """
    return fit_samples(request, load_samples(request.samples, request.profile))


def save_calibrated_profile(outcome: CalibrationOutcome, path: str | Path) -> Path:
    """Write the calibrated profile of a successful outcome.

    Returns
    -------
    Path

    Raises
    ------
    FitError
        The fit did not succeed: there is nothing to save.
    InputError
        The file cannot be written.
    """
    if not outcome.success:
        raise FitError(f"nothing to save: {outcome.reason}")
    save_profile(outcome.result.calibrated_profile, path)
    return Path(path)


__all__ = ["CalibrateRequest", "CalibrationOutcome", "SolverOverrides", "calibrate_file", "fit_samples",
           "outlier_threshold", "save_calibrated_profile"]
