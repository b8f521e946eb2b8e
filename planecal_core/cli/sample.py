"""``planecal sample``: drive the cell to random or planned poses and record each reading.

The robot first goes to the calibration position, then to N random poses
on each chosen plate (``--count``) or to the poses of a pose file in order
(``--poses``, e.g. ``planecal plan --out``'s); every sample is on disk as
soon as it is taken.
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import sys
from collections.abc import Callable
from pathlib import Path

from ..errors import DeviceError, InputError
from ..hal import CellSpec, open_cell
from ..hal.rt_protocol import RT_PORT
from ..profile import Profile, load_profile
from ..samples import PoseSet, load_poses, load_samples
from ..sampling import Plan, RunSnapshot, SamplingRun, measure_distance_bias, parse_planes, plan_for_cell, run_plan
from ._args import number, positive_int

SAFETY = ("The robot moves now. The teach pendant's enabling switch is the safety device, not this program: "
          "release it to stop. Ctrl-C stops the path within one cycle.")


_distance = number(float, lambda v: 0 <= v < math.inf, "a distance in mm (0 for random)")


def add_pose_options(p: argparse.ArgumentParser) -> None:
    source = p.add_mutually_exclusive_group(required=True)
    source.add_argument("--count", type=positive_int, help="random poses: samples per plane")
    source.add_argument("--poses", metavar="POSES.txt",
                        help="the poses of a pose file (q1..q6 plane, from planecal plan --out) in order")
    p.add_argument("--fixed-distance", type=_distance, default=0.0, metavar="MM",
                   help="measure at this distance (default 0: random in the sensor's range)")
    group = p.add_mutually_exclusive_group()
    group.add_argument("--random-orientation", dest="random_orientation", action="store_true", default=True,
                       help="beam within the profile's cone about the plate normal (default)")
    group.add_argument("--perpendicular", dest="random_orientation", action="store_false",
                       help="beam always perpendicular to the plate")
    p.add_argument("--planes", default="all", help="planes visited in turn (of --poses: whose poses): all or e.g. 1,2")


def load_pose_option(args: argparse.Namespace, profile: Profile, planes: list[int]) -> PoseSet | None:
    """The `PoseSet` of ``--poses`` (None for random poses), its warnings printed.

    Raises
    ------
    InputError
        A bad pose file, random-pose options with it, or no pose on `planes`.
    """
    if args.poses is None:
        return None
    if args.fixed_distance or not args.random_orientation:
        raise InputError("--fixed-distance and --perpendicular shape random poses; they do not apply to --poses")
    poses = load_poses(args.poses, profile)
    for warning in poses.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    if not any(k in planes for k in poses.planes):
        raise InputError(f"{args.poses}: no pose on plane {args.planes}")
    return poses


def report_skipped(plan: Plan, poses: PoseSet | None) -> str:
    """Print each given pose the plan leaves out, naming its file line; returns the summary phrase."""
    if poses is None:
        return f"{plan.rejected} poses rejected by the collision check"
    for skipped in plan.skipped:
        print(f"{poses.where(skipped.index)}: pose skipped: {skipped.reason}", file=sys.stderr)
    return (f"{len(plan.skipped)} poses skipped ({plan.rejected} rejected by the collision check, "
            f"{plan.unreachable} beyond the joint limits)")


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sample", help="sample the cell: random or planned poses and their laser readings")
    p.add_argument("--profile", required=True, help="robot and cell profile (TOML), or a packaged one by name")
    add_pose_options(p)
    p.add_argument("--out", required=True, metavar="FILE", help="sample file (text, or .csv)")
    p.add_argument("--resume", action="store_true",
                   help="continue an interrupted file up to --count per plane, or with the rest of --poses")
    p.add_argument("--seed", type=int, default=None, help="seed of the random poses (not with --poses)")
    device = p.add_mutually_exclusive_group()
    device.add_argument("--sim", nargs="?", const=0, type=int, metavar="SEED",
                        help="the simulated cell (default when --rt is not given)")
    device.add_argument("--rt", metavar="HOST[:PORT]", help=f"the RT system (port {RT_PORT} by default)")
    p.add_argument("--local-port", type=int, default=None, metavar="P", help="the PC's UDP port (5556)")
    p.add_argument("--laser", metavar="DEVICE", help="laser serial port, e.g. /dev/ttyUSB0 or serial:///dev/pts/3")
    p.add_argument("--baud", type=positive_int, default=None, help="laser baud rate (115200)")
    p.add_argument("--cycle-ms", type=float, default=10.0, help=argparse.SUPPRESS)
    p.set_defaults(run=run)


def progress_printer(label: str, width: int = 30) -> Callable[..., None]:
    """A callable (done, total, extra="") drawing a one-line progress bar on a terminal (stderr)."""

    def show(done: int, total: int, extra: str = "") -> None:
        stream = sys.stderr
        if not stream.isatty():
            return
        filled = int(width * done / total) if total else width
        stream.write(f"\r{label} [{'#' * filled}{'.' * (width - filled)}] {done}/{total} {extra}\033[K")
        stream.flush()

    return show


def _devices(args: argparse.Namespace, profile: Profile) -> CellSpec:
    if args.rt is not None and args.cycle_ms != 10.0:
        raise InputError("--cycle-ms: only the simulated cell may run a cycle other than 10 ms")
    return CellSpec.from_options(rt=args.rt, local_port=args.local_port, laser=args.laser, baud=args.baud,
                                 connection=profile.connection, sim_seed=args.sim or 0)


def _done_before(path: str | Path, profile: Profile) -> int:
    if not os.path.exists(path) or os.path.getsize(path) == 0:
        return 0
    existing = load_samples(path, profile)
    return len(existing) + existing.bad_reads


def _run_with_progress(run: SamplingRun, label: str) -> RunSnapshot:
    show = progress_printer(label)
    while not run.join(0.1):
        s = run.snapshot()
        laser = "out of range" if s.laser_mm is None else f"{s.laser_mm:.3f} mm"
        show(s.done, s.total, f"ETA {s.eta_s:.0f} s, laser {laser}, bad reads {s.bad_reads}")
    s = run.snapshot()
    show(s.done, s.total, "")
    if sys.stderr.isatty():
        sys.stderr.write("\n")
    return s


def run(args: argparse.Namespace) -> int:
    profile = load_profile(args.profile)
    planes = parse_planes(args.planes, len(profile.planes))
    if args.poses is not None and args.seed is not None:
        raise InputError("--seed chooses random poses; it does not apply to --poses")
    poses = load_pose_option(args, profile, planes)
    skip = _done_before(args.out, profile) if args.resume else 0
    if not args.resume and os.path.exists(args.out) and os.path.getsize(args.out) > 0:
        raise InputError(f"{args.out}: file exists (use --resume to continue it, or choose another name)")
    wanted = args.count * len(planes) if poses is None else sum(k in planes for k in poses.planes)
    if skip >= wanted:
        print(f"{args.out}: already holds {skip} samples; nothing to do", file=sys.stderr)
        return 0
    spec = _devices(args, profile)
    cell = open_cell(profile, spec, period=args.cycle_ms / 1e3)
    # SIGTERM ends the run as Ctrl-C does: motion stopped, samples kept.
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    run = None
    try:
        move = plan_for_cell(cell, "calibration")
        print(SAFETY, file=sys.stderr)
        run = run_plan(cell, move)
        s = _run_with_progress(run, "to calibration position")
        if s.fault:
            raise cell.fault or DeviceError(s.fault)
        bias = measure_distance_bias(cell)
        if poses is None:
            plan = plan_for_cell(cell, "samples", count=args.count, fixed_distance_mm=args.fixed_distance,
                                 random_orientation=args.random_orientation, planes=planes, seed=args.seed,
                                 skip=skip, distance_bias_mm=bias)
        else:
            plan = plan_for_cell(cell, "poses", planes=planes, skip=skip, distance_bias_mm=bias,
                                 poses=(poses.counts, poses.planes))
        skipped = report_skipped(plan, poses)
        if not len(plan):
            print(f"{args.out}: already holds {skip} samples of these poses; nothing to do", file=sys.stderr)
            return 0
        print(f"{len(plan)} poses, {plan.via_points} messages, about {plan.duration_s:.0f} s "
              f"(readings {bias:+.1f} mm off the nominal model at the calibration position)", file=sys.stderr)
        run = run_plan(cell, plan, args.out, resume=args.resume or skip > 0,
                       comments=[f"planecal sample, profile {profile.path}, robot {spec.robot.url()}"
                                 + ("" if poses is None else f", poses {args.poses}")])
        s = _run_with_progress(run, "sampling")
        print(f"{s.samples} samples and {s.bad_reads} bad reads written to {args.out}; {skipped}", file=sys.stderr)
        if s.fault:
            raise cell.fault or DeviceError(s.fault)
        return 0
    except KeyboardInterrupt:
        if run is not None:
            run.stop()
            run.join(1.0)
        print(f"\ninterrupted: motion stopped; samples so far are in {args.out} (continue with --resume)",
              file=sys.stderr)
        return 130
    finally:
        cell.close()
