"""`Check` and `Choice`: a checkbox and a radio button whose glyph, not only its colour, says on or off.

Textual draws the same ``X`` or dot whether the box is on or off and tells
them apart by colour alone; on a monochrome terminal (or with ``NO_COLOR``)
the operator could not see which path is chosen or whether random
orientation is on.
"""

from __future__ import annotations

from typing import Any, ClassVar

from textual.widgets import Checkbox, RadioButton
from textual.widgets._toggle_button import ToggleButton


class _ShowsState(ToggleButton):
    """A toggle whose inner glyph is `ON` or `OFF`.

    Listed after the Textual class it changes: Textual takes a widget's CSS
    type names (which `RadioSet` queries and the default styles select) from
    the first base of each class only.
    """

    ON: ClassVar[str]
    OFF: ClassVar[str]

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.BUTTON_INNER = self.ON if self.value else self.OFF

    def watch_value(self) -> None:
        self.BUTTON_INNER = self.ON if self.value else self.OFF
        super().watch_value()


class Check(Checkbox, _ShowsState):
    """A checkbox drawn with ``X`` when on and blank when off."""

    ON = "X"
    OFF = " "


class Choice(RadioButton, _ShowsState):
    """A radio button drawn with a filled dot when chosen and a hollow one when not."""

    ON = "\u25cf"
    OFF = "\u25cb"
