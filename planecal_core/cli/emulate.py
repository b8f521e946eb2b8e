"""``planecal emulate rt laser``: a simulated cell behind the real protocols.

Serves the RT system's UDP protocol on loopback and the Omron ZS serial
protocol on a pseudo-terminal, both backed by one simulated cell, until
Ctrl-C. The real drivers connect to them as to the real cell.
"""

from __future__ import annotations

import argparse
import signal
import threading

from ..errors import InputError
from ..hal.motion_process import raise_priority
from ..hal.rt_protocol import RT_PORT
from ..sim import LaserEmulator, RtEmulator, SimCell, make_truth
from ..truth import save_truth
from ..workflows import open_profile, options
from ._args import add_overwrite, arg, refuse_existing, seed


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add ``planecal emulate`` to the command line's sub-commands."""
    p = sub.add_parser("emulate", help="serve a simulated cell over UDP (rt) and a pty (laser)")
    p.add_argument("devices", nargs="+", choices=("rt", "laser"), help="what to serve: rt, laser or both")
    p.add_argument("--profile", required=True, help="robot and cell profile (TOML), or a packaged one by name")
    p.add_argument("--seed", type=seed, default=0, help="seeds the hidden truth and the noise")
    p.add_argument("--rt-port", type=arg(options.local_port), default=RT_PORT,
                   help=f"UDP port of the RT system (default {RT_PORT}; 0: any free one)")
    p.add_argument("--reply-port", type=arg(options.rt_port), default=None,
                   help="answer to this port (the real RT system answers to 5556) instead of the sender's")
    p.add_argument("--truth", metavar="TRUTH.json", help="write the hidden truth here")
    add_overwrite(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Serve the devices until Ctrl-C or SIGTERM; the exit status."""
    refuse_existing(args, args.truth)
    profile = open_profile(args.profile)
    truth = make_truth(profile, args.seed)
    if args.truth:
        save_truth(truth, args.truth, overwrite=args.overwrite)
    cell = SimCell(profile, truth=truth, seed=args.seed)
    # It stands in for a real-time system: a starved emulator would look like a silent RT system.
    raise_priority()
    servers: list[RtEmulator | LaserEmulator] = []
    try:
        if "rt" in args.devices:
            try:
                rt = RtEmulator(cell, port=args.rt_port, reply_port=args.reply_port).start()
            except OSError as exc:
                raise InputError(f"--rt-port {args.rt_port}: cannot listen: {exc.strerror or exc}") from None
            servers.append(rt)
            print(f"rt: {rt.spec.name}", flush=True)
        if "laser" in args.devices:
            laser = LaserEmulator(cell).start()
            servers.append(laser)
            print(f"laser: {laser.path}", flush=True)
        print("emulating until Ctrl-C", flush=True)
        done = threading.Event()
        signal.signal(signal.SIGTERM, lambda *_: done.set())
        try:
            done.wait()
        except KeyboardInterrupt:
            pass
        return 0
    finally:
        for server in servers:
            server.close()
