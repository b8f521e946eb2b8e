"""Reading the screens' input fields with the workflows' option parsers, with errors that name the field."""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

from textual.widgets import Input

from planecal_core.workflows.options import OptionError

T = TypeVar("T")


class FieldError(Exception):
    """A field holds a value that cannot be used; the message names the field."""


def read_field(field: Input, label: str, parse: Callable[[str], T]) -> T:
    """The value of an `Input` read by `parse` (one of `planecal_core.workflows.options`).

    Parameters
    ----------
    field : textual.widgets.Input
    label : str
        The field's name, for the message.
    parse : callable (str) -> value
        Raises `OptionError` with what was expected.

    Raises
    ------
    FieldError
        ``label: expected ..., got '...'``: the command line's message for the same option.
    """
    try:
        return parse(field.value.strip())
    except OptionError as exc:
        raise FieldError(f"{label}: {exc}") from None
