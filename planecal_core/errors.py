"""Errors that reach the user as one line, never as a traceback.

Each type carries the command line's exit status for it in `exit_code`:
2 for what the user gave (input, a model that cannot be used), 1 for what
could not be done with it (a device, a plan).
"""

from __future__ import annotations

from typing import ClassVar


class PlanecalError(Exception):
    """Base of every error that the CLI and the TUI show as one line."""

    #: The exit status of ``planecal`` when this error ends a command.
    exit_code: ClassVar[int] = 2


class InputError(PlanecalError):
    """A file, a key or a field that is not what was expected.

    The message names the place: ``file:line:column: what`` or
    ``file: key.path: what``.
    """

    exit_code: ClassVar[int] = 2


class ModelError(PlanecalError):
    """Parameters that the model cannot use (for example a plane through the origin)."""

    exit_code: ClassVar[int] = 2


class DeviceError(PlanecalError):
    """A device that stopped answering, faulted or cannot be reached."""

    exit_code: ClassVar[int] = 1


class PlanningError(PlanecalError):
    """A plan that cannot be made from where the robot is (no pose found, a path that collides)."""

    exit_code: ClassVar[int] = 1


class FitError(PlanecalError):
    """A fit that cannot be made from these data.

    Too few samples for the parameters, a beam of the initial model pointing
    away from its plane, outlier elimination leaving too few samples. The
    input was read correctly: more or other samples, or another profile, are
    the remedy.
    """

    exit_code: ClassVar[int] = 1
