"""``planecal compensate``: joint targets of the nominal model turned into the calibrated robot's."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..files import dumps_json
from ..workflows import CompensateRequest, compensate_file, open_profile, write_corrected
from ._args import add_overwrite, refuse_existing


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``compensate`` sub-command to an argparse sub-parsers object."""
    p = sub.add_parser("compensate", help="compensate joint targets taught with the nominal model for the "
                                          "calibrated robot")
    p.add_argument("targets", type=Path, help="pose file (q1 .. q6 plane) or sample file of targets, in counts")
    p.add_argument("--profile", required=True, help="the calibrated profile (TOML), or a packaged one by name")
    p.add_argument("--nominal", required=True, help="the profile the targets were taught with")
    p.add_argument("--out", type=Path, required=True, metavar="CORRECTED", help="corrected pose file to write")
    add_overwrite(p)
    p.add_argument("--force", action="store_true",
                   help="write CORRECTED even with rows not compensated or outside the joint limits")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the report")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Compensate, write CORRECTED unless a row is flagged (or with --force); the exit status."""
    refuse_existing(args, args.out)  # before any work, naming the option that would allow it
    compensation = compensate_file(CompensateRequest(args.targets, open_profile(args.profile),
                                                     open_profile(args.nominal)))
    flagged = bool(compensation.flagged.any())
    written = not flagged or args.force
    if written:
        write_corrected(compensation, args.out, overwrite=args.overwrite)
    if args.json:
        data = compensation.to_dict() | {"out": str(args.out), "written": written}
        sys.stdout.write(dumps_json(data) + "\n")
    else:
        for warning in compensation.poses.warnings:
            print(f"warning: {warning}", file=sys.stderr)
        print(compensation.text())
        if written:
            print(f"\ncorrected targets written to {args.out}")
    if flagged:
        rows = int(compensation.flagged.sum())
        print(f"planecal compensate: {rows} target(s) not compensated or outside the joint limits"
              + ("; written as flagged (--force)" if written else f"; {args.out} not written (--force writes it)"),
              file=sys.stderr)
        return 1
    return 0
