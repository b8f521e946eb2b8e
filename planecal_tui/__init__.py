"""planecal's terminal application (Textual), on top of planecal_core.

::

    make_app(profile="nachi_mc70").run()

`planecal_tui.command` is the ``planecal tui`` command; ``planecal`` loads
it for every command line, so this package loads the application itself
(and Textual) only when one of its names is first used.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .app import PlanecalApp, make_app
    from .session import CellChoice

__all__ = ["CellChoice", "PlanecalApp", "make_app"]


def __getattr__(name: str) -> Any:
    if name in ("PlanecalApp", "make_app"):
        from . import app

        return getattr(app, name)
    if name == "CellChoice":
        from . import session

        return session.CellChoice
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
