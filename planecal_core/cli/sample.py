"""``planecal sample``: drive the cell to random or planned poses and record each reading.

The robot first goes to the calibration position, then to N random poses
on each chosen plate (``--count``) or to the poses of a pose file in order
(``--poses``, e.g. ``planecal plan --out``'s); every sample is on disk as
soon as it is taken. The sequence is `planecal_core.workflows.start_sampling`'s.
"""

from __future__ import annotations

import argparse
import signal
import sys
from collections.abc import Callable
from pathlib import Path

from ..errors import InputError
from ..hal import CYCLE, CellSpec
from ..hal.rt_protocol import RT_PORT
from ..profile import Profile
from ..workflows import (
    MOTION,
    PoseRequest,
    SamplingOutcome,
    SamplingRequest,
    SamplingSession,
    SessionEventKind,
    check_sampling,
    drain,
    open_profile,
    options,
    start_sampling,
)
from ._args import arg, seed

#: How often the progress line is redrawn, s.
POLL_PERIOD = 0.1

#: A progress line: (done, total, extra text).
Progress = Callable[..., None]


def add_pose_options(p: argparse.ArgumentParser) -> None:
    """The options of a `PoseRequest` (``sample``, ``simulate``)."""
    source = p.add_mutually_exclusive_group(required=True)
    source.add_argument("--count", type=arg(options.samples_per_plane), help="random poses: samples per plane")
    source.add_argument("--poses", type=Path, metavar="POSES.txt",
                        help="the poses of a pose file (q1..q6 plane, from planecal plan --out) in order")
    p.add_argument("--fixed-distance", type=arg(options.fixed_distance_mm), default=0.0, metavar="MM",
                   help="measure at this distance (default 0: random in the sensor's range)")
    group = p.add_mutually_exclusive_group()
    group.add_argument("--random-orientation", dest="random_orientation", action="store_true", default=True,
                       help="beam within the profile's cone about the plate normal (default)")
    group.add_argument("--perpendicular", dest="random_orientation", action="store_false",
                       help="beam always perpendicular to the plate")
    p.add_argument("--planes", default="all", help="planes visited in turn (of --poses: whose poses): all or e.g. 1,2")


def pose_request(args: argparse.Namespace, pose_seed: int | None = None) -> PoseRequest:
    """The `PoseRequest` of the options of `add_pose_options`."""
    return PoseRequest(args.count, args.poses, args.fixed_distance, args.random_orientation, args.planes, pose_seed)


def print_warnings(warnings: tuple[str, ...]) -> None:
    for warning in warnings:
        print(f"warning: {warning}", file=sys.stderr)


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add ``planecal sample`` to the command line's sub-commands."""
    p = sub.add_parser("sample", help="sample the cell: random or planned poses and their laser readings")
    p.add_argument("--profile", required=True, help="robot and cell profile (TOML), or a packaged one by name")
    add_pose_options(p)
    p.add_argument("--out", type=Path, required=True, metavar="FILE", help="sample file (text, or .csv)")
    p.add_argument("--resume", action="store_true",
                   help="continue an interrupted file up to --count per plane, or with the rest of --poses")
    p.add_argument("--seed", type=seed, default=None, help="seed of the random poses (not with --poses)")
    device = p.add_mutually_exclusive_group()
    device.add_argument("--sim", nargs="?", const=0, type=seed, metavar="SEED",
                        help="the simulated cell (default when --rt is not given)")
    device.add_argument("--rt", metavar="HOST[:PORT]", help=f"the RT system (port {RT_PORT} by default)")
    p.add_argument("--local-port", type=arg(options.local_port), default=None, metavar="P",
                   help="the PC's UDP port (5556)")
    p.add_argument("--laser", metavar="DEVICE", help="laser serial port, e.g. /dev/ttyUSB0 or serial:///dev/pts/3")
    p.add_argument("--baud", type=arg(options.baud), default=None, help="laser baud rate (115200)")
    p.add_argument("--cycle-ms", type=float, default=CYCLE * 1e3, help=argparse.SUPPRESS)
    p.set_defaults(run=run)


