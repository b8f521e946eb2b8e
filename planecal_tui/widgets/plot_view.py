"""`PlotView`: a plotext figure drawn to fit the widget, redrawn on resize; Enter asks for it enlarged."""

from __future__ import annotations

from typing import Any, ClassVar

from rich.text import Text
from textual.binding import Binding, BindingType
from textual.message import Message
from textual.widget import Widget

from .. import plotting
from ..css import stylesheet


class PlotView(Widget):
    """Shows one figure of the plotting adapter, or a placeholder.

    Parameters
    ----------
    title : str
    placeholder : str
        Shown while there is nothing to plot.
    """

    DEFAULT_CSS = stylesheet(__file__)
    # Focusable, so that Tab reaches a plot and Enter shows it on the whole screen.
    can_focus = True
    BINDINGS: ClassVar[list[BindingType]] = [Binding("enter", "enlarge", "Enlarge")]

    class Enlarge(Message):
        """Show this plot's figure on the whole screen."""

        def __init__(self, title: str, figure: plotting.Figure) -> None:
            super().__init__()
            self.title = title
            self.figure = figure

    def __init__(self, title: str, placeholder: str = "no data yet", **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.plot_title = title
        self.placeholder = placeholder
        self.figure: plotting.Figure | None = None
        # plotext is slow enough to cache: (figure, width, height, text).
        self._drawn: tuple[plotting.Figure, int, int, str | None] | None = None

    def show(self, figure: plotting.Figure | None) -> None:
        """Draw `figure` (a `plotting.Histogram`, `Curve` or `Lines`; None clears)."""
        self.figure = figure
        self._drawn = None
        self.refresh()

    def action_enlarge(self) -> None:
        """Ask for the figure on the whole screen (the app shows it)."""
        if self.figure is not None:
            self.post_message(self.Enlarge(self.plot_title, self.figure))

    def render(self) -> Text:
        width, height = self.content_size
        if self.figure is None:
            return Text(f"{self.plot_title}\n{self.placeholder}", style="dim")
        if self._drawn is None or self._drawn[:3] != (self.figure, width, height):
            self._drawn = (self.figure, width, height, plotting.render(self.figure, self.plot_title, width, height))
        text = self._drawn[3]
        if text is None:
            return Text(f"{self.plot_title}\n(enlarge the terminal to see this plot)", style="dim")
        return Text.from_ansi(text, no_wrap=True, end="")
