"""``planecal analyze``: can these offsets be trusted? (seed 9.3, "Result analysis")."""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from ..analysis.identifiability import identifiability_of_result
from ..analysis.subsets import DEFAULT_REPEATS, DEFAULT_SIZES, subset_analysis
from ..calibration import calibrate
from ..profile import load_profile
from ..samples import load_samples
from ._args import joint_list, number, positive_int

_nonneg_int = number(int, lambda v: v >= 0, "an integer >= 0")


def size_list(text: str) -> tuple[int, ...]:
    """Parse ``30,50,100,150`` into a tuple of positive integers (argparse type)."""
    try:
        sizes = tuple(int(t) for t in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected subset sizes like 30,50,100,150, got {text!r}") from None
    if not sizes or any(s < 1 for s in sizes):
        raise argparse.ArgumentTypeError(f"expected positive subset sizes, got {text!r}")
    return sizes


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``analyze`` sub-command to an argparse sub-parsers object."""
    p = sub.add_parser("analyze", help="subset analysis, bootstrap and identifiability of a sample pool")
    p.add_argument("samples", help="sample file (the pool)")
    p.add_argument("--profile", required=True, help="robot and cell profile (TOML)")
    p.add_argument("--sizes", type=size_list, default=DEFAULT_SIZES,
                   help="subset sizes (default 30,50,100,150)")
    p.add_argument("--repeats", type=positive_int, default=DEFAULT_REPEATS, help="subsets per size (default 10)")
    p.add_argument("--bootstrap", type=_nonneg_int, default=200, metavar="N",
                   help="bootstrap resamples for the joint offsets' intervals (default 200, 0 for none)")
    p.add_argument("--seed", type=_nonneg_int, default=0, help="random seed of the subsets (default 0)")
    p.add_argument("--joints", type=joint_list, help="1-based joints to calibrate (default: profile)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of tables")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Calibrate the pool, analyse it, print the tables or the JSON; the exit status."""
    profile = load_profile(args.profile)
    samples = load_samples(args.samples, profile)
    result = calibrate(profile, samples, joints=args.joints)
    if not result.success:
        print(f"planecal analyze: the pool's calibration failed: {result.reason}", file=sys.stderr)
        return 1
    ident = identifiability_of_result(result)
    analysis = subset_analysis(profile, samples, args.sizes, args.repeats, np.random.default_rng(args.seed),
                               result=result, bootstrap=args.bootstrap)
    if args.json:
        json.dump({"identifiability": ident.to_dict(), "subsets": analysis.to_dict()}, sys.stdout, indent=2)
        sys.stdout.write("\n")
        return 0
    for warning in list(result.warnings) + analysis.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    print(f"pool: {analysis.pool_size} samples, model error rms {result.residual_stats()[0]:.4f} mm")
    print("\nidentifiability (predicted from the pool's poses):")
    print("\n".join(ident.summary_lines()))
    print(f"\nsubset analysis of the joint offsets' corrections, mrad ({args.repeats} subsets per size):")
    print("\n".join(analysis.joint_table_lines()))
    if analysis.bootstrap is not None:
        b = analysis.bootstrap
        print(f"\nbootstrap {b.confidence:.0%} intervals ({b.resamples} resamples of the pool):")
        print(f"{'joint':<7}{'low mrad':>10}{'high mrad':>11}{'zero counts':>26}")
        for i, j in enumerate(b.joints):
            print(f"q{j:<6}{b.low[i] * 1e3:>10.4f}{b.high[i] * 1e3:>11.4f}"
                  f"{b.low_counts[i]:>14.1f} .. {b.high_counts[i]:.1f}")
    return 0
