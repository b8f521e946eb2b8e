"""``planecal simulate``: sample a simulated cell without the real-time loop."""

from __future__ import annotations

import argparse
import sys

from ..profile import load_profile
from ..sampling import parse_planes
from ..sim import simulate_samples
from .sample import add_pose_options, load_pose_option, progress_printer, report_skipped


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Add ``planecal simulate`` to the command line's sub-commands."""
    p = sub.add_parser("simulate", help="write the samples of a simulated cell (random or planned poses) and its "
                                        "hidden truth")
    p.add_argument("--profile", required=True, help="robot and cell profile (TOML)")
    p.add_argument("--seed", type=int, default=0, help="seeds the hidden truth, the noise and the poses")
    p.add_argument("--out", required=True, metavar="FILE", help="new sample file")
    p.add_argument("--truth", required=True, metavar="TRUTH.json", help="where to write the hidden truth")
    add_pose_options(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Write the samples and the truth; the exit status."""
    profile = load_profile(args.profile)
    planes = parse_planes(args.planes, len(profile.planes))
    poses = load_pose_option(args, profile, planes)
    progress = progress_printer("simulating")
    result = simulate_samples(profile, args.count, args.out, args.truth, args.seed, args.fixed_distance,
                              args.random_orientation, planes, on_sample=progress,
                              poses=None if poses is None else (poses.counts, poses.planes))
    if sys.stderr.isatty():
        sys.stderr.write("\n")
    skipped = report_skipped(result.plan, poses)
    print(f"{result.samples} samples and {result.bad_reads} bad reads written to {args.out}; {skipped}; "
          f"truth in {args.truth}", file=sys.stderr)
    return 0
