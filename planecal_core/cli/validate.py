"""``planecal validate``: predict new samples with a calibrated profile, the robot held."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..files import dumps_json
from ..workflows import ValidateRequest, open_profile, refit_groups, validate_file
from ._args import arg


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``validate`` sub-command to an argparse sub-parsers object."""
    p = sub.add_parser("validate", help="predict held-out samples with a calibrated profile (the robot held)")
    p.add_argument("samples", type=Path, help="sample file (text or .csv)")
    p.add_argument("--profile", required=True, help="the calibrated profile (TOML), or a packaged one by name")
    p.add_argument("--refit", type=arg(refit_groups), default=frozenset(), metavar="planes,sensor",
                   help="first fit only these set-up parameters to the samples (plates, sensor mount), "
                        "nothing of the robot")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the summary")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Validate, print the summary or the JSON; 0 whenever it ran, however large the errors."""
    validation = validate_file(ValidateRequest(open_profile(args.profile), args.samples, args.refit))
    if args.json:
        sys.stdout.write(dumps_json(validation.to_dict()) + "\n")
    else:
        for warning in validation.warnings:
            print(f"warning: {warning}", file=sys.stderr)
        print(validation.text())
    return 0