def progress_printer(label: str, width: int = 30) -> Progress:
    """A callable (done, total, extra="") drawing a one-line progress bar on a terminal (stderr)."""

    def show(done: int, total: int, extra: str = "") -> None:
        stream = sys.stderr
        if not stream.isatty():
            return
        filled = int(width * done / total) if total else width
        stream.write(f"\r{label} [{'#' * filled}{'.' * (width - filled)}] {done}/{total} {extra}\033[K")
        stream.flush()

    return show


def end_progress_line() -> None:
    if sys.stderr.isatty():
        sys.stderr.write("\n")


def _cell(args: argparse.Namespace, profile: Profile) -> CellSpec:
    if args.rt is not None and args.cycle_ms != CYCLE * 1e3:
        raise InputError("--cycle-ms: only the simulated cell may run a cycle other than 10 ms")
    return CellSpec.from_options(rt=args.rt, local_port=args.local_port, laser=args.laser, baud=args.baud,
                                 connection=profile.connection, sim_seed=args.sim or 0)


def follow(session: SamplingSession) -> SamplingOutcome:
    """Print the session's notices and a progress bar for each move until it ends; its outcome."""
    bars = {phase: progress_printer(phase.value) for phase in MOTION}
    while True:
        finished = session.join(POLL_PERIOD)
        for event in drain(session.events):
            if event.kind in (SessionEventKind.NOTICE, SessionEventKind.SKIPPED):
                print(event.text, file=sys.stderr)
            elif event.kind is SessionEventKind.MOVED and event.snapshot is not None:
                bars[event.phase](event.snapshot.done, event.snapshot.total, "")
                end_progress_line()
        now = session.snapshot()
        s = now.run
        if s is not None and not s.finished:
            laser = "out of range" if s.laser_mm is None else f"{s.laser_mm:.3f} mm"
            bars[now.phase](s.done, s.total, f"ETA {s.eta_s:.0f} s, laser {laser}, bad reads {s.bad_reads}")
        if finished:
            return session.outcome()


def run(args: argparse.Namespace) -> int:
    """Check everything, then move and sample; the exit status."""
    profile = open_profile(args.profile)
    spec = _cell(args, profile)
    comment = f"planecal sample, profile {profile.path}, robot {spec.robot.url()}"
    request = SamplingRequest(profile, spec, args.out, pose_request(args, args.seed), args.resume,
                              period=args.cycle_ms / 1e3,
                              comments=(comment + ("" if args.poses is None else f", poses {args.poses}"),))
    check = check_sampling(request)
    print_warnings(check.warnings)
    if check.complete:
        check.close()
        print(f"{args.out}: already holds {check.skip} samples; nothing to do", file=sys.stderr)
        return 0
    # SIGTERM ends the run as Ctrl-C does: motion stopped, samples kept.
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    session = start_sampling(request, check)
    try:
        outcome = follow(session)
    except KeyboardInterrupt:
        session.stop()
        session.join()
        # A run stopped before its first sample leaves no file (`SampleWriter`): nothing to resume.
        kept = f"samples so far are in {args.out} (continue with --resume)" if Path(args.out).exists() else \
            f"no sample taken, {args.out} not written"
        print(f"\ninterrupted: motion stopped; {kept}", file=sys.stderr)
        return 130
    if outcome.nothing_to_do:
        print(f"{args.out}: already holds {check.skip} samples of these poses; nothing to do", file=sys.stderr)
        return 0
    if outcome.sampled:
        print(f"{outcome.samples} samples and {outcome.bad_reads} bad reads written to {args.out}; {outcome.skipped}",
              file=sys.stderr)
    if outcome.error is not None:
        raise outcome.error
    return 0


__all__ = ["add_parser", "add_pose_options", "follow", "pose_request", "progress_printer", "run"]
