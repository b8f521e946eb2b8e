"""The analysis screen and the report, on the shipped example data set."""

import json

import numpy as np
from textual.widgets import DataTable, Input

from planecal_core.analysis import subset_analysis
from planecal_tui import make_app
from planecal_tui.screens import AnalysisScreen, PathDialog
from planecal_tui.widgets import PlotView
from tests.support.paths import ROOT
from tests.support.tui import message, settle, type_into, wait_until

PROFILE = ROOT / "profiles" / "nachi_mc70.toml"
SAMPLES = ROOT / "examples" / "mc70_samples.txt"


async def test_subset_analysis_then_report(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    app = make_app(profile=PROFILE, samples=SAMPLES, start="optimization")
    async with app.run_test(size=(100, 30)) as pilot:
        await pilot.press("ctrl+r")
        await settle(pilot)
        result = app.screen.result
        await pilot.press("f5")
        screen = app.screen
        assert isinstance(screen, AnalysisScreen)
        screen.query_one("#sizes", Input).focus()
        await type_into(pilot, "20,40")
        screen.query_one("#repeats", Input).focus()
        await type_into(pilot, "4")
        await pilot.press("ctrl+r")
        await wait_until(pilot, lambda: app.session.analysis is not None, "the subset analysis")
        table = screen.query_one("#spread", DataTable)
        assert [str(table.get_row_at(i)[0]) for i in range(table.row_count)] == ["20", "40"]
        # The same subsets as the core draws from the same seed.
        expected = subset_analysis(result.profile, result.samples, sizes=[20, 40], repeats=4, result=result,
                                   rng=np.random.default_rng(0))
        sizes, std, _ = expected.joint_spread_by_size()
        assert str(table.get_row_at(1)[2]) == f"{std[1, 0] * 1e3:.4f}"
        # Every note of the analysis, whole (they scroll, never cut).
        notes = str(screen.query_one("#notes").render())
        assert expected.warnings and all(f"• {w}" in notes for w in expected.warnings)
        np.testing.assert_allclose(screen.query_one("#plot-spread", PlotView).figure.ys, std.T * 1e3)

        await pilot.press("f4", "ctrl+b")
        assert isinstance(app.screen, PathDialog)
        await type_into(pilot, "r.md")
        await pilot.press("enter")
        await wait_until(pilot, lambda: "Report written" in message(app), "the report")
    # The report carries the analysis just shown, figure for figure.
    subsets = json.loads((tmp_path / "r.json").read_text())["subsets"]
    assert [s["size"] for s in subsets["sizes"]] == [20, 40] and subsets["pool_size"] == result.samples_used
    shown = [[p["std"] for p in s["parameters"] if p["kind"] == "joint_offset"] for s in subsets["sizes"]]
    np.testing.assert_allclose(shown, std, rtol=1e-12)
    text = (tmp_path / "r.md").read_text()
    assert "## Subset analysis (seed 9.3)" in text
    assert f"| 40 | joint2 | {expected.row(40).mean[0] * 1e3:.4f} | {std[1, 0] * 1e3:.4f} |" in text


async def test_analysis_needs_an_optimization_and_good_sizes():
    app = make_app(profile=PROFILE, start="analysis")
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.press("ctrl+r")
        assert "No optimization yet" in message(app)
        app.session.calibration = object()  # anything: the sizes are checked first
        app.screen.query_one("#sizes", Input).focus()
        await type_into(pilot, "ten")
        await pilot.press("ctrl+r")
        # The command line's message for --sizes, after the field's name.
        assert message(app) == "Subset sizes: expected subset sizes like 30,50,100,150, got 'ten'"
