"""``planecal report``: calibrate and write the calibration report (Markdown and JSON)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..workflows import (
    DEFAULT_GAUGE_LENGTH_MM,
    CalibrateRequest,
    ReportRequest,
    build_report,
    open_profile,
    options,
    report_json_path,
    write_report,
)
from ._args import add_overwrite, arg, joint_list, refuse_existing, seed
from .analyze import add_subset_options, subset_spec


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``report`` sub-command to an argparse sub-parsers object."""
    p = sub.add_parser("report", help="calibrate and write a calibration report (Markdown plus JSON)")
    p.add_argument("samples", type=Path, help="sample file")
    p.add_argument("--profile", required=True, help="robot and cell profile (TOML), or a packaged one by name")
    p.add_argument("--out", type=Path, required=True, metavar="REPORT.md", help="Markdown report to write")
    p.add_argument("--json", type=Path, metavar="REPORT.json",
                   help="its data as JSON (default: REPORT.json next to --out)")
    p.add_argument("--joints", type=joint_list, help="1-based joints to calibrate (default: profile)")
    add_subset_options(p)
    p.add_argument("--no-subsets", action="store_true", help="leave the subset analysis out")
    p.add_argument("--holdout", type=arg(options.holdout_share), metavar="SHARE",
                   help="also validate on held-out samples, fitting on this share of them (seed 8.4)")
    p.add_argument("--truth", type=Path, metavar="TRUTH.json",
                   help="simulated cell's truth: adds ISO 9283 accuracy, flange error grid and gauge block")
    p.add_argument("--gauge-length", type=arg(options.gauge_length_mm), default=DEFAULT_GAUGE_LENGTH_MM,
                   metavar="MM", help=f"virtual gauge block length with --truth (default {DEFAULT_GAUGE_LENGTH_MM:g})")
    p.add_argument("--seed", type=seed, default=0, help="random seed (default 0)")
    add_overwrite(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Build the report, write both files; the exit status (1 for a calibration that is not accepted)."""
    refuse_existing(args, args.out, report_json_path(args.out, args.json))
    calibration = CalibrateRequest(open_profile(args.profile), args.samples, args.joints)
    report = build_report(ReportRequest(calibration, None if args.no_subsets else subset_spec(args), args.holdout,
                                        args.truth, args.gauge_length, args.seed))
    for warning in report.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    markdown, data = write_report(report, args.out, args.json, overwrite=args.overwrite)
    print(f"report written to {markdown} and {data}")
    if not report.calibration.accepted:
        print(f"planecal report: {report.calibration.refusal()}; the report says why", file=sys.stderr)
        return 1
    return 0
