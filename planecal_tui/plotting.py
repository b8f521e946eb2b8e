"""The plotting adapter: the one module that talks to plotext (5.x).

Figures are plain data (`Histogram`, `Curve`, `Lines`); `render` draws one with
plotext's ``build()`` into a string with ANSI colours, which the `PlotView`
widget turns into rich text at whatever size it has. plotext keeps its figure
in module state, so figures are drawn only from Textual's thread.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import plotext as plt
from numpy.typing import NDArray

from planecal_core.report_text import histogram_counts

#: Below this many cells a plot is unreadable; the widget says so instead.
MIN_WIDTH, MIN_HEIGHT = 24, 7
#: Rows of a plot that are not the plot area: title, frame, tick labels, axis label.
FRAME_ROWS = 5
#: What a figure plots: measured values, or counts such as subset sizes and iterations.
Numbers = NDArray[np.float64] | NDArray[np.int64]


class Figure(Protocol):
    """What `render` draws: a figure that draws itself into plotext's current plot."""

    def draw(self, width: int, height: int) -> bool:
        """Draw into plotext's `width` x `height` cell figure; False when there is nothing finite to draw."""
        ...


@dataclass(frozen=True, eq=False)
class Histogram:
    """A histogram of finite values.

    Attributes
    ----------
    values : ndarray, shape (n,)
    bins : int
    """

    values: Numbers
    bins: int = 20

    def draw(self, width: int, height: int) -> bool:
        """Bars of the counts, four labelled ticks; the y axis in whole counts."""
        if not np.isfinite(np.asarray(self.values, dtype=float)).any():
            return False
        counts, edges = histogram_counts(self.values, bins=self.bins)
        centres = (edges[:-1] + edges[1:]) / 2
        plt.bar(centres.tolist(), counts.tolist(), width=1.0, marker="hd")
        ticks = np.linspace(edges[0], edges[-1], 4)
        plt.xticks(ticks.tolist(), [_tick(t, ticks) for t in ticks])
        _whole_ticks(plt.yticks, int(counts.max()), most=_fitting_ticks(height - FRAME_ROWS))
        plt.ylabel("count")
        return True


@dataclass(frozen=True, eq=False)
class Curve:
    """A line through points, optionally on a logarithmic y axis.

    Attributes
    ----------
    x, y : ndarray, shape (n,)
    xlabel : str
    log_y : bool
    """

    x: Numbers
    y: Numbers
    xlabel: str
    log_y: bool = False

    def draw(self, width: int, height: int) -> bool:
        """The finite points (positive ones on a log axis), joined."""
        x = np.asarray(self.x, dtype=float)
        y = np.asarray(self.y, dtype=float)
        keep = np.isfinite(x) & np.isfinite(y) & ((y > 0) if self.log_y else True)
        if not keep.any():
            return False
        if self.log_y:
            plt.yscale("log")
        plt.plot(x[keep].tolist(), y[keep].tolist(), marker="braille")
        plt.scatter(x[keep].tolist(), y[keep].tolist(), marker="dot")
        if np.all(x[keep] == np.round(x[keep])):
            # Iterations and sizes are whole numbers: no 1.2 or 2.5 on their axis.
            _whole_ticks(plt.xticks, int(x[keep].max()), int(x[keep].min()), most=_fitting_ticks(width // 4))
        plt.xlabel(self.xlabel)
        return True


@dataclass(frozen=True, eq=False)
class Lines:
    """Several labelled series over one x, optionally on a logarithmic y axis.

    Attributes
    ----------
    x : ndarray, shape (n,)
    ys : ndarray, shape (n_series, n)
    labels : list of str
    xlabel : str
    log_y : bool
    """

    x: Numbers
    ys: Numbers
    labels: list[str]
    xlabel: str
    log_y: bool = False

    def draw(self, width: int, height: int) -> bool:
        """One line per series, through its finite points."""
        x = np.asarray(self.x, dtype=float)
        drawn = False
        if self.log_y:
            plt.yscale("log")
        for y, label in zip(np.asarray(self.ys, dtype=float), self.labels):
            keep = np.isfinite(x) & np.isfinite(y) & ((y > 0) if self.log_y else True)
            if keep.any():
                plt.plot(x[keep].tolist(), y[keep].tolist(), marker="braille", label=label)
                drawn = True
        plt.xlabel(self.xlabel)
        return drawn


def _fitting_ticks(room: int) -> int:
    """How many ticks `room` rows (or label widths) hold with a gap between each: 2 to 5.

    With more ticks than room plotext drops some, and which ones varies from
    one process to the next.
    """
    return max(2, min(5, room // 2 + 1))


def _whole_ticks(set_ticks: Callable[[list[float], list[str]], None], high: int, low: int = 0,
                 most: int = 5) -> None:
    """At most `most` ticks on whole numbers from `low` to `high` (counts, iterations)."""
    step = max(1, -(-(high - low) // (most - 1)))
    ticks = list(range(low, high + 1, step))
    set_ticks([float(t) for t in ticks], [str(t) for t in ticks])


def _tick(value: float, ticks: NDArray[np.float64]) -> str:
    """A short label: as many decimals as the tick spacing needs."""
    step = abs(ticks[1] - ticks[0]) if len(ticks) > 1 else abs(value)
    decimals = max(0, min(6, 1 - int(np.floor(np.log10(step))))) if step > 0 else 0
    return f"{value:.{decimals}f}"


def render(figure: Figure, title: str, width: int, height: int) -> str | None:
    """Draw `figure` in a `width` x `height` cell box.

    Parameters
    ----------
    figure : Histogram, Curve or Lines
    title : str
    width, height : int
        Terminal cells.

    Returns
    -------
    str or None
        plotext's output with ANSI colours; None when the box is too small or
        the figure has no finite data.
    """
    if width < MIN_WIDTH or height < MIN_HEIGHT:
        return None
    plt.clear_figure()
    plt.theme("pro")
    plt.plotsize(width, height)
    plt.title(title)
    drawn = figure.draw(width, height)
    text: str | None = plt.build() if drawn else None
    plt.clear_figure()
    return text
