"""The options both front ends take, parsed in one place.

Each parser turns an option's text into its value or raises `OptionError`
with what was expected, without naming the option: the command line puts
``argument --max-iterations:`` before it (`planecal_core.cli` wraps each
parser as an argparse type), the terminal application the field's label.
So ``planecal calibrate --max-iterations 0`` and the Optimize screen's
*Max iter.* field say the same::

    max_iterations("0")     # OptionError: expected a positive integer, got '0'
    subset_sizes("20,40")   # (20, 40); "auto": None, sizes chosen from the data
    joint_list("2,3,4,5")   # (2, 3, 4, 5)

Plate numbers depend on the profile: `check_poses` (``all`` or ``1,3``,
through `planecal_core.sampling.parse_planes`) reads them for both.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Generic, TypeVar

from ..errors import InputError

N = TypeVar("N", int, float)

#: The text of `subset_sizes` that lets the workflow choose the sizes from the data.
AUTO = "auto"


class OptionError(InputError):
    """An option's text that cannot be used; the message says what was expected (not the option's name)."""


@dataclass(frozen=True)
class Number(Generic[N]):
    """A parser of one number: `kind` of the text, accepted when finite and `test` holds.

    The text is plain ASCII without ``_``: Python's ``int`` and ``float``
    would also take ``1_000`` and other scripts' digits, which no one types
    on purpose.

    Attributes
    ----------
    kind : type
        ``int`` or ``float``.
    expected : str
        What the text must hold, e.g. ``"a positive integer"``.
    test : callable (value) -> bool
    """

    kind: Callable[[str], N]
    expected: str
    test: Callable[[N], bool]

    def __call__(self, text: str) -> N:
        """The value of `text`.

        Raises
        ------
        OptionError
        """
        try:
            if not _plain(text):
                raise ValueError(text)
            value = self.kind(text)
        except ValueError:
            raise OptionError(f"expected {self.expected}, got {text!r}") from None
        if not math.isfinite(value) or not self.test(value):
            raise OptionError(f"expected {self.expected}, got {text!r}")
        return value


def _plain(text: str) -> bool:
    """Text a number may be written in: ASCII, no ``_`` digit separators."""
    return text.isascii() and "_" not in text


def _integers(text: str) -> tuple[int, ...]:
    """``2,3,4`` as integers; ValueError for anything else (other scripts' digits, ``_`` included)."""
    if not _plain(text):
        raise ValueError(text)
    return tuple(int(t) for t in text.split(","))


positive_int = Number(int, "a positive integer", lambda v: v > 0)
nonneg_int = Number(int, "an integer >= 0", lambda v: v >= 0)
positive_float = Number(float, "a positive number", lambda v: v > 0)
nonneg_float = Number(float, "a number >= 0", lambda v: v >= 0)
#: Random seeds (numpy takes no negative one).
seed = Number(int, "a whole-number seed >= 0", lambda v: v >= 0)

# The options, by what they set.
samples_per_plane = positive_int
fixed_distance_mm = Number(float, "a distance in mm >= 0 (0 = random)", lambda v: v >= 0)
max_iterations = positive_int
improvement_limit = nonneg_float
outlier_sigma = positive_float
#: The Optimize screen's one control for outlier elimination: 0 turns it off.
outlier_threshold = Number(float, "a number of standard deviations >= 0 (0 = off)", lambda v: v >= 0)
repeats = positive_int
bootstrap = nonneg_int
holdout_share = Number(float, "a share between 0 and 1, e.g. 0.3", lambda v: 0 < v < 1)
gauge_length_mm = Number(float, "a length in mm between 0 and 2000", lambda v: 0 < v < 2000)
noise_mm = Number(float, "a reading noise in mm between 0 and 10", lambda v: 0 < v < 10)
rt_port = Number(int, "a port from 1 to 65535", lambda v: 0 < v < 65536)
local_port = Number(int, "a port from 0 (any free one) to 65535", lambda v: 0 <= v < 65536)
baud = Number(int, "a baud rate from 1 to 10000000", lambda v: 0 < v <= 10_000_000)


def joint_list(text: str) -> tuple[int, ...]:
    """``2,3,4,5`` as a tuple of distinct 1-based joint numbers.

    Raises
    ------
    OptionError
    """
    try:
        joints = _integers(text)
    except ValueError:
        raise OptionError(f"expected joint numbers like 2,3,4,5, got {text!r}") from None
    if not joints or any(j < 1 or j > 6 for j in joints) or len(set(joints)) != len(joints):
        raise OptionError(f"expected distinct joint numbers from 1 to 6, got {text!r}")
    return joints


def std_targets_mrad(text: str) -> dict[int, float]:
    """``2=0.15,3=0.05`` as 1-based joint -> wanted 1-sigma of its offset, mrad (positive, finite).

    Raises
    ------
    OptionError
    """
    expected = f"joint=mrad pairs like 2=0.15,3=0.05, got {text!r}"
    targets: dict[int, float] = {}
    for item in text.split(","):
        joint, equals, value = item.partition("=")
        try:
            j = _integers(joint.strip())
            mrad = positive_float(value.strip())
        except (ValueError, OptionError):
            raise OptionError(f"expected {expected}") from None
        if not equals or len(j) != 1 or not 1 <= j[0] <= 6 or j[0] in targets:
            raise OptionError(f"expected distinct joints from 1 to 6 in {expected}")
        targets[j[0]] = mrad
    return targets


def subset_sizes(text: str) -> tuple[int, ...] | None:
    """``30,50,100`` as a tuple of positive subset sizes; ``auto`` as None (chosen from the pool).

    Raises
    ------
    OptionError
    """
    if text.strip().lower() == AUTO:
        return None
    try:
        sizes = _integers(text)
    except ValueError:
        raise OptionError(f"expected subset sizes like 30,50,100,150, got {text!r}") from None
    if not sizes or any(s < 1 for s in sizes):
        raise OptionError(f"expected positive subset sizes, got {text!r}")
    return sizes


__all__ = [
    "AUTO", "Number", "OptionError", "baud", "bootstrap", "fixed_distance_mm", "gauge_length_mm", "holdout_share",
    "improvement_limit", "joint_list", "local_port", "max_iterations", "noise_mm", "nonneg_float", "nonneg_int",
    "outlier_sigma", "outlier_threshold", "positive_float", "positive_int", "repeats", "rt_port", "std_targets_mrad",
    "samples_per_plane", "seed", "subset_sizes",
]
