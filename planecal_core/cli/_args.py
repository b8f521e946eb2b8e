"""Argument types shared by the sub-commands: each names what it expected."""

from __future__ import annotations

import argparse
import math


def number(kind, test, what):
    """An argparse type: `kind` of the text, accepted when `test` holds."""

    def parse(text):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        if not test(value):
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
        return value

    return parse


positive_int = number(int, lambda v: v > 0, "a positive integer")
positive_float = number(float, lambda v: 0 < v < math.inf, "a positive number")
nonneg_float = number(float, lambda v: 0 <= v < math.inf, "a number >= 0")


def joint_list(text):
    """``2,3,4,5`` as a tuple of distinct 1-based joint numbers."""
    try:
        joints = tuple(int(t) for t in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected joint numbers like 2,3,4,5, got {text!r}") from None
    if not joints or any(j < 1 or j > 6 for j in joints) or len(set(joints)) != len(joints):
        raise argparse.ArgumentTypeError(f"expected distinct joint numbers from 1 to 6, got {text!r}")
    return joints
