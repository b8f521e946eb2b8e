"""The option parsers of `planecal_core.workflows.options` as argparse types, and ``--overwrite``."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

from ..errors import InputError
from ..workflows import options
from ..workflows.options import OptionError

T = TypeVar("T")


def arg(parse: Callable[[str], T]) -> Callable[[str], T]:
    """`parse` as an argparse type: its `OptionError` becomes argparse's one line (``argument --x: expected ...``)."""

    def parse_argument(text: str) -> T:
        try:
            return parse(text)
        except OptionError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    return parse_argument


positive_int = arg(options.positive_int)
seed = arg(options.seed)
joint_list = arg(options.joint_list)


def add_overwrite(p: argparse.ArgumentParser) -> None:
    """``--overwrite``: the command may replace the files it writes."""
    p.add_argument("--overwrite", action="store_true", help="replace output files that exist (default: refuse)")


def refuse_existing(args: argparse.Namespace, *paths: str | Path | None) -> None:
    """Refuse, before any work is done, output files that exist unless ``--overwrite`` was given.

    Raises
    ------
    InputError
        Naming the first file that exists.
    """
    if args.overwrite:
        return
    for path in paths:
        if path is not None and Path(path).exists():
            raise InputError(f"{path}: file exists (use --overwrite to replace it)")
