"""`PlotView`: a plotext figure drawn to fit the widget, redrawn on resize."""

from __future__ import annotations

from rich.text import Text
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

    def __init__(self, title, placeholder="no data yet", **kwargs):
        super().__init__(**kwargs)
        self.plot_title = title
        self.placeholder = placeholder
        self.figure = None
        self._drawn = None  # (figure, width, height, text): plotext is slow enough to cache

    def show(self, figure):
        """Draw `figure` (a `plotting.Histogram` or `plotting.Curve`; None clears)."""
        self.figure = figure
        self._drawn = None
        self.refresh()

    def render(self):
        width, height = self.content_size
        if self.figure is None:
            return Text(f"{self.plot_title}\n{self.placeholder}", style="dim")
        if self._drawn is None or self._drawn[:3] != (self.figure, width, height):
            self._drawn = (self.figure, width, height, plotting.render(self.figure, self.plot_title, width, height))
        text = self._drawn[3]
        if text is None:
            return Text(f"{self.plot_title}\n(enlarge the terminal to see this plot)", style="dim")
        return Text.from_ansi(text, no_wrap=True, end="")
