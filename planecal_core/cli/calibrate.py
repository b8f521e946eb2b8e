"""``planecal calibrate``: identify joint offsets from a sample file."""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

from ..workflows import (
    CalibrateRequest,
    SolverOverrides,
    calibrate_file,
    open_profile,
    options,
    save_calibrated_profile,
)
from ._args import arg, joint_list


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``calibrate`` sub-command to an argparse sub-parsers object."""
    p = sub.add_parser("calibrate", help="calibrate joint offsets from a sample file")
    p.add_argument("samples", type=Path, help="sample file (text or .csv)")
    p.add_argument("--profile", required=True, help="robot and cell profile (TOML), or a packaged one by name")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of tables")
    p.add_argument("--save-profile", type=Path, metavar="OUT.toml", help="write the calibrated profile")
    p.add_argument("--joints", type=joint_list, help="1-based joints to calibrate, e.g. 2,3,4,5 (default: profile)")
    # The solver options are left out of the namespace unless given: the
    # profile's [calibration] holds the defaults.
    p.add_argument("--max-iterations", type=arg(options.max_iterations), metavar="N", default=argparse.SUPPRESS)
    p.add_argument("--improvement-limit", type=arg(options.improvement_limit), metavar="X",
                   default=argparse.SUPPRESS)
    group = p.add_mutually_exclusive_group()
    group.add_argument("--outlier-sigma", type=arg(options.outlier_sigma), metavar="K", default=argparse.SUPPRESS)
    group.add_argument("--no-outliers", dest="eliminate_outliers", action="store_false", default=argparse.SUPPRESS,
                       help="leave outlier elimination off")
    p.set_defaults(run=run)


def overrides(args: argparse.Namespace) -> SolverOverrides:
    """The solver options given on the command line."""
    return SolverOverrides(**{f.name: getattr(args, f.name) for f in dataclasses.fields(SolverOverrides)
                              if hasattr(args, f.name)})


def run(args: argparse.Namespace) -> int:
    """Calibrate, print the tables or the JSON, save the profile; the exit status."""
    outcome = calibrate_file(CalibrateRequest(open_profile(args.profile), args.samples, args.joints,
                                              overrides=overrides(args)))
    saved = args.save_profile is not None and outcome.success
    if saved:
        save_calibrated_profile(outcome, args.save_profile)
    if args.json:
        json.dump(outcome.to_dict(), sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        for warning in outcome.warnings:
            print(f"warning: {warning}", file=sys.stderr)
        print(outcome.text())
        if saved:
            print(f"\nCalibrated profile written to {args.save_profile}")
    if not outcome.success:
        print(f"planecal calibrate: {outcome.reason}", file=sys.stderr)
        return 1
    return 0
