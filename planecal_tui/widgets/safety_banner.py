"""`SafetyBanner`: where motion starts, say what makes it safe."""

from __future__ import annotations

from typing import Any

from textual.widgets import Static

from ..css import stylesheet

TEXT = ("The robot moves only while the pendant's enabling switch is held: that switch is the safety device, "
        "not this program. Stop: Esc or space.")


class SafetyBanner(Static):
    """The plain statement of seed 7.3.1: the enabling switch allows motion."""

    DEFAULT_CSS = stylesheet(__file__)

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(TEXT, **kwargs)
