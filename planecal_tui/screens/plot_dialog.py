"""`PlotDialog`: one plot on the whole screen."""

from __future__ import annotations

from typing import ClassVar

from textual.app import ComposeResult
from textual.binding import Binding, BindingType
from textual.screen import ModalScreen
from textual.widgets import Static

from .. import plotting
from ..css import stylesheet
from ..widgets import PlotView


class PlotDialog(ModalScreen[None]):
    """`figure` under `title`, as large as the terminal; Escape or Enter closes it.

    Parameters
    ----------
    title : str
    figure : plotting.Figure
    """

    DEFAULT_CSS = stylesheet(__file__)
    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("escape", "close", "Close"),
        Binding("enter", "close", "Close", show=False),
    ]

    def __init__(self, title: str, figure: plotting.Figure) -> None:
        super().__init__()
        self.plot_title = title
        self.figure = figure

    def compose(self) -> ComposeResult:
        view = PlotView(self.plot_title, id="plot")
        # The enlarged plot does not enlarge again: Enter closes it.
        view.can_focus = False
        view.show(self.figure)
        yield view
        yield Static("Esc closes the plot.", id="plot-foot")

    def action_close(self) -> None:
        """Back to the screen."""
        self.dismiss(None)
