"""Can the offsets be trusted? ``planecal analyze`` and the Analysis screen (seed 9.3)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..analysis.identifiability import Identifiability, identifiability_of_result
from ..analysis.subsets import DEFAULT_REPEATS, SubsetAnalysis, subset_analysis
from ..errors import FitError
from .calibrate import CalibrateRequest, CalibrationOutcome, calibrate_file

#: Bootstrap resamples of the pool by default.
DEFAULT_BOOTSTRAP = 200
#: Subset sizes chosen from the data: at most this many.
MOST_SIZES = 4
#: ... up to this share of the pool (a size equal to the pool has no spread at all).
LARGEST_SHARE = 0.8

#: A progress callback: (calibrations done, calibrations in all).
Progress = Callable[[int, int], None]


def choose_subset_sizes(pool: int, n_params: int, most: int = MOST_SIZES) -> tuple[int, ...]:
    """Subset sizes for a pool: at most `most`, evenly spread, strictly below the pool.

    From twice the parameters (a fit of fewer barely determines them) up to
    `LARGEST_SHARE` of the pool; a pool too small for that gets sizes from
    two more samples than parameters up to one less than the pool.

    Parameters
    ----------
    pool : int
        Samples in use.
    n_params : int
        Parameters the fits determine.
    most : int

    Returns
    -------
    tuple of int
        Ascending; empty when no subset smaller than the pool can determine the parameters.
    """
    low, high = 2 * n_params, min(pool - 1, int(LARGEST_SHARE * pool))
    if high < low:
        low, high = n_params + 2, pool - 1
    if high < low:
        return ()
    return tuple(sorted({int(s) for s in np.rint(np.linspace(low, high, min(most, high - low + 1)))}))


@dataclass(frozen=True)
class SubsetSpec:
    """The subset analysis asked for.

    Attributes
    ----------
    sizes : tuple of int, optional
        Subset sizes; None: `choose_subset_sizes` of the pool.
    repeats : int
        Subsets per size.
    bootstrap : int
        Bootstrap resamples of the pool (0 for none).
    """

    sizes: tuple[int, ...] | None = None
    repeats: int = DEFAULT_REPEATS
    bootstrap: int = DEFAULT_BOOTSTRAP


def run_subsets(outcome: CalibrationOutcome, spec: SubsetSpec, rng: np.random.Generator,
                progress: Progress | None = None) -> SubsetAnalysis:
    """The subset analysis of a calibrated pool (`planecal_core.analysis.subset_analysis`).

    Raises
    ------
    FitError
        Every bootstrap calibration failed.
    """
    result = outcome.result
    sizes = spec.sizes
    if sizes is None:
        sizes = choose_subset_sizes(result.samples_used, int(result.free.sum()))
    analysis = subset_analysis(result.profile, result.samples, sizes, spec.repeats, rng, result=result,
                               bootstrap=spec.bootstrap, progress=progress)
    if sizes:
        return analysis
    return replace(analysis, warnings=[*analysis.warnings, f"the pool of {result.samples_used} samples is too small "
                                       f"for subsets that determine {int(result.free.sum())} parameters"])


def pool_of(outcome: CalibrationOutcome | None, request: CalibrateRequest, what: str) -> CalibrationOutcome:
    """`outcome` (made from `request`), or `request` calibrated; it must have succeeded.

    Raises
    ------
    ValueError
        `outcome` was not made from `request`.
    InputError
        A sample file that cannot be read.
    FitError
        The calibration failed; the message names `what` failed.
    """
    if outcome is not None and outcome.request is not request:
        raise ValueError("the calibration given was made from another request")
    outcome = calibrate_file(request) if outcome is None else outcome
    if not outcome.success:
        raise FitError(f"{what} failed: {outcome.reason}")
    return outcome


@dataclass(frozen=True, eq=False)
class AnalyzeRequest:
    """A pool of samples to analyse.

    Attributes
    ----------
    calibration : CalibrateRequest
        The pool and its calibration.
    subsets : SubsetSpec
    seed : int
        Seeds the subsets and the bootstrap.
    """

    calibration: CalibrateRequest
    subsets: SubsetSpec = SubsetSpec()
    seed: int = 0


@dataclass(frozen=True, eq=False)
class Analysis:
    """The analysis of a pool: identifiability, subset spread, bootstrap.

    Attributes
    ----------
    request : AnalyzeRequest
    calibration : CalibrationOutcome
        The pool's calibration.
    identifiability : Identifiability
    subsets : SubsetAnalysis
        ``subsets.bootstrap`` holds the bootstrap, when asked for.
    """

    request: AnalyzeRequest
    calibration: CalibrationOutcome
    identifiability: Identifiability
    subsets: SubsetAnalysis

    @property
    def warnings(self) -> tuple[str, ...]:
        """The calibration's, then the subset analysis's."""
        return self.calibration.warnings + tuple(self.subsets.warnings)

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of ``planecal analyze --json``."""
        return {"identifiability": self.identifiability.to_dict(), "subsets": self.subsets.to_dict()}

    def text(self) -> str:
        """What ``planecal analyze`` prints: pool, identifiability, the subset table, the bootstrap."""
        a = self.subsets
        lines = [f"pool: {a.pool_size} samples, model error rms {self.calibration.result.residual_stats()[0]:.4f} mm",
                 "", "identifiability (predicted from the pool's poses):", *self.identifiability.summary_lines(),
                 "", f"subset analysis of the joint offsets' corrections, mrad ({self.request.subsets.repeats} "
                 "subsets per size):", *a.joint_table_lines()]
        if a.bootstrap is not None:
            b = a.bootstrap
            # Zero counts mean nothing to a controller that reports joint angles: not shown for a file of angles.
            counts = not self.calibration.result.joint_unit.is_angle
            lines += ["", f"bootstrap {b.confidence:.0%} intervals ({b.resamples} resamples of the pool):",
                      f"{'joint':<7}{'low mrad':>10}{'high mrad':>11}" + (f"{'zero counts':>26}" if counts else "")]
            lines += [f"q{j:<6}{b.low[i] * 1e3:>10.4f}{b.high[i] * 1e3:>11.4f}"
                      + (f"{b.low_counts[i]:>14.1f} .. {b.high_counts[i]:.1f}" if counts else "")
                      for i, j in enumerate(b.joints)]
        return "\n".join(lines)


def analyze(request: AnalyzeRequest, calibrated: CalibrationOutcome | None = None,
            progress: Progress | None = None) -> Analysis:
    """Calibrate the pool (unless `calibrated` is its calibration) and analyse it.

    Parameters
    ----------
    request : AnalyzeRequest
    calibrated : CalibrationOutcome, optional
        ``calibrate_file(request.calibration)``, when already made.
    progress : callable (done, total), optional
        Called after each subset or bootstrap calibration (from the caller's thread).

    Returns
    -------
    Analysis

    Raises
    ------
    InputError
        A sample file that cannot be read.
    FitError
        The pool's calibration failed.
    """
    outcome = pool_of(calibrated, request.calibration, "the pool's calibration")
    subsets = run_subsets(outcome, request.subsets, np.random.default_rng(request.seed), progress)
    return Analysis(request, outcome, identifiability_of_result(outcome.result), subsets)


__all__ = ["DEFAULT_BOOTSTRAP", "Analysis", "AnalyzeRequest", "Progress", "SubsetSpec", "analyze",
           "choose_subset_sizes", "pool_of", "run_subsets"]
