"""``planecal simulate``: sample a simulated cell without the real-time loop."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..sim import simulate_samples
from ..workflows import check_poses, open_profile, skipped_poses
from ._args import add_overwrite, refuse_existing, seed
from .sample import add_pose_options, end_progress_line, pose_request, print_warnings, progress_printer


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add ``planecal simulate`` to the command line's sub-commands."""
    p = sub.add_parser("simulate", help="write the samples of a simulated cell (random or planned poses) and its "
                                        "hidden truth")
    p.add_argument("--profile", required=True, help="robot and cell profile (TOML), or a packaged one by name")
    p.add_argument("--seed", type=seed, default=0, help="seeds the hidden truth, the noise and the poses")
    p.add_argument("--out", type=Path, required=True, metavar="FILE", help="new sample file")
    p.add_argument("--truth", type=Path, required=True, metavar="TRUTH.json", help="where to write the hidden truth")
    add_pose_options(p)
    add_overwrite(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Write the samples and the truth; the exit status."""
    refuse_existing(args, args.out, args.truth)
    profile = open_profile(args.profile)
    poses = check_poses(profile, pose_request(args))
    print_warnings(poses.warnings)
    given = poses.given
    result = simulate_samples(profile, args.count, args.out, args.truth, args.seed, args.fixed_distance,
                              args.random_orientation, list(poses.planes), on_sample=progress_printer("simulating"),
                              poses=None if given is None else (given.counts, given.planes),
                              overwrite=args.overwrite)
    end_progress_line()
    lines, skipped = skipped_poses(result.plan, poses)
    for line in lines:
        print(line, file=sys.stderr)
    print(f"{result.samples} samples and {result.bad_reads} bad reads written to {args.out}; {skipped}; "
          f"truth in {args.truth}", file=sys.stderr)
    return 0
