"""Plots: whole-number axes for counts and iterations, and any plot enlarged with Enter."""

import re

import numpy as np

from planecal_tui import make_app, plotting
from planecal_tui.screens import OptimizationScreen, PathDialog, PlotDialog
from planecal_tui.widgets import PlotView
from tests.support.paths import ROOT
from tests.support.tui import settle, type_into

ANSI = re.compile(r"\x1b\[[0-9;]*m")


def axis_labels(text):
    """The labels left of the y axis, one per tick."""
    return [line.split("┤")[0].strip() for line in ANSI.sub("", text).splitlines() if "┤" in line]


def test_a_histogram_counts_in_whole_numbers_and_says_so():
    rng = np.random.default_rng(3)
    text = plotting.render(plotting.Histogram(rng.normal(size=40)), "error", 60, 14)
    labels = axis_labels(text)
    assert len(labels) >= 2 and all(label.isdigit() for label in labels), labels
    assert "count" in ANSI.sub("", text)


def test_iterations_are_whole_numbers_on_the_x_axis():
    text = ANSI.sub("", plotting.render(plotting.Curve(np.arange(6), np.logspace(0, -3, 6), "iteration",
                                                       log_y=True), "max error", 60, 12))
    below_axis = text.splitlines()[text.splitlines().index(next(line for line in text.splitlines()
                                                                 if "└" in line)) + 1]
    assert below_axis.split() and all(label.isdigit() for label in below_axis.split()), below_axis


async def test_a_plot_takes_the_focus_and_enter_enlarges_it(tmp_path):
    app = make_app(profile=ROOT / "profiles" / "nachi_mc70.toml", save_dir=tmp_path, start="optimization")
    async with app.run_test(size=(80, 24)) as pilot:
        assert isinstance(app.screen, OptimizationScreen)
        await pilot.press("ctrl+o")
        assert isinstance(app.screen, PathDialog)
        await type_into(pilot, str(ROOT / "examples" / "mc70_samples.txt"))
        await pilot.press("enter")
        await settle(pilot)
        app.screen.query_one("#tabs").active = "plots"
        await pilot.pause()
        plot = app.screen.query_one("#plot-distances", PlotView)
        assert plot.size.height > 0
        plot.focus()
        await pilot.press("enter")
        await pilot.pause()
        assert isinstance(app.screen, PlotDialog) and app.screen.figure is plot.figure
        enlarged = app.screen.query_one(PlotView)
        assert enlarged.size.height > plot.size.height
        await pilot.press("escape")
        await pilot.pause()
        assert isinstance(app.screen, OptimizationScreen)
