"""``planecal calibrate``: identify joint offsets from a sample file."""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys

from ..calibration import calibrate, solver_options
from ..profile import load_profile, save_profile
from ..report_text import calibration_tables
from ..samples import load_samples
from ..solver import SolverOptions
from ._args import joint_list, nonneg_float, positive_float, positive_int


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``calibrate`` sub-command to an argparse sub-parsers object."""
    p = sub.add_parser("calibrate", help="calibrate joint offsets from a sample file")
    p.add_argument("samples", help="sample file (text or .csv)")
    p.add_argument("--profile", required=True, help="robot and cell profile (TOML)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of tables")
    p.add_argument("--save-profile", metavar="OUT.toml", help="write the calibrated profile")
    p.add_argument("--joints", type=joint_list, help="1-based joints to calibrate, e.g. 2,3,4,5 (default: profile)")
    # The solver options are left out of the namespace unless given: the
    # profile's [calibration] holds the defaults.
    p.add_argument("--max-iterations", type=positive_int, metavar="N", default=argparse.SUPPRESS)
    p.add_argument("--improvement-limit", type=nonneg_float, metavar="X", default=argparse.SUPPRESS)
    group = p.add_mutually_exclusive_group()
    group.add_argument("--outlier-sigma", type=positive_float, metavar="K", default=argparse.SUPPRESS)
    group.add_argument("--no-outliers", dest="eliminate_outliers", action="store_false", default=argparse.SUPPRESS,
                       help="leave outlier elimination off")
    p.set_defaults(run=run)


def _options(base: SolverOptions, args: argparse.Namespace) -> SolverOptions:
    """`base` with the solver options given on the command line."""
    given = {f.name: getattr(args, f.name) for f in dataclasses.fields(SolverOptions) if hasattr(args, f.name)}
    return dataclasses.replace(base, **given)


def run(args: argparse.Namespace) -> int:
    """Calibrate, print the tables or the JSON, save the profile; the exit status."""
    profile = load_profile(args.profile)
    samples = load_samples(args.samples, profile)
    result = calibrate(profile, samples, joints=args.joints, options=_options(solver_options(profile), args))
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
