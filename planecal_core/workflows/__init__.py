"""The workflows the command line and the terminal application both run.

Each takes a frozen request and returns a typed outcome; the front ends only
read options into a request and show the outcome. Nothing here prints or
draws::

    from planecal_core.workflows import (AnalyzeRequest, CalibrateRequest, PoseRequest, ReportRequest,
                                         SamplingRequest, SolverOverrides, SubsetSpec, analyze, build_report,
                                         calibrate_file, open_profile, start_sampling, write_report)

    profile = open_profile("nachi_mc70")                  # a packaged name or a path
    request = CalibrateRequest(profile, Path("run.txt"), overrides=SolverOverrides(max_iterations=30))
    outcome = calibrate_file(request)      # .result, .success, .warnings, .text(), .to_dict()
    save_calibrated_profile(outcome, "calibrated.toml")

    analysis = analyze(AnalyzeRequest(request, SubsetSpec(sizes=None)), calibrated=outcome)
    analysis.text(), analysis.to_dict()    # identifiability, subset spread, bootstrap

    report = build_report(ReportRequest(request, holdout=0.3, truth=Path("truth.json")), calibrated=outcome)
    write_report(report, "report.md")      # and report.json

    session = start_sampling(SamplingRequest(profile, CellSpec.parse("sim:7"), Path("new.txt"),
                                             PoseRequest(count=30)))
    session.join(); session.outcome()

``calibrated=`` passes a calibration already made from the same request, so
that a screen's result is reported without fitting it again. The sizes of
a subset analysis left to the workflow (``SubsetSpec(sizes=None)``) are
`choose_subset_sizes` of the pool. `options` holds the option parsers both
front ends read their fields with; errors are `PlanecalError`\\s whose
`exit_code` the command line returns.
"""

from __future__ import annotations

from pathlib import Path

from ..profile import Profile, load_profile
from ..profile_search import find_profile
from .analyze import DEFAULT_BOOTSTRAP, Analysis, AnalyzeRequest, Progress, SubsetSpec, analyze, choose_subset_sizes
from .calibrate import (
    CalibrateRequest,
    CalibrationOutcome,
    SolverOverrides,
    calibrate_file,
    fit_samples,
    outlier_threshold,
    save_calibrated_profile,
)
from .compensate import CompensateRequest, Compensation, compensate_file, write_corrected
from .planning import PlannedPoses, PlanRequest, plan_candidates
from .report import (
    DEFAULT_GAUGE_LENGTH_MM,
    Report,
    ReportRequest,
    build_report,
    holdout_for,
    report_json_path,
    write_report,
)
from .sampling import (
    MOTION,
    PLATE_LOSS_WARNING,
    SAFETY,
    CheckedPoses,
    PlateTally,
    PoseRequest,
    SamplingCheck,
    SamplingOutcome,
    SamplingRequest,
    SamplingSession,
    SessionEvent,
    SessionEventKind,
    SessionPhase,
    SessionSnapshot,
    check_poses,
    check_sampling,
    drain,
    plan_move,
    plan_samples,
    plate_tallies,
    simulated_truth,
    skipped_poses,
    start_sampling,
)
from .validate import Nuisance, ValidateRequest, Validation, refit_groups, validate_file


def open_profile(name_or_path: str | Path) -> Profile:
    """Load a profile named by its path or by its packaged name (``nachi_mc70``).

    Raises
    ------
    InputError
        No such file and no profile of that name, or a profile that cannot be loaded.
    """
    return load_profile(find_profile(name_or_path))


__all__ = [
    "PlanRequest", "PlannedPoses", "plan_candidates",
    "CompensateRequest", "Compensation", "Nuisance", "ValidateRequest", "Validation", "compensate_file",
    "refit_groups", "validate_file", "write_corrected",
    "DEFAULT_BOOTSTRAP",
    "DEFAULT_GAUGE_LENGTH_MM",
    "MOTION",
    "PLATE_LOSS_WARNING",
    "SAFETY",
    "Analysis",
    "AnalyzeRequest",
    "CalibrateRequest",
    "CalibrationOutcome",
    "CheckedPoses",
    "PlateTally",
    "PoseRequest",
    "Progress",
    "Report",
    "ReportRequest",
    "SamplingCheck",
    "SamplingOutcome",
    "SamplingRequest",
    "SamplingSession",
    "SessionEvent",
    "SessionEventKind",
    "SessionPhase",
    "SessionSnapshot",
    "SolverOverrides",
    "SubsetSpec",
    "analyze",
    "build_report",
    "calibrate_file",
    "check_poses",
    "check_sampling",
    "choose_subset_sizes",
    "drain",
    "fit_samples",
    "holdout_for",
    "open_profile",
    "outlier_threshold",
    "plan_move",
    "plan_samples",
    "plate_tallies",
    "report_json_path",
    "save_calibrated_profile",
    "simulated_truth",
    "skipped_poses",
    "start_sampling",
    "write_report",
]
