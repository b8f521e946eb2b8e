"""The ``planecal`` command: one sub-command per job.

Every sub-command is a module with ``add_parser(subparsers)`` and
``run(args)`` returning the exit status: the modules of this package, and
those other packages register in the entry-point group ``planecal.commands``
(the terminal application registers ``tui`` there; this package never
imports it). ``planecal`` without arguments runs `DEFAULT_ARGV` when its
command is installed.

The commands are thin: they read their options (with the parsers of
`planecal_core.workflows.options`, as argparse types through `arg`) into a
request, run a workflow of `planecal_core.workflows` and print its outcome.
Every ``--profile`` names a file or a profile by name (``nachi_mc70``):
`planecal_core.workflows.open_profile` loads it.

Exit status: 0 when the command did its job; 2 for input that cannot be
used (a bad option is argparse's one line; a file, a key or a model is the
error's, `InputError` and `ModelError`); 1 when a device failed, a plan
could not be made or a fit failed (`DeviceError`, `PlanningError`,
`FitError`), each ending with one line on stderr (the error type's
`exit_code`), never a traceback; 130 when interrupted.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys
from collections.abc import Sequence
from importlib.metadata import entry_points
from types import ModuleType
from typing import NoReturn

from ..errors import PlanecalError
from ._args import arg

#: The entry-point group of sub-commands from other packages: name the command, value its module.
COMMAND_GROUP = "planecal.commands"
#: What ``planecal`` with no arguments runs.
DEFAULT_ARGV = ("tui", "--profile", "nachi_mc70", "--sim")


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        self.exit(2, f"planecal: {message}\n")


def commands() -> dict[str, ModuleType]:
    """Every sub-command's module by name: this package's, then the installed ones (which cannot replace them)."""
    found = {info.name: importlib.import_module(f".{info.name}", __name__)
             for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name) if not info.name.startswith("_")}
    for point in sorted(entry_points(group=COMMAND_GROUP), key=lambda p: p.name):
        found.setdefault(point.name, point.load())
    return found


def build_parser(modules: dict[str, ModuleType] | None = None) -> argparse.ArgumentParser:
    """The parser of the sub-commands of `modules` (default every one, `commands`)."""
    parser = _Parser(prog="planecal", description="Joint-offset calibration of industrial robots on a plane.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for module in (commands() if modules is None else modules).values():
        module.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``planecal`` with `argv` (default the process's arguments); returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    modules = commands()
    parser = build_parser(modules)
    if not argv and DEFAULT_ARGV[0] in modules:
        argv = list(DEFAULT_ARGV)
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    try:
        return int(args.run(args))
    except PlanecalError as exc:
        print(f"planecal {args.command}: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print(f"planecal {args.command}: interrupted", file=sys.stderr)
        return 130


__all__ = ["COMMAND_GROUP", "DEFAULT_ARGV", "arg", "build_parser", "commands", "main"]
