"""``planecal analyze``: can these offsets be trusted? (seed 9.3, "Result analysis")."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..analysis.subsets import DEFAULT_REPEATS
from ..files import dumps_json
from ..workflows import DEFAULT_BOOTSTRAP, AnalyzeRequest, CalibrateRequest, SubsetSpec, analyze, open_profile, options
from ..workflows.options import AUTO
from ._args import arg, joint_list, seed


def add_subset_options(p: argparse.ArgumentParser) -> None:
    """``--sizes``, ``--repeats``, ``--bootstrap``: the subset analysis (``analyze``, ``report``)."""
    p.add_argument("--sizes", type=arg(options.subset_sizes), default=AUTO,
                   help="subset sizes, e.g. 30,50,100 (default auto: up to four sizes below the pool's)")
    p.add_argument("--repeats", type=arg(options.repeats), default=DEFAULT_REPEATS,
                   help=f"subsets per size (default {DEFAULT_REPEATS})")
    p.add_argument("--bootstrap", type=arg(options.bootstrap), default=DEFAULT_BOOTSTRAP, metavar="N",
                   help=f"bootstrap resamples for the joint offsets' intervals (default {DEFAULT_BOOTSTRAP}, 0 for "
                        "none)")


def subset_spec(args: argparse.Namespace) -> SubsetSpec:
    """The subset analysis the options of `add_subset_options` ask for."""
    return SubsetSpec(args.sizes, args.repeats, args.bootstrap)


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``analyze`` sub-command to an argparse sub-parsers object."""
    p = sub.add_parser("analyze", help="subset analysis, bootstrap and identifiability of a sample pool")
    p.add_argument("samples", type=Path, help="sample file (the pool)")
    p.add_argument("--profile", required=True, help="robot and cell profile (TOML), or a packaged one by name")
    add_subset_options(p)
    p.add_argument("--seed", type=seed, default=0, help="random seed of the subsets (default 0)")
    p.add_argument("--joints", type=joint_list, help="1-based joints to calibrate (default: profile)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of tables")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Calibrate the pool, analyse it, print the tables or the JSON; the exit status."""
    calibration = CalibrateRequest(open_profile(args.profile), args.samples, args.joints)
    analysis = analyze(AnalyzeRequest(calibration, subset_spec(args), args.seed))
    if args.json:
        sys.stdout.write(dumps_json(analysis.to_dict()) + "\n")  # null, not NaN, for a figure with no dof
        return 0
    for warning in analysis.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    print(analysis.text())
    return 0
