"""``planecal report``: calibrate and write the calibration report (Markdown and JSON)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from ..analysis.accuracy import accuracy_test
from ..analysis.report import write_report
from ..analysis.subsets import DEFAULT_REPEATS, DEFAULT_SIZES, subset_analysis
from ..analysis.validation import holdout_validation, place_gauge_block, simulate_gauge_block
from ..calibration import calibrate
from ..encoder import joints_from_counts
from ..errors import InputError
from ..profile import load_profile
from ..samples import load_samples
from ..truth import check_truth, load_truth
from ._args import joint_list, number, positive_int
from .analyze import _nonneg_int, size_list

_share = number(float, lambda v: 0 < v < 1, "a share between 0 and 1, e.g. 0.3")
_length_mm = number(float, lambda v: 0 < v < 2000, "a length in mm between 0 and 2000")


def add_parser(sub):
    p = sub.add_parser("report", help="calibrate and write a calibration report (Markdown plus JSON)")
    p.add_argument("samples", help="sample file")
    p.add_argument("--profile", required=True, help="robot and cell profile (TOML)")
    p.add_argument("--out", required=True, metavar="REPORT.md", help="Markdown report to write")
    p.add_argument("--json", metavar="REPORT.json", help="its data as JSON (default: REPORT.json next to --out)")
    p.add_argument("--joints", type=joint_list, help="1-based joints to calibrate (default: profile)")
    p.add_argument("--sizes", type=size_list, default=DEFAULT_SIZES, help="subset sizes (default 30,50,100,150)")
    p.add_argument("--repeats", type=positive_int, default=DEFAULT_REPEATS, help="subsets per size (default 10)")
    p.add_argument("--bootstrap", type=_nonneg_int, default=200, metavar="N", help="bootstrap resamples (default 200)")
    p.add_argument("--no-subsets", action="store_true", help="leave the subset analysis out")
    p.add_argument("--holdout", type=_share, metavar="SHARE",
                   help="also validate on held-out samples, fitting on this share of them (seed 8.4)")
    p.add_argument("--truth", metavar="TRUTH.json",
                   help="simulated cell's truth: adds ISO 9283 accuracy, flange error grid and gauge block")
    p.add_argument("--gauge-length", type=_length_mm, default=100.0, metavar="MM",
                   help="virtual gauge block length with --truth (default 100)")
    p.add_argument("--seed", type=_nonneg_int, default=0, help="random seed (default 0)")
    p.set_defaults(run=run)


def run(args):
    profile = load_profile(args.profile)
    samples = load_samples(args.samples, profile)
    truth = None
    if args.truth:
        truth = load_truth(args.truth)
        check_truth(truth, profile, args.truth)
    result = calibrate(profile, samples, joints=args.joints)
    if not result.success:
        print(f"planecal report: the calibration failed: {result.reason}", file=sys.stderr)
        return 1
    rng = np.random.default_rng(args.seed)
    sections = {}
    if not args.no_subsets:
        sections["subsets"] = subset_analysis(profile, samples, args.sizes, args.repeats, rng, result=result,
                                              bootstrap=args.bootstrap)
        for warning in sections["subsets"].warnings:
            print(f"warning: {warning}", file=sys.stderr)
    if args.holdout:
        sections["holdout"] = holdout_validation(profile, samples, args.holdout, rng, args.joints)
    if truth is not None:
        accuracy = accuracy_test(result, truth, rng=rng)
        sections["accuracy"] = accuracy
        seeds = joints_from_counts(samples.counts[result.used], profile.zero, profile.gain, profile.coupling)[::5]
        try:
            block = place_gauge_block(profile, accuracy.cube.centre, args.gauge_length * 1e-3, seeds)
            sections["gauge"] = {
                "before": simulate_gauge_block(profile, truth, block, seeds, rng),
                "after": simulate_gauge_block(result.calibrated_profile, truth, block, seeds, rng),
            }
        except InputError as exc:
            print(f"warning: {exc}; gauge block left out", file=sys.stderr)
    json_path = args.json or str(Path(args.out).with_suffix(".json"))
    write_report(result, args.out, json_path=json_path, **sections)
    print(f"report written to {args.out} and {json_path}")
    return 0
