"""How a worker's exception reads in a screen's message line."""

from __future__ import annotations

from planecal_core import PlanecalError


def error_text(error: BaseException) -> str:
    """One line for the operator: a user's mistake as itself, anything else as a bug to report."""
    if isinstance(error, PlanecalError):
        return str(error)
    return f"unexpected error (please report it): {type(error).__name__}: {error}"
