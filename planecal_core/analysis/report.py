"""The calibration report: Markdown for people, the same data as JSON for tools.

`report_data` gathers everything into one JSON-ready dict; `render_markdown`
writes it out; `write_report` does both to files. Sections that were not
computed (subset analysis, validation) are left out, not faked.
"""

from __future__ import annotations

from collections.abc import Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from ..errors import InputError
from ..files import atomic_write, dumps_json
from ..model import ParameterKind
from ..report_text import histogram_counts, offset_rows, parameter_rows, zero_rows
from .identifiability import Identifiability, identifiability_of_result

if TYPE_CHECKING:
    from ..calibration import CalibrationResult
    from .accuracy import AccuracyTest
    from .subsets import SubsetAnalysis
    from .validation import GaugeMeasurement, HoldoutResult

BAR_WIDTH = 40


def text_histogram(values_mm: ArrayLike, bins: int = 12) -> list[str]:
    """A histogram as text lines: ``[lo, hi) mm  count  ####``."""
    counts, edges = histogram_counts(values_mm, bins)
    top = max(int(counts.max()), 1)
    return [f"{edges[i]:>+10.4f} .. {edges[i + 1]:>+10.4f} mm {int(c):>5}  {'#' * int(round(c / top * BAR_WIDTH))}"
            for i, c in enumerate(counts)]


def text_bars(labels: Sequence[str], values: ArrayLike, unit: str) -> list[str]:
    """Horizontal bars on a log scale (errors span decades), one per label."""
    values = np.asarray(values, dtype=float)
    positive = values[values > 0]
    lo = np.log10(positive.min()) if len(positive) else 0.0
    hi = np.log10(positive.max()) if len(positive) else 1.0
    span = max(hi - lo, 1e-9)
    lines = []
    for label, v in zip(labels, values):
        n = int(round((np.log10(v) - lo) / span * (BAR_WIDTH - 1))) + 1 if v > 0 else 0
        lines.append(f"{label:>6} {v:>12.5f} {unit} {'#' * n}")
    return lines


def report_data(result: CalibrationResult, identifiability: Identifiability | None = None,
                subsets: SubsetAnalysis | None = None, holdout: HoldoutResult | None = None,
                accuracy: AccuracyTest | None = None,
                gauge: dict[str, GaugeMeasurement] | None = None) -> dict[str, Any]:
    """Everything the report says, as one JSON-ready dict.

    Parameters
    ----------
    result : CalibrationResult
    identifiability : Identifiability, optional
        Default: computed from the result.
    subsets : SubsetAnalysis, optional
    holdout : HoldoutResult, optional
    accuracy : AccuracyTest, optional
        Simulated cell only.
    gauge : dict of str to GaugeMeasurement, optional
        E.g. ``{"before": ..., "after": ...}``.

    Returns
    -------
    dict
    """
    identifiability = identifiability_of_result(result) if identifiability is None else identifiability
    samples = result.samples
    calibration = result.to_dict()
    calibration["parameter_table"] = [
        {"name": n, "unit": u, "initial": i, "updated": v, "correction": c, "std": s}
        for n, u, i, v, c, s in parameter_rows(result)
    ]
    if result.joint_unit.is_angle:
        # What a controller that reports joint angles takes: the offsets in the file's unit, not counts.
        calibration["offset_table"] = [{"joint": j, "offset": o, "std": s if s is not None and np.isfinite(s) else None}
                                       for j, o, s in offset_rows(result)]
    else:
        calibration["zero_table"] = [
            {"joint": j, "old": o, "new": n, "rounded": r, "hex": h, "std_counts": s}
            for j, o, n, r, h, s in zero_rows(result)
        ]
    return {
        "generated": datetime.now(UTC).isoformat(timespec="seconds"),
        "profile": {"name": result.profile.name, "path": str(result.profile.path) if result.profile.path else None,
                    "planes": [p.name or f"plane {k + 1}" for k, p in enumerate(result.profile.planes)]},
        "data": {"path": str(samples.path) if samples.path else None, "samples": len(samples),
                 "samples_used": result.samples_used, "bad_reads": result.bad_reads,
                 "per_plane": [int(np.sum(samples.planes == k)) for k in range(len(result.profile.planes))]},
        "calibration": calibration,
        "residuals": {
            "initial_mm": (result.initial_residuals[result.used] * 1e3).tolist(),
            "updated_mm": (result.residuals[result.used] * 1e3).tolist(),
        },
        "identifiability": identifiability.to_dict(),
        "subsets": None if subsets is None else subsets.to_dict(),
        "holdout": None if holdout is None else holdout.to_dict(),
        "accuracy": None if accuracy is None else accuracy.to_dict(),
        "gauge_block": None if not gauge else {k: g.to_dict() for k, g in gauge.items()},
    }


def _table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return lines


def _num(v: float | None, fmt: str) -> str:
    return "-" if v is None else format(v, fmt)


