"""The option parsers of `planecal_core.workflows.options` as argparse types."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from typing import TypeVar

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
