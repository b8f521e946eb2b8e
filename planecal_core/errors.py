"""Errors that reach the user as one line, never as a traceback."""

from __future__ import annotations

from typing import ClassVar


class PlanecalError(Exception):
    """Base of every error that the CLI and the TUI show as one line."""


class InputError(PlanecalError):
    """A file, a key or a field that is not what was expected.

    The message names the place: ``file:line:column: what`` or
    ``file: key.path: what``.
    """


class ModelError(PlanecalError):
    """Parameters that the model cannot use (for example a plane through the origin)."""


class DeviceError(PlanecalError):
    """A device that stopped answering, faulted or cannot be reached."""


class FitError(PlanecalError):
    """A fit that cannot be made from these data.

    Too few samples for the parameters, a beam of the initial model pointing
    away from its plane, outlier elimination leaving too few samples. The
    input was read correctly: more or other samples, or another profile, are
    the remedy.
    """

    exit_code: ClassVar[int] = 1
