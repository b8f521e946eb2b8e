"""``planecal calibrate``: identify joint offsets from a sample file.

Exit status 0 only for a converged fit that passes its quality gates
(`planecal_core.quality`); 1, with the reasons on one line, for any other
fit; 2 for input that cannot be used (a target profile that exists without
``--overwrite`` is refused before the fit). ``--save-profile`` writes only
an accepted result, unless ``--force``.
"""

from __future__ import annotations

import argparse
import dataclasses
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
from ..workflows.calibrate import check_save_target
from ._args import arg, joint_list


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``calibrate`` sub-command to an argparse sub-parsers object."""
    p = sub.add_parser("calibrate", help="calibrate joint offsets from a sample file")
    p.add_argument("samples", type=Path, help="sample file (text or .csv)")
    p.add_argument("--profile", required=True, help="robot and cell profile (TOML), or a packaged one by name")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of tables")
    p.add_argument("--save-profile", type=Path, metavar="OUT.toml",
                   help="write the calibrated profile (only a result that passes its quality gates)")
    p.add_argument("--overwrite", action="store_true",
                   help="let --save-profile replace an existing file (keeping it as OUT.toml.bak)")
    p.add_argument("--force", action="store_true",
                   help="let --save-profile write a result that did not converge or failed a quality gate")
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
    if args.save_profile is not None:
        check_save_target(args.save_profile, args.overwrite)
    outcome = calibrate_file(CalibrateRequest(open_profile(args.profile), args.samples, args.joints,
                                              overrides=overrides(args)))
    save = args.save_profile is not None and (outcome.accepted or args.force)
    backup = save_calibrated_profile(outcome, args.save_profile, overwrite=args.overwrite, force=args.force) \
        if save else None
    if args.json:
        sys.stdout.write(outcome.to_json() + "\n")
    else:
        for warning in outcome.warnings:
            print(f"warning: {warning}", file=sys.stderr)
        print(outcome.text())
        if save:
            kept = f" (the previous file kept as {backup})" if backup is not None else ""
            print(f"\nCalibrated profile written to {args.save_profile}{kept}")
    if not outcome.accepted:
        unsaved = "; profile not saved (--force saves it)" if args.save_profile is not None and not save else ""
        print(f"planecal calibrate: {outcome.refusal()}{unsaved}", file=sys.stderr)
        return 1
    return 0