def render_markdown(data: dict[str, Any]) -> str:
    """The Markdown report of `report_data`'s dict."""
    cal = data["calibration"]
    out = [f"# Calibration report: {data['profile']['name']}", "",
           f"Generated {data['generated']}.", "", "## Profile and data", "",
           f"- profile: `{data['profile']['path']}` ({len(data['profile']['planes'])} plane(s): "
           f"{', '.join(data['profile']['planes'])})",
           f"- samples: `{data['data']['path']}`, {data['data']['samples']} loaded, "
           f"{data['data']['samples_used']} used, {len(cal['outliers'])} outlier(s), "
           f"{data['data']['bad_reads']} bad read(s); per plane {data['data']['per_plane']}",
           f"- calibrated joints: {', '.join(map(str, cal['joints']))}",
           f"- solver: {cal['reason']} after {cal['iterations']} iteration(s)",
           f"- quality: {cal['quality']['status']}", ""]
    what = f"Joint offsets ({cal['joint_unit']})" if "offset_table" in cal else "Zero references"
    if cal["success"]:
        out += [f"## {what} to enter into the controller", ""]
    else:
        # The numbers go into a robot controller: a report of a result that is not accepted says so first.
        why = cal["quality"]["failed"] or [cal["reason"]]
        out += [f"## {what}: do NOT enter them into the controller", "",
                "The result is not accepted:", ""] + [f"- {w}" for w in why] + [""]
    if "offset_table" in cal:
        unit = cal["joint_unit"]
        digits = ".6f" if unit == "deg" else ".8f"
        out += ["The true joint angle is the reported one plus the offset.", ""]
        out += _table(["joint", f"offset ({unit})", f"std ({unit})"],
                      [[f"q{z['joint']}_{unit}", format(z["offset"], digits), _num(z["std"], digits)]
                       for z in cal["offset_table"]])
    else:
        out += _table(["joint", "old", "new", "rounded", "hex", "std (counts)"],
                      [[f"q{z['joint']}", f"{z['old']:.0f}", f"{z['new']:.3f}", z["rounded"], z["hex"],
                        _num(z["std_counts"], ".2f")] for z in cal["zero_table"]])
    out += ["", "## Parameters", ""]
    out += _table(["parameter", "unit", "initial", "updated", "correction", "std"],
                  [[p["name"], p["unit"], f"{p['initial']:.6f}", f"{p['updated']:.6f}", f"{p['correction']:.6f}",
                    "not identifiable" if p["std"] is None else f"{p['std']:.4g}"] for p in cal["parameter_table"]])
    out += ["", "## Residuals", "",
            f"Model error of the samples in use: initial rms {cal['initial']['rms_residual_mm']:.4f} mm, "
            f"max {cal['initial']['max_abs_residual_mm']:.4f} mm; updated rms {cal['rms_residual_mm']:.4f} mm, "
            f"max {cal['max_abs_residual_mm']:.4f} mm.", "", "Convergence (max absolute model error per iteration):",
            "", "```"]
    out += text_bars([f"it {h['iteration']}" for h in cal["history"]],
                     [h["max_abs_error_mm"] for h in cal["history"]], "mm")
    out += ["```", "", "Model errors with the initial parameters:", "", "```"]
    out += text_histogram(data["residuals"]["initial_mm"])
    out += ["```", "", "Model errors with the updated parameters:", "", "```"]
    out += text_histogram(data["residuals"]["updated_mm"])
    out += ["```", ""]
    out += _identifiability_md(data["identifiability"])
    if data["subsets"]:
        out += _subsets_md(data["subsets"])
    out += _validation_md(data)
    if cal["warnings"]:
        out += ["## Warnings", ""] + [f"- {w}" for w in cal["warnings"]] + [""]
    return "\n".join(out)


def _identifiability_md(ident: dict[str, Any]) -> list[str]:
    out = ["## Identifiability", "",
           f"{ident['n_samples']} poses, reading noise {ident['noise_mm']:.4f} mm. Column-scaled Jacobian: "
           f"condition number {ident['condition_number']:.4g}, O1 {ident['o1']:.4g}, O3 {ident['o3']:.4g}.", ""]
    out += _table(["joint", "std (mrad)", "std (counts)", "at the flange (mm)", "inflation"],
                  [[f"q{j['joint']}", _num(j["std_mrad"], ".4f"), _num(j["std_counts"], ".2f"),
                    _num(j["std_flange_mm"], ".4f"), _num(j["inflation"], ".1f")] for j in ident["joints"]])
    out.append("")
    if ident["collinear"]:
        out += ["Nearly collinear (|correlation| > 0.9): " + ", ".join(
            f"{c['a']} ~ {c['b']} ({c['correlation']:+.3f})" for c in ident["collinear"]) + ".", ""]
    out += [f"- {u}" for u in ident["unidentifiable"]]
    out += [f"- **Recommendation:** {r}" for r in ident["recommendations"]]
    return out + [""]


