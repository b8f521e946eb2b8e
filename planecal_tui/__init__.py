"""planecal's terminal application (Textual), on top of planecal_core.

::

    make_app(profile="profiles/nachi_mc70.toml").run()
"""

from .app import PlanecalApp, make_app
from .session import CellChoice

__all__ = ["CellChoice", "PlanecalApp", "make_app"]
