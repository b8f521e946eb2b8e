"""``planecal tui``: the operator's terminal application."""

from __future__ import annotations

from ..errors import InputError
from ._args import number

_seed = number(int, lambda v: v >= 0, "a whole-number seed >= 0")


def add_parser(sub):
    p = sub.add_parser("tui", help="open the terminal application (sampling, optimization)")
    p.add_argument("--profile", help="robot and cell profile (TOML); without it the profile picker opens")
    cell = p.add_mutually_exclusive_group()
    cell.add_argument("--sim", nargs="?", type=_seed, const=0, metavar="SEED",
                      help="use the simulated cell with this seed (the default, seed 0)")
    cell.add_argument("--rt", metavar="HOST[:PORT]", help="the real cell's RT system (UDP)")
    p.add_argument("--laser", metavar="DEVICE", help="the laser's serial port or pyserial URL (with --rt)")
    p.add_argument("--samples", metavar="FILE", help="sample file offered first on the optimization screen")
    p.set_defaults(run=run)


def cell_from_args(args):
    """The `CellChoice` the arguments name (the simulated cell by default).

    Raises
    ------
    InputError
        An RT address or laser device the hardware layer cannot use.
    """
    from planecal_tui import CellChoice

    from ..hal import parse_laser_spec, parse_robot_spec

    if args.rt is None:
        if args.laser:
            raise InputError("--laser: only with --rt (the simulated cell has its own laser)")
        return CellChoice(robot=f"sim:{0 if args.sim is None else args.sim}")
    if not args.laser:
        raise InputError("--rt: give the laser's serial device too, e.g. --laser /dev/ttyUSB0")
    robot = args.rt if args.rt.startswith("udp://") else f"udp://{args.rt}"
    parse_robot_spec(robot)
    parse_laser_spec(args.laser)
    return CellChoice(robot=robot, laser=args.laser)


def run(args):
    from planecal_tui import make_app

    app = make_app(profile=args.profile, cell=cell_from_args(args), samples=args.samples)
    app.run()
    return app.return_code or 0
