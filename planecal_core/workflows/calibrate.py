"""Calibrate a sample file: ``planecal calibrate`` and the Optimize screen."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, fields, replace
from datetime import UTC, datetime
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..calibration import CalibrationResult, calibrate, solver_options
from ..errors import FitError, InputError
from ..files import dumps_json
from ..model import ParameterKind
from ..profile import ProvenanceSection, save_profile
from ..quality import Quality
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
    samples_sha256 : str or None
        SHA-256 (hex) of the sample file as it was read (None: read it when saving).
    """

    request: CalibrateRequest
    result: CalibrationResult
    samples_sha256: str | None = None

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
    def quality(self) -> Quality:
        """The quality gates' findings."""
        return self.result.quality

    @property
    def accepted(self) -> bool:
        """Converged and through every quality gate: the zero references may go into the controller."""
        return self.result.accepted

    def refusal(self) -> str:
        """Why the result is not accepted, as one line ("" when it is)."""
        if self.accepted:
            return ""
        return "result not accepted: " + (self.quality.reason() or self.reason)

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

    def to_json(self) -> str:
        """`to_dict` as JSON text, ``null`` for every number that is not finite."""
        return dumps_json(self.to_dict())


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
    digest = sha256_of(request.samples)
    return replace(fit_samples(request, load_samples(request.samples, request.profile)), samples_sha256=digest)


def sha256_of(path: Path) -> str:
    """SHA-256 (hex) of a file's bytes.

    Raises
    ------
    InputError
        The file cannot be read.
    """
    digest = hashlib.sha256()
    try:
        with open(path, "rb") as stream:
            for block in iter(lambda: stream.read(1 << 20), b""):
                digest.update(block)
    except OSError as exc:
        raise InputError(f"{path}: cannot read sample file: {exc.strerror or exc}") from None
    return digest.hexdigest()


def planecal_version() -> str:
    """The installed planecal's version ("unknown" when it is not installed)."""
    try:
        return version("planecal")
    except PackageNotFoundError:
        return "unknown"


def provenance(outcome: CalibrationOutcome) -> ProvenanceSection:
    """Where `outcome`'s calibrated profile comes from: its sample file and hash, the date, the fit's figures."""
    result = outcome.result
    joints = [int(p.joint or 0) for p in result.layout.of_kind(ParameterKind.JOINT_OFFSET)]
    std = result.encoder_zero_std
    with_std = [j for j in joints if np.isfinite(std[j - 1])]
    rms_mm, _ = result.residual_stats()
    return ProvenanceSection(
        samples=str(outcome.request.samples.resolve()),
        samples_sha256=outcome.samples_sha256 or sha256_of(outcome.request.samples),
        date=datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        planecal_version=planecal_version(),
        rms_mm=rms_mm if np.isfinite(rms_mm) else None,
        joints=tuple(with_std),
        std_counts=std[[j - 1 for j in with_std]],
        quality=result.quality.status.value,
        joint_unit=result.joint_unit.key,
    )


def check_save_target(path: str | Path, overwrite: bool = False) -> None:
    """Refuse, before any fit, a profile target that exists (without `overwrite`) or whose folder does not.

    Raises
    ------
    InputError
        Naming the file.
    """
    path = Path(path)
    if not path.parent.is_dir():
        raise InputError(f"{path}: cannot write profile: folder {path.parent} does not exist")
    if path.exists() and not overwrite:
        raise InputError(f"{path}: file exists (give --overwrite to replace it, a backup is kept; "
                         "or choose another name)")


def save_calibrated_profile(outcome: CalibrationOutcome, path: str | Path, *, overwrite: bool = False,
                            force: bool = False, create_folder: bool = False) -> Path | None:
    """Write the calibrated profile of an accepted outcome, with its ``[provenance]``.

    Parameters
    ----------
    outcome : CalibrationOutcome
    path : str or Path
    overwrite : bool
        Replace an existing file, keeping it as ``path.bak``.
    force : bool
        Save a result that is not accepted (not converged, or failing a
        quality gate); its provenance says ``quality = "failed"``.
    create_folder : bool
        Make the file's folder, and its parents, when it does not exist (the
        user's profile folder on a fresh machine); otherwise a missing folder
        is an error, as a mistyped one should be.

    Returns
    -------
    Path or None
        The backup of the file replaced, if any.

    Raises
    ------
    FitError
        The result is not accepted and `force` is not given: nothing is written.
    InputError
        The file exists (without `overwrite`), its folder cannot be made, or it cannot be written.
    """
    if not outcome.accepted and not force:
        raise FitError(f"profile not saved: {outcome.refusal()} (--force saves it anyway)")
    path = Path(path)
    if create_folder and not path.parent.is_dir():
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError(f"{path}: cannot write profile: cannot make folder {path.parent}: "
                             f"{exc.strerror or exc}") from None
    check_save_target(path, overwrite)
    profile = replace(outcome.result.calibrated_profile, provenance=provenance(outcome))
    return save_profile(profile, path, overwrite=overwrite, backup=True)


__all__ = ["CalibrateRequest", "CalibrationOutcome", "SolverOverrides", "calibrate_file", "check_save_target",
           "fit_samples", "outlier_threshold", "planecal_version", "provenance", "save_calibrated_profile",
           "sha256_of"]
