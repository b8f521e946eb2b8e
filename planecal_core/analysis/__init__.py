"""Can the offsets be trusted? Statistics, identifiability, planning, validation, reports.

The API for the CLI and the TUI's Analysis screen (all results are
dataclasses with ``to_dict()`` for JSON)::

    from planecal_core.analysis import (
        identifiability, identifiability_of_result, subset_analysis,
        holdout_validation, write_report,
    )

    result = calibrate(profile, samples)

    # Predicted precision of the poses (measured or planned), before or after
    # readings; .joints[i].std_rad / .std_counts / .std_flange_mm,
    # .recommendations (list of str), .summary_lines()
    ident = identifiability_of_result(result)
    ident = identifiability(profile, counts, planes, noise=1e-5)

    # Seed 9.3's result analysis: .rows[k].size / .mean / .std / .min / .max /
    # .predicted_std / .expected_spread (arrays over .names), .bootstrap,
    # .warnings, .joint_table_lines(); for the plot of spread against size:
    # sizes, std, predicted = analysis.joint_spread_by_size()
    analysis = subset_analysis(profile, samples, sizes=(30, 50, 100, 150), repeats=10,
                               rng=np.random.default_rng(0), bootstrap=200, result=result)

    # Seed 8.4: fit on part, model error on the rest, before and after.
    holdout = holdout_validation(profile, samples, train=50, rng=np.random.default_rng(0))

    # The Markdown report and its JSON twin (returns the JSON-ready dict).
    write_report(result, "report.md", json_path="report.json", subsets=analysis, holdout=holdout)

    # Planned poses from candidates (counts (n, 6), 0-based plane per pose;
    # planecal_core.samples.load_poses reads a pose or sample file, save_poses
    # writes the plan for planecal_core.sampling's "poses" plans).
    plan = plan_poses(profile, counts, planes, 50)        # .index, .counts, .identifiability

    # On a simulated cell (truth = planecal_core.truth.load_truth("truth.json"),
    # or a simulated cell's .truth): ISO 9283 AP_p / AD_p and flange grid,
    # gauge block, planned-vs-random spread.
    accuracy = accuracy_test(result, truth)                # .before / .after (.ap, .ad_max)

Subset fits are the slow part (about 2 ms each): run them in a worker.
"""

from .accuracy import AccuracyTest, IsoCube, PoseAccuracy, accuracy_test, pose_accuracy
from .identifiability import Identifiability, JointPrecision, identifiability, identifiability_of_result
from .planning import DesignComparison, PosePlan, compare_designs, plan_poses
from .report import render_markdown, report_data, write_report
from .subsets import Bootstrap, SubsetAnalysis, SubsetRow, subset_analysis
from .validation import (
    GaugeBlock,
    GaugeMeasurement,
    HoldoutResult,
    holdout_validation,
    measure_gauge_block,
    place_gauge_block,
    simulate_gauge_block,
)

__all__ = [
    "AccuracyTest",
    "Bootstrap",
    "DesignComparison",
    "PosePlan",
    "compare_designs",
    "plan_poses",
    "render_markdown",
    "report_data",
    "write_report",
    "GaugeBlock",
    "GaugeMeasurement",
    "HoldoutResult",
    "PoseAccuracy",
    "IsoCube",
    "accuracy_test",
    "holdout_validation",
    "measure_gauge_block",
    "place_gauge_block",
    "pose_accuracy",
    "simulate_gauge_block",
    "Identifiability",
    "JointPrecision",
    "SubsetAnalysis",
    "SubsetRow",
    "identifiability",
    "identifiability_of_result",
    "subset_analysis",
]
