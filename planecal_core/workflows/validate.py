"""Validate a calibrated profile on new samples: ``planecal validate``.

The robot's parameters (the encoder model's zero, gain and coupling, the DH
table) are held at the profile's. Each sample's measurement is predicted
and compared with the reading; the statistics of the errors say how well
the calibration carries to data it was not fitted to.

A new set-up of the cell (a plate moved, a sensor remounted) changes
parameters that are not the robot's. ``refit`` first fits only those
nuisance parameters to the new samples, with the robot held, and then
predicts: a calibration that is right leaves errors at the noise level.

What a measurement is depends on the sensor's kind
(`planecal_core.measurement.MeasurementKind`) and its model: a laser's error
is the distance along the beam, measured minus predicted; a probe's the
signed distance of its tip to the plate it touched.
"""

from __future__ import annotations

from collections.abc import Callable, Collection
from dataclasses import asdict, dataclass
from enum import Enum
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import least_squares

from ..analysis.validation import ErrorStats
from ..errors import FitError, InputError, ModelError
from ..measurement import MeasurementKind
from ..model import ParameterKind, ParameterLayout, SystemModel, actuators_from_samples
from ..samples import load_samples
from ..solver import Linearization, Unidentifiable, find_unidentifiable
from .options import OptionError

if TYPE_CHECKING:
    from ..profile import Profile
    from ..samples import SampleSet

#: Function evaluations the nuisance fit may take before it is reported as not converged.
REFIT_MAX_EVALUATIONS = 200
#: Relative tolerances of the nuisance fit (cost, step): far below the readings' noise.
REFIT_TOLERANCE = 1e-12


class Nuisance(Enum):
    """A group of parameters that is the set-up's, not the robot's, which ``--refit`` may fit.

    Each member carries its `key` (the option's word) and the parameter
    kinds it frees.
    """

    PLANES = ("planes", (ParameterKind.PLANE,))
    SENSOR = ("sensor", (ParameterKind.SENSOR_ORIGIN, ParameterKind.SENSOR_ANGLE, ParameterKind.PROBE_TIP))

    def __init__(self, key: str, kinds: tuple[ParameterKind, ...]) -> None:
        self.key = key
        self.kinds = kinds


#: Nuisance groups issue 10 names that the model does not have yet, and why.
NOT_YET = {"base": "the base frame is not in the model yet"}


def measurement_kind(profile: Profile) -> MeasurementKind:
    """The kind of the profile's sensor (``[sensor] kind``)."""
    return profile.measurement_kind


def refit_groups(text: str) -> frozenset[Nuisance]:
    """``planes,sensor`` as the nuisance groups to refit (the ``--refit`` option).

    Raises
    ------
    OptionError
        An empty list or a word that is not a group, naming the allowed ones.
    """
    allowed = ", ".join(n.key for n in Nuisance)
    by_key = {n.key: n for n in Nuisance}
    words = [w.strip().lower() for w in text.split(",")]
    groups = set()
    for word in words:
        if word in NOT_YET:
            raise OptionError(f"{word}: {NOT_YET[word]}; expected a comma-separated list of {allowed}")
        if word not in by_key:
            raise OptionError(f"expected a comma-separated list of {allowed}, got {text!r}")
        groups.add(by_key[word])
    return frozenset(groups)


@dataclass(frozen=True)
class ErrorSummary(ErrorStats):
    """`ErrorStats` of a set of samples (count, rms, max_abs, mean, std; mm) with their mean absolute error.

    Attributes
    ----------
    mean_abs : float
        mm.
    """

    mean_abs: float = 0.0

    @classmethod
    def of(cls, errors: ArrayLike) -> ErrorSummary:
        """The summary of errors in m, shape (n,), n > 0."""
        e = np.asarray(errors, dtype=float)
        return cls(**asdict(ErrorStats.of(e)), mean_abs=float(np.mean(np.abs(e))) * 1e3)

    def to_dict(self) -> dict[str, Any]:
        return super().to_dict() | {"mean_abs_mm": self.mean_abs}