def _subsets_md(sub: dict[str, Any]) -> list[str]:
    out = ["## Subset analysis (seed 9.3)", "",
           f"Random subsets of the pool of {sub['pool_size']} samples, each calibrated; joint offset corrections "
           "in mrad. `pred. std` is what the covariance predicts for an independent set of that size; "
           "`exp. spread` allows for the subsets' overlap.", ""]
    rows = []
    for size in sub["sizes"]:
        for p in size["parameters"]:
            if p["kind"] == ParameterKind.JOINT_OFFSET.key:
                rows.append([size["size"], p["name"], f"{p['mean'] * 1e3:.4f}", f"{p['std'] * 1e3:.4f}",
                             f"{p['min'] * 1e3:.4f}", f"{p['max'] * 1e3:.4f}", f"{p['predicted_std'] * 1e3:.4f}",
                             f"{p['expected_spread'] * 1e3:.4f}"])
    out += _table(["size", "parameter", "mean", "std", "min", "max", "pred. std", "exp. spread"], rows)
    if sub["bootstrap"]:
        b = sub["bootstrap"]
        out += ["", f"Bootstrap {b['confidence']:.0%} intervals ({b['resamples']} resamples of the pool):", ""]
        out += _table(["joint", "low (mrad)", "high (mrad)", "zero counts"],
                      [[f"q{j['joint']}", f"{j['low_mrad']:.4f}", f"{j['high_mrad']:.4f}",
                        f"{j['zero_counts_low']:.1f} .. {j['zero_counts_high']:.1f}"] for j in b["joints"]])
    out += [""] + [f"- {w}" for w in sub["warnings"]]
    return out + [""]


def _validation_md(data: dict[str, Any]) -> list[str]:
    out = []
    if data["holdout"]:
        h = data["holdout"]
        b, a = h["validation_before"], h["validation_after"]
        out += ["## Hold-out validation (seed 8.4)", "",
                f"Fit on {h['train_samples']} samples, model error of the other {h['validation_samples']}:", ""]
        out += _table(["parameters", "rms (mm)", "max abs (mm)", "mean (mm)"],
                      [["initial", f"{b['rms_mm']:.4f}", f"{b['max_abs_mm']:.4f}", f"{b['mean_mm']:+.4f}"],
                       ["updated", f"{a['rms_mm']:.4f}", f"{a['max_abs_mm']:.4f}", f"{a['mean_mm']:+.4f}"]])
        out.append("")
    if data["gauge_block"]:
        out += ["## Gauge block (seed 9.3)", ""]
        out += _table(["model", "measured (mm)", "true (mm)", "error (mm)", "parallelism (deg)"],
                      [[k, f"{g['length_mm']:.4f}", _num(g["true_length_mm"], ".4f"), _num(g["error_mm"], "+.4f"),
                        f"{g['parallelism_deg']:.4f}"] for k, g in data["gauge_block"].items()])
        out.append("")
    if data["accuracy"]:
        acc = data["accuracy"]
        b, a = acc["iso9283_before"], acc["iso9283_after"]
        out += ["## Accuracy on the simulated cell (ISO 9283, seed 3.2-3.3)", "",
                f"Test cube edge {acc['cube']['edge_m'] * 1e3:.0f} mm; flange position error over "
                f"{acc['grid_points']} grid poses: before mean {acc['grid_before']['mean_mm']:.4f} mm, max "
                f"{acc['grid_before']['max_mm']:.4f} mm; after mean {acc['grid_after']['mean_mm']:.4f} mm, max "
                f"{acc['grid_after']['max_mm']:.4f} mm.", ""]
        out += _table(["", "P1", "P2", "P3", "P4", "P5", "AD max"],
                      [["AP_p before (mm)", *[f"{v:.4f}" for v in b["ap_mm"]], f"{b['ad_max_mm']:.4f}"],
                       ["AP_p after (mm)", *[f"{v:.4f}" for v in a["ap_mm"]], f"{a['ad_max_mm']:.4f}"]])
        out.append("")
    return out


def write_report(result: CalibrationResult, path: str | Path, json_path: str | Path | None = None,
                 overwrite: bool = False, **sections: Any) -> dict[str, Any]:
    """Write the Markdown report, and its data as JSON when `json_path` is given (`atomic_write`).

    Parameters
    ----------
    result : CalibrationResult
    path : str or Path
    json_path : str or Path, optional
    overwrite : bool
        Replace existing files; without it an existing one is an error,
        raised before either file is written.
    **sections
        ``identifiability``, ``subsets``, ``holdout``, ``accuracy``, ``gauge``
        (see `report_data`).

    Returns
    -------
    dict
        The report's data.
    """
    data = report_data(result, **sections)
    outputs = [(path, render_markdown(data) + "\n")]
    if json_path is not None:
        outputs.append((json_path, dumps_json(data) + "\n"))
    for target, _ in outputs:
        if not overwrite and Path(target).exists():
            raise InputError(f"{target}: file exists (overwrite it explicitly, or choose another name)")
    for target, text in outputs:
        atomic_write(target, text, what="report", overwrite=overwrite)
    return data
