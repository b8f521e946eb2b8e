"""Reading numbers from the screens' input fields, with errors that name them."""

from __future__ import annotations

import math


class FieldError(Exception):
    """A field holds a value that cannot be used; the message names the field."""


def read_number(field, name, expected, kind=float, test=None):
    """The value of an `Input` as `kind`, checked by `test`.

    Parameters
    ----------
    field : textual.widgets.Input
    name : str
        The field's label, for the message.
    expected : str
        What it must hold, e.g. ``"a number >= 0"``.
    kind : type
        ``int`` or ``float``.
    test : callable (value) -> bool, optional

    Raises
    ------
    FieldError
    """
    text = field.value.strip()
    try:
        value = kind(text)
    except ValueError:
        raise FieldError(f"{name}: expected {expected}, got {text!r}") from None
    if not math.isfinite(value) or (test is not None and not test(value)):
        raise FieldError(f"{name}: expected {expected}, got {text!r}")
    return value