@dataclass(frozen=True, eq=False)
class Refit:
    """The fit of the nuisance parameters to the new samples, the robot held.

    Attributes
    ----------
    groups : frozenset of Nuisance
    layout : ParameterLayout
        Of the held model (no joint offsets).
    initial, parameters : ndarray, shape (layout.size,)
        The profile's values and the refitted ones.
    free : ndarray, shape (layout.size,), bool
        The parameters fitted.
    std : ndarray, shape (layout.size,)
        1-sigma of the fitted parameters (0 where not fitted); NaN when the
        samples leave no degree of freedom.
    held : tuple of Unidentifiable
        Parameters of the groups the samples cannot determine, left at the
        profile's values.
    before : ErrorSummary
        The errors before the refit.
    evaluations : int
    """

    groups: frozenset[Nuisance]
    layout: ParameterLayout
    initial: NDArray[np.float64]
    parameters: NDArray[np.float64]
    free: NDArray[np.bool_]
    std: NDArray[np.float64]
    held: tuple[Unidentifiable, ...]
    before: ErrorSummary
    evaluations: int

    def to_dict(self) -> dict[str, Any]:
        return {
            "what": sorted(g.key for g in self.groups),
            "evaluations": self.evaluations,
            "parameters": [
                {"name": p.name, "unit": p.unit, "initial": float(self.initial[p.index]) * p.display_scale,
                 "value": float(self.parameters[p.index]) * p.display_scale,
                 "std": float(self.std[p.index]) * p.display_scale}
                for p in self.layout.parameters if self.free[p.index]
            ],
            "held": [u.message() for u in self.held],
            "before": self.before.to_dict(),
        }


