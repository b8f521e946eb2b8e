"""The calibration report: ``planecal report`` and the Optimize screen's report key (ctrl+b).

One `ReportRequest` makes one `Report`, whichever front end asks: the same
sections with the same figures for the same inputs and seed. The random
draws come from one generator seeded with ``seed``, in this order: the
subsets and the bootstrap, the hold-out split, the accuracy test, the gauge
block.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..analysis.accuracy import AccuracyTest, accuracy_test
from ..analysis.identifiability import Identifiability, identifiability_of_result
from ..analysis.report import report_data
from ..analysis.report import write_report as write_report_files
from ..analysis.subsets import SubsetAnalysis
from ..analysis.validation import (
    DEFAULT_TRAIN_SHARE,
    GaugeMeasurement,
    HoldoutResult,
    holdout_validation,
    place_gauge_block,
    simulate_gauge_block,
)
from ..errors import InputError
from ..model import joints_from_samples
from ..samples import load_samples
from ..truth import CellTruth, check_truth, load_truth
from .analyze import Progress, SubsetSpec, pool_of, run_subsets
from .calibrate import CalibrateRequest, CalibrationOutcome, fit_samples

#: The virtual gauge block's length by default, mm.
DEFAULT_GAUGE_LENGTH_MM = 100.0
#: Every fifth pose of the pool seeds the gauge block's inverse kinematics.
GAUGE_SEED_STRIDE = 5


@dataclass(frozen=True, eq=False)
class ReportRequest:
    """What the report holds.

    Attributes
    ----------
    calibration : CalibrateRequest
        The samples and their calibration.
    subsets : SubsetSpec or None
        The subset analysis and bootstrap (seed 9.3); None leaves it out.
    holdout : float, optional
        Validate on held-out samples, fitting on this share of them (seed 8.4).
    truth : Path or CellTruth, optional
        The simulated cell's truth, or its file: adds the ISO 9283 accuracy,
        the flange error grid and the gauge block.
    gauge_length_mm : float
        The virtual gauge block's length, with a truth.
    seed : int
    """

    calibration: CalibrateRequest
    subsets: SubsetSpec | None = SubsetSpec()
    holdout: float | None = None
    truth: Path | CellTruth | None = None
    gauge_length_mm: float = DEFAULT_GAUGE_LENGTH_MM
    seed: int = 0


@dataclass(frozen=True, eq=False)
class Report:
    """Every section of a calibration report, computed.

    Attributes
    ----------
    request : ReportRequest
    calibration : CalibrationOutcome
    identifiability : Identifiability
    subsets : SubsetAnalysis or None
    holdout : HoldoutResult or None
    accuracy : AccuracyTest or None
    gauge : mapping of str to GaugeMeasurement, or None
        The gauge block measured with the ``"before"`` (nominal) and
        ``"after"`` (calibrated) model.
    warnings : tuple of str
        The subset analysis's, and why a section was left out.
    """

    request: ReportRequest
    calibration: CalibrationOutcome
    identifiability: Identifiability
    subsets: SubsetAnalysis | None = None
    holdout: HoldoutResult | None = None
    accuracy: AccuracyTest | None = None
    gauge: Mapping[str, GaugeMeasurement] | None = None
    warnings: tuple[str, ...] = ()

    def sections(self) -> dict[str, Any]:
        """The sections as `planecal_core.analysis.report.report_data` takes them."""
        return {"identifiability": self.identifiability, "subsets": self.subsets, "holdout": self.holdout,
                "accuracy": self.accuracy, "gauge": None if self.gauge is None else dict(self.gauge)}

    def data(self) -> dict[str, Any]:
        """The report as one JSON-ready dict (what the JSON file holds)."""
        return report_data(self.calibration.result, **self.sections())


def holdout_for(outcome: CalibrationOutcome, share: float = DEFAULT_TRAIN_SHARE) -> float | None:
    """A hold-out share for a report that no one chose one for: `share`, or None for too few samples.

    The fit on the training share must determine the parameters well: it
    needs twice as many samples as parameters (as the smallest subset of
    `choose_subset_sizes`).
    """
    free = int(outcome.result.free.sum())
    return share if round(share * len(outcome.samples)) >= 2 * free else None


def _truth(request: ReportRequest) -> CellTruth | None:
    """The request's truth, loaded and checked against the profile."""
    truth = request.truth
    if truth is None:
        return None
    source = "truth"
    if not isinstance(truth, CellTruth):
        source, truth = str(truth), load_truth(truth)
    check_truth(truth, request.calibration.profile, source)
    return truth


