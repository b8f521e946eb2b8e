"""The ``planecal`` command: one sub-command per job.

Every sub-command module has ``add_parser(subparsers)`` and ``run(args)``
returning the exit status. User mistakes (`PlanecalError`) end with one line
on stderr and status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

from ..errors import PlanecalError

#: What ``planecal`` with no arguments runs.
DEFAULT_ARGV = ("tui", "--profile", "profiles/nachi_mc70.toml", "--sim")


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        self.exit(2, f"planecal: {message}\n")


def build_parser():
    parser = _Parser(prog="planecal", description="Joint-offset calibration of industrial robots on a plane.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    # Every module of this package is one sub-command.
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        importlib.import_module(f".{info.name}", __name__).add_parser(sub)
    return parser


def main(argv=None):
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    args = parser.parse_args(argv or list(DEFAULT_ARGV))
    if args.command is None:
        parser.print_help()
        return 2
    try:
        return args.run(args)
    except PlanecalError as exc:
        print(f"planecal {args.command}: {exc}", file=sys.stderr)
        return getattr(exc, "exit_code", 2)
    except KeyboardInterrupt:
        print(f"planecal {args.command}: interrupted", file=sys.stderr)
        return 130