@dataclass(frozen=True, eq=False)
class Validation:
    """A calibrated profile's errors on new samples.

    Attributes
    ----------
    profile : Profile
    samples : SampleSet
        Every sample predicted (bad reads are not in it: ``samples.bad_reads``).
    kind : MeasurementKind
    residuals : ndarray, shape (n_samples,)
        Measured minus predicted, m (for the laser: distance along the beam).
    summary : ErrorSummary
    refit : Refit or None
    """

    profile: Profile
    samples: SampleSet
    kind: MeasurementKind
    residuals: NDArray[np.float64]
    summary: ErrorSummary
    refit: Refit | None

    @property
    def warnings(self) -> tuple[str, ...]:
        """The sample file's (rows excluded) and the refit's (parameters held)."""
        held = () if self.refit is None else tuple(u.message() for u in self.refit.held)
        return tuple(self.samples.warnings) + held

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of ``planecal validate --json``."""
        s = self.summary
        return {
            "profile": None if self.profile.path is None else str(self.profile.path),
            "samples": None if self.samples.path is None else str(self.samples.path),
            "kind": self.kind.key,
            "residual": self.kind.residual,
            "rows": s.count,
            "bad_reads": self.samples.bad_reads,
            "rms_mm": s.rms,
            "mean_abs_mm": s.mean_abs,
            "max_abs_mm": s.max_abs,
            "mean_mm": s.mean,
            "residuals_mm": (self.residuals * 1e3).tolist(),
            "data_rows": self.samples.rows.tolist(),
            "refit": None if self.refit is None else self.refit.to_dict(),
            "warnings": list(self.warnings),
        }

    def text(self) -> str:
        """The summary ``planecal validate`` prints."""
        s = self.summary
        lines = [f"{s.count} samples of {self.samples.path or 'the set'} predicted with "
                 f"{self.profile.path or 'the profile'}"
                 f" ({self.kind.key}: {self.kind.residual}); {self.samples.bad_reads} bad reads skipped"]
        if self.refit is not None:
            b = self.refit.before
            lines.append(f"before the refit of {', '.join(sorted(g.key for g in self.refit.groups))}: "
                         f"rms {b.rms:.4f} mm, mean abs {b.mean_abs:.4f} mm, max abs {b.max_abs:.4f} mm")
            for p in self.refit.layout.parameters:
                if self.refit.free[p.index]:
                    k = p.display_scale
                    std = self.refit.std[p.index] * k
                    lines.append(f"  {p.name:<16} {self.refit.initial[p.index] * k:12.6f} -> "
                                 f"{self.refit.parameters[p.index] * k:12.6f} "
                                 f"+- {f'{std:.2g}' if np.isfinite(std) else 'n/a (no degree of freedom)'} {p.unit}")
        lines.append(f"rms {s.rms:.4f} mm, mean abs {s.mean_abs:.4f} mm, max abs {s.max_abs:.4f} mm, "
                     f"mean {s.mean:+.4f} mm")
        return "\n".join(lines)


@dataclass(frozen=True, eq=False)
class ValidateRequest:
    """Samples to validate a profile on.

    Attributes
    ----------
    profile : Profile
        The calibrated profile; its robot is held.
    samples : Path
        The sample file (text or ``.csv``).
    refit : frozenset of Nuisance
        Groups to fit before predicting (none: predict with the profile's).
    """

    profile: Profile
    samples: Path
    refit: frozenset[Nuisance] = frozenset()


def _held_model(profile: Profile) -> SystemModel:
    """The profile's model with no joint offset free: the robot is the profile's."""
    layout = ParameterLayout((), len(profile.planes), profile.measurement_kind)
    return SystemModel.of(profile.dh, profile.coupling, layout, profile.base)


def _residuals(model: SystemModel, x: NDArray[np.float64], actuators: NDArray[np.float64],
               samples: SampleSet) -> NDArray[np.float64]:
    """Measured minus predicted, m, shape (n_samples,): a laser's distance error, or minus a probe tip's
    distance to its plate (measured 0); NaN where the model cannot predict (a beam that misses its plate)."""
    predicted = model.distances(x, actuators, samples.planes)
    return np.where(model.reachable(predicted), samples.distances - predicted, np.nan)


def _jacobian(model: SystemModel, x: NDArray[np.float64], actuators: NDArray[np.float64],
              samples: SampleSet) -> NDArray[np.float64]:
    """Jacobian of `_residuals` in every parameter, shape (n_samples, layout.size)."""
    # Residuals are measured minus predicted: their Jacobian is minus the model's.
    return -model.jacobian(x, model.state(x, actuators, samples.planes), samples.planes)


@dataclass(frozen=True)
class _Predictor:
    """A measurement kind's errors and their Jacobian, each ``(model, x, actuators, samples) -> array``."""

    residuals: Callable[[SystemModel, NDArray[np.float64], NDArray[np.float64], SampleSet], NDArray[np.float64]]
    jacobian: Callable[[SystemModel, NDArray[np.float64], NDArray[np.float64], SampleSet], NDArray[np.float64]]


def _check_predictable(residuals: NDArray[np.float64], samples: SampleSet) -> None:
    """Raise when the model cannot predict a sample (a beam that does not meet its plate)."""
    bad = ~np.isfinite(residuals)
    if bad.any():
        i = int(np.argmax(bad))
        raise ModelError(f"{samples.path}: data row {samples.rows[i]}: the profile cannot predict its reading of "
                         f"plate {samples.planes[i] + 1} ({int(bad.sum())} row(s) in all); the profile does not "
                         "describe this set-up")


def _refit(predictor: _Predictor, model: SystemModel, x0: NDArray[np.float64], actuators: NDArray[np.float64],
           samples: SampleSet, groups: Collection[Nuisance], before: ErrorSummary) -> Refit:
    """Fit the parameters of `groups` to the samples, everything else held.

    Plates no sample measures stay as they are; parameters the samples
    cannot determine are held and named (`find_unidentifiable`).

    Raises
    ------
    FitError
        Too few samples for the free parameters, or a fit that does not converge.
    """
    lay = model.layout
    kinds = {kind for g in groups for kind in g.kinds}
    measured = set(samples.planes.tolist())
    free = np.array([p.kind in kinds and (p.plane is None or p.plane in measured) for p in lay.parameters])
    J = predictor.jacobian(model, x0, actuators, samples)
    identifiable, held = find_unidentifiable(J[:, free], [p for p in lay.parameters if free[p.index]],
                                             prefer=kinds)
    free[np.flatnonzero(free)[~identifiable]] = False
    n_free = int(free.sum())
    if n_free == 0:
        raise FitError(f"{samples.path}: nothing of {', '.join(sorted(g.key for g in groups))} can be refitted "
                       "from these samples")
    if n_free > len(samples):
        raise FitError(f"{samples.path}: {len(samples)} samples cannot determine the {n_free} parameters to refit")

    def embed(z: NDArray[np.float64]) -> NDArray[np.float64]:
        x = x0.copy()
        x[free] = z
        return x

    def residuals(z: NDArray[np.float64]) -> NDArray[np.float64]:
        return predictor.residuals(model, embed(z), actuators, samples)

    def jacobian(z: NDArray[np.float64]) -> NDArray[np.float64]:
        return predictor.jacobian(model, embed(z), actuators, samples)[:, free]

    solution = least_squares(residuals, x0[free], jac=jacobian, x_scale="jac", ftol=REFIT_TOLERANCE,
                             xtol=REFIT_TOLERANCE, gtol=REFIT_TOLERANCE, max_nfev=REFIT_MAX_EVALUATIONS)
    if solution.status <= 0 or not np.all(np.isfinite(solution.fun)):
        raise FitError(f"{samples.path}: the refit of {', '.join(sorted(g.key for g in groups))} did not converge "
                       f"({solution.message})")
    x = embed(solution.x)
    r = residuals(solution.x)
    dof = len(r) - n_free
    lin = Linearization.at(predictor.jacobian(model, x, actuators, samples), r, free,
                           variance=float(r @ r) / dof if dof > 0 else float("nan"))
    return Refit(frozenset(groups), lay, x0, x, free, lin.std, held, before, int(solution.nfev))


def validate_samples(request: ValidateRequest, samples: SampleSet) -> Validation:
    """Validate the request's profile on samples already loaded from ``request.samples``.

    Raises
    ------
    InputError
        No sample to validate with.
    ModelError
        A beam of the profile that does not meet its plate.
    FitError
        A refit that cannot be made or does not converge.
    """
    profile = request.profile
    if len(samples) == 0:
        raise InputError(f"{samples.path}: no valid samples to validate with")
    kind = measurement_kind(profile)
    predictor = _PREDICTORS[kind]
    model = _held_model(profile)
    x = model.initial_parameters(profile)
    actuators = actuators_from_samples(samples, profile)
    residuals = predictor.residuals(model, x, actuators, samples)
    _check_predictable(residuals, samples)
    refit = None
    if request.refit:
        refit = _refit(predictor, model, x, actuators, samples, request.refit, ErrorSummary.of(residuals))
        residuals = predictor.residuals(model, refit.parameters, actuators, samples)
    return Validation(profile, samples, kind, residuals, ErrorSummary.of(residuals), refit)


def validate_file(request: ValidateRequest) -> Validation:
    """Load the request's sample file and validate the profile on it; see `validate_samples`.

    Raises
    ------
    InputError
        A sample file that cannot be read, or a plate the profile lacks.
    """
    return validate_samples(request, load_samples(request.samples, request.profile))


#: Every kind's errors come from its model (`planecal_core.model.MODELS`).
_PREDICTORS = {kind: _Predictor(_residuals, _jacobian) for kind in MeasurementKind}

__all__ = ["NOT_YET", "ErrorSummary", "MeasurementKind", "Nuisance", "Refit", "ValidateRequest", "Validation",
           "measurement_kind", "refit_groups", "validate_file", "validate_samples"]