def build_report(request: ReportRequest, calibrated: CalibrationOutcome | None = None,
                 progress: Progress | None = None) -> Report:
    """Calibrate (unless `calibrated` is the calibration of ``request.calibration``) and compute every section.

    Parameters
    ----------
    request : ReportRequest
    calibrated : CalibrationOutcome, optional
    progress : callable (done, total), optional
        Called after each subset or bootstrap calibration.

    Returns
    -------
    Report

    Raises
    ------
    InputError
        A sample or truth file that cannot be read, or a truth of another cell.
    FitError
        The calibration failed.
    """
    cal = request.calibration
    if calibrated is None:
        # The files are read before anything is fitted: a bad truth is named before a fit fails.
        samples = load_samples(cal.samples, cal.profile)
        truth = _truth(request)
        calibrated = fit_samples(cal, samples)
    else:
        truth = _truth(request)
    outcome = pool_of(calibrated, cal, "the calibration")
    result, profile = outcome.result, cal.profile
    rng = np.random.default_rng(request.seed)
    warnings: list[str] = []
    subsets = None
    if request.subsets is not None:
        subsets = run_subsets(outcome, request.subsets, rng, progress)
        warnings += subsets.warnings
    holdout = None
    if request.holdout is not None:
        holdout = holdout_validation(profile, outcome.samples, request.holdout, rng, cal.joints)
    accuracy = gauge = None
    if truth is not None:
        accuracy = accuracy_test(result, truth, rng=rng)
        samples = outcome.samples
        seeds = joints_from_samples(samples, profile)[result.used][::GAUGE_SEED_STRIDE]
        try:
            block = place_gauge_block(profile, accuracy.cube.centre, request.gauge_length_mm * 1e-3, seeds)
            gauge = {"before": simulate_gauge_block(profile, truth, block, seeds, rng),
                     "after": simulate_gauge_block(result.calibrated_profile, truth, block, seeds, rng)}
        except InputError as exc:
            warnings.append(f"{exc}; gauge block left out")
    return Report(request, outcome, identifiability_of_result(result), subsets, holdout, accuracy, gauge,
                  tuple(warnings))


def report_json_path(path: str | Path, json_path: str | Path | None = None) -> Path:
    """Where the JSON twin of the Markdown report `path` goes: `json_path`, or `path` with the suffix ``.json``."""
    return Path(path).with_suffix(".json") if json_path is None else Path(json_path)


def write_report(report: Report, path: str | Path, json_path: str | Path | None = None,
                 overwrite: bool = False) -> tuple[Path, Path]:
    """Write the Markdown report and its JSON twin, each whole (`planecal_core.files.atomic_write`).

    Parameters
    ----------
    report : Report
    path : str or Path
        The Markdown file.
    json_path : str or Path, optional
        Default: `path` with the suffix ``.json`` (`report_json_path`).
    overwrite : bool
        Replace existing files; without it an existing one is an error and
        neither file is written.

    Returns
    -------
    (Path, Path)
        The Markdown and the JSON file.

    Raises
    ------
    InputError
        A file that exists (without `overwrite`) or cannot be written.
    """
    path = Path(path)
    json_path = report_json_path(path, json_path)
    write_report_files(report.calibration.result, path, json_path=json_path, overwrite=overwrite,
                       **report.sections())
    return path, json_path


__all__ = ["DEFAULT_GAUGE_LENGTH_MM", "Report", "ReportRequest", "build_report", "holdout_for", "report_json_path",
           "write_report"]
