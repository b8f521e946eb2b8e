"""``planecal calibrate``: identify joint offsets from a sample file."""

from __future__ import annotations

import json
import sys

from ..calibration import calibrate
from ..profile import load_profile, save_profile
from ..report_text import calibration_tables
from ..samples import load_samples
from ._args import joint_list, nonneg_float, positive_float, positive_int


def add_parser(sub):
    p = sub.add_parser("calibrate", help="calibrate joint offsets from a sample file")
    p.add_argument("samples", help="sample file (text or .csv)")
    p.add_argument("--profile", required=True, help="robot and cell profile (TOML)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of tables")
    p.add_argument("--save-profile", metavar="OUT.toml", help="write the calibrated profile")
    p.add_argument("--joints", type=joint_list, help="1-based joints to calibrate, e.g. 2,3,4,5 (default: profile)")
    p.add_argument("--max-iterations", type=positive_int, metavar="N")
    p.add_argument("--improvement-limit", type=nonneg_float, metavar="X")
    group = p.add_mutually_exclusive_group()
    group.add_argument("--outlier-sigma", type=positive_float, metavar="K")
    group.add_argument("--no-outliers", action="store_true", help="leave outlier elimination off")
    p.set_defaults(run=run)


def run(args):
    profile = load_profile(args.profile)
    samples = load_samples(args.samples, profile)
    result = calibrate(
        profile,
        samples,
        joints=args.joints,
        max_iterations=args.max_iterations,
        improvement_limit=args.improvement_limit,
        outlier_sigma=args.outlier_sigma,
        eliminate_outliers=False if args.no_outliers else None,
    )
    if args.save_profile and result.success:
        save_profile(result.calibrated_profile, args.save_profile)
    if args.json:
        json.dump(result.to_dict(), sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        for warning in result.warnings:
            print(f"warning: {warning}", file=sys.stderr)
        print(calibration_tables(result))
        if args.save_profile and result.success:
            print(f"\nCalibrated profile written to {args.save_profile}")
    if not result.success:
        print(f"planecal calibrate: {result.reason}", file=sys.stderr)
        return 1
    return 0
