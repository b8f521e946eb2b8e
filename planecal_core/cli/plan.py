"""``planecal plan``: choose the sample poses from a pool of candidates."""

from __future__ import annotations

import argparse
import sys

import numpy as np

from ..analysis.planning import CRITERIA, compare_designs
from ..errors import InputError
from ..files import dumps_json
from ..samples import load_poses, save_poses
from ..truth import CellTruth, check_truth, load_truth
from ..workflows import PlanRequest, open_profile, options, plan_candidates
from ._args import add_overwrite, arg, joint_list, positive_int, refuse_existing, seed


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add ``planecal plan`` to the command line's sub-commands."""
    p = sub.add_parser("plan", help="choose N sample poses from candidates to determine the offsets best")
    p.add_argument("candidates", help="candidate poses: a sample file or a pose file (q1..q6 plane)")
    p.add_argument("--profile", required=True, help="robot and cell profile (TOML), or a packaged one by name")
    p.add_argument("--count", type=positive_int, metavar="N",
                   help="poses to choose; with --target-mrad, at the most (default: all the candidates)")
    p.add_argument("--target-mrad", type=arg(options.std_targets_mrad), metavar="J=MRAD,...",
                   help="the fewest poses whose predicted 1-sigma meets these, e.g. 2=0.15,3=0.05,4=0.05,5=0.05")
    p.add_argument("--out", metavar="POSES.txt", help="write the chosen poses (q1..q6 plane)")
    p.add_argument("--criterion", choices=CRITERIA, default="joints",
                   help="joints: smallest joint offset variance (default); d: D-optimal on all parameters")
    p.add_argument("--noise-mm", type=arg(options.noise_mm), default=0.01, metavar="MM",
                   help="reading noise for the predicted precision (default 0.01)")
    p.add_argument("--joints", type=joint_list, help="1-based joints to calibrate (default: profile)")
    p.add_argument("--compare", metavar="TRUTH.json",
                   help="simulated cell's truth: compare planned and random poses by simulated calibrations")
    p.add_argument("--repeats", type=positive_int, default=30, help="simulated calibrations for --compare")
    p.add_argument("--seed", type=seed, default=0, help="random seed of --compare (default 0)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    add_overwrite(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Plan, and compare with random poses on the truth of ``--compare``; the exit status."""
    if args.count is None and args.target_mrad is None:
        raise InputError("--count: give the number of poses to choose, or --target-mrad")
    refuse_existing(args, args.out)
    profile = open_profile(args.profile)
    candidates = load_poses(args.candidates, profile)
    for warning in candidates.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    counts, planes = candidates.counts, candidates.planes
    count = len(counts) if args.count is None else args.count
    targets = None if args.target_mrad is None else {j: mrad * 1e-3 for j, mrad in args.target_mrad.items()}
    truth: CellTruth | None = None
    if args.compare:
        truth = load_truth(args.compare)
        check_truth(truth, profile, args.compare)
    planned = plan_candidates(profile, counts, planes, PlanRequest(count, args.criterion, args.noise_mm * 1e-3,
                                                                   args.joints, targets))
    plan = planned.chosen
    if args.out:
        save_poses(args.out, planned.counts, planned.planes,
                   comments=[f"{len(planned.order)} poses planned ({args.criterion}) from {args.candidates}, in the "
                             "order that moves the robot least from the calibration position"],
                   overwrite=args.overwrite)
    comparison = None
    if truth is not None:
        comparison = compare_designs(profile, truth, counts, planes, len(planned.order), args.repeats,
                                     np.random.default_rng(args.seed), args.noise_mm * 1e-3, args.joints,
                                     args.criterion)
    if args.json:
        data = planned.to_dict()
        data["comparison"] = None if comparison is None else comparison.to_dict()
        sys.stdout.write(dumps_json(data) + "\n")
        return 0
    per_plane = np.bincount(plan.planes, minlength=len(profile.planes))
    print(f"{len(planned.order)} of {len(counts)} candidates chosen ({args.criterion}); per plane "
          f"{', '.join(map(str, per_plane))}")
    print("\n".join(plan.identifiability.summary_lines()))
    print("\n".join(planned.lines()))
    if comparison is not None:
        print()
        print("\n".join(comparison.lines()))
    if args.out:
        print(f"\nposes written to {args.out}")
    return 0
