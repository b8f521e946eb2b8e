"""``planecal tui``: the operator's terminal application.

Registered in the ``planecal.commands`` entry-point group (pyproject.toml),
so that ``planecal`` offers it without planecal_core importing this package.
The application itself is imported only when the command runs.
"""

from __future__ import annotations

import argparse

from planecal_core.cli import arg
from planecal_core.hal import CellSpec, ConnectionSettings
from planecal_core.profile import ConnectionSection
from planecal_core.workflows import open_profile, options


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add ``planecal tui`` to the command line's sub-commands."""
    p = sub.add_parser("tui", help="open the terminal application (sampling, optimization)")
    p.add_argument("--profile", help="robot and cell profile (a TOML file or a name such as nachi_mc70); without "
                                     "it the profile picker opens")
    cell = p.add_mutually_exclusive_group()
    cell.add_argument("--sim", nargs="?", type=arg(options.seed), const=0, metavar="SEED",
                      help="use the simulated cell with this seed (the default, seed 0)")
    cell.add_argument("--rt", metavar="HOST[:PORT]", help="the real cell's RT system (UDP)")
    p.add_argument("--laser", metavar="DEVICE", help="the laser's serial port or pyserial URL (with --rt)")
    p.add_argument("--samples", metavar="FILE", help="sample file offered first on the optimization screen")
    p.set_defaults(run=run)


def cell_spec_from_args(args: argparse.Namespace, connection: ConnectionSettings = ConnectionSection()) -> CellSpec:
    """The cell the arguments name (the simulated cell by default), `connection` filling what they leave out.

    Raises
    ------
    InputError
        An RT address or laser device the hardware layer cannot use.
    """
    return CellSpec.from_options(rt=args.rt, laser=args.laser, connection=connection,
                                 sim_seed=0 if args.sim is None else args.sim)


def run(args: argparse.Namespace) -> int:
    """Open the application until the operator quits; its exit status."""
    from .app import make_app
    from .session import CellChoice

    profile = None if args.profile is None else open_profile(args.profile)
    connection = ConnectionSection() if profile is None else profile.connection
    app = make_app(profile=profile, cell=CellChoice(cell_spec_from_args(args, connection)), samples=args.samples)
    app.run()
    return app.return_code or 0
