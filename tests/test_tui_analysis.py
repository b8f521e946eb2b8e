"""The analysis screen and the report, on the shipped example data set."""

import json

import numpy as np
from textual.widgets import DataTable, Input

from planecal_core.analysis import subset_analysis
from planecal_core.cli import main
from planecal_core.sim import simulate_samples
from planecal_core.workflows import CalibrateRequest, ReportRequest, SubsetSpec, build_report, choose_subset_sizes
from planecal_tui import make_app
from planecal_tui.screens import AnalysisScreen, PathDialog
from planecal_tui.widgets import BootstrapTable, GaugeTable, HoldoutTable, PlotView
from planecal_tui.widgets.parameter_table import fixed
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
        await type_into(pilot, "auto")
        app.screen.query_one("#bootstrap", Input).focus()
        await type_into(pilot, "-1")
        await pilot.press("ctrl+r")
        # planecal analyze --bootstrap's message.
        assert message(app) == "Bootstrap: expected an integer >= 0, got '-1'"


def cells(table):
    return [[str(c) for c in table.get_row_at(i)] for i in range(table.row_count)]


async def show_tab(pilot, tab):
    """Switch the analysis screen to `tab` with ctrl+t, as the operator does."""
    screen = pilot.app.screen
    for _ in range(4):
        if screen.query_one("#tabs").active == tab:
            break
        await pilot.press("ctrl+t")
    await pilot.pause()
    assert screen.query_one("#tabs").active == tab


def whole(widget):
    """Nothing of `widget` scrolled out of its box."""
    return widget.max_scroll_x == 0 and widget.max_scroll_y == 0


async def test_auto_sizes_bootstrap_and_holdout_at_80x24_are_the_reports(tmp_path):
    app = make_app(profile=PROFILE, samples=SAMPLES, start="optimization")
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.press("ctrl+r")
        await settle(pilot)
        outcome = app.screen.outcome
        await pilot.press("f5")
        screen = app.screen
        assert screen.query_one("#sizes", Input).value == "auto"  # the default adapts to the data
        screen.query_one("#repeats", Input).focus()
        await type_into(pilot, "4")
        screen.query_one("#bootstrap", Input).focus()
        await type_into(pilot, "40")
        await pilot.press("ctrl+r")
        await wait_until(pilot, lambda: app.session.analysis is not None, "the analysis")
        # What planecal report computes for the same samples and options, hold-out at its default share.
        report = build_report(ReportRequest(CalibrateRequest(outcome.request.profile, SAMPLES),
                                            SubsetSpec(None, 4, 40), holdout=0.3))
        chosen = [r.size for r in report.subsets.rows]
        assert chosen == list(choose_subset_sizes(120, 12)) == [24, 48, 72, 96]
        assert "4 sizes analysed (auto for 120 samples: 24, 48, 72, 96)." in message(app)
        assert [int(r[0]) for r in cells(screen.query_one("#spread", DataTable))] == chosen

        await show_tab(pilot, "bootstrap-tab")
        b = report.subsets.bootstrap
        table = screen.query_one(BootstrapTable)
        assert cells(table) == [[f"q{j}", *(fixed(v[i] * 1e3, 4) for v in (b.low, b.high, b.std)),
                                 f"{b.low_counts[i]:.1f} .. {b.high_counts[i]:.1f}"] for i, j in enumerate(b.joints)]
        assert "95% intervals" in message(app, "#bootstrap-hint") and "40 resamples" in message(app, "#bootstrap-hint")
        assert whole(table)

        await show_tab(pilot, "holdout-tab")
        h = report.holdout
        table = screen.query_one(HoldoutTable)
        assert cells(table) == [[samples, parameters, str(s.count), *(fixed(v, 4) for v in (s.rms, s.max_abs, s.mean))]
                                for samples, parameters, s in (("held out", "initial", h.before),
                                                               ("held out", "updated", h.after),
                                                               ("fitted", "updated", h.fit))]
        assert message(app, "#holdout-hint") == (
            f"Fit on 36 samples, validated on the other 84: held-out rms {h.after.rms:.4f} mm against the fit's "
            f"{h.fit.rms:.4f} mm ({h.after.rms / h.fit.rms:.2f}x).")
        assert whole(table)

        await show_tab(pilot, "gauge-tab")
        assert screen.query_one(GaugeTable).row_count == 0
        assert message(app, "#gauge-hint").startswith("No gauge block: it needs the simulated cell's truth")

        # The optimization screen's report holds the figures shown.
        await pilot.press("f4", "ctrl+b")
        assert isinstance(app.screen, PathDialog)
        await type_into(pilot, str(tmp_path / "r.md"))
        await pilot.press("enter")
        await wait_until(pilot, lambda: "Report written" in message(app), "the report")
    data = json.loads((tmp_path / "r.json").read_text())
    assert data["holdout"]["validation_after"]["rms_mm"] == h.after.rms
    assert [j["high_mrad"] for j in data["subsets"]["bootstrap"]["joints"]] == list(b.high * 1e3)
    # ... and is planecal report's for the same options, apart from the date.
    assert main(["report", str(SAMPLES), "--profile", str(PROFILE), "--out", str(tmp_path / "cli.md"),
                 "--repeats", "4", "--bootstrap", "40", "--holdout", "0.3"]) == 0
    cli = json.loads((tmp_path / "cli.json").read_text())
    assert {k: v for k, v in data.items() if k != "generated"} == {k: v for k, v in cli.items() if k != "generated"}
    undated = [[line for line in (tmp_path / name).read_text().splitlines() if not line.startswith("Generated ")]
               for name in ("r.md", "cli.md")]
    assert undated[0] == undated[1]


async def test_gauge_block_with_the_simulated_cells_truth_and_no_holdout_for_few_samples(mc70, tmp_path):
    samples = tmp_path / "sim.txt"
    truth = simulate_samples(mc70, 40, samples, seed=5).truth
    app = make_app(profile=PROFILE, samples=samples, start="optimization")
    # As the sampling screen records a file it sampled on the simulated cell.
    app.session.truths[samples.resolve()] = truth
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.press("ctrl+r")
        await settle(pilot)
        outcome = app.screen.outcome
        assert outcome.success, message(app)
        await pilot.press("f5")
        screen = app.screen
        screen.query_one("#repeats", Input).focus()
        await type_into(pilot, "2")
        screen.query_one("#bootstrap", Input).focus()
        await type_into(pilot, "0")
        await pilot.press("ctrl+r")
        await wait_until(pilot, lambda: app.session.analysis is not None, "the analysis")
        report = build_report(ReportRequest(CalibrateRequest(outcome.request.profile, samples),
                                            SubsetSpec(None, 2, 0), truth=truth))
        await show_tab(pilot, "gauge-tab")
        table = screen.query_one(GaugeTable)
        expected = [[k, *(fixed(v, 4) for v in (g.length * 1e3, g.true_length * 1e3, g.error * 1e3, g.parallelism_deg))]
                    for k, g in report.gauge.items()]
        assert cells(table) == expected and [r[0] for r in expected] == ["before", "after"]
        assert expected[0][2] == "100.0000" and whole(table)
        # The calibrated model measures the block better than the nominal one.
        assert abs(report.gauge["after"].error) < abs(report.gauge["before"].error)
        assert message(app, "#gauge-hint").startswith("A 100 mm gauge block measured on the simulated cell")
        # The truth's other part of the report: the flange error over the grid, as the report's JSON has it.
        acc = report.data()["accuracy"]
        assert f"over {acc['grid_points']} grid poses" in message(app, "#accuracy")
        assert (f"mean {acc['grid_before']['mean_mm']:.4f} -> {acc['grid_after']['mean_mm']:.4f} mm"
                in message(app, "#accuracy"))
        assert acc["grid_after"]["mean_mm"] < acc["grid_before"]["mean_mm"]

        await show_tab(pilot, "holdout-tab")
        assert screen.query_one(HoldoutTable).row_count == 0
        assert message(app, "#holdout-hint") == (
            "No hold-out validation: a fit on 30% of the 40 samples would not determine the parameters well "
            "(planecal report --holdout can fit on a larger share).")
        await show_tab(pilot, "bootstrap-tab")
        assert screen.query_one(BootstrapTable).row_count == 0
        assert message(app, "#bootstrap-hint") == "No bootstrap: set Bootstrap above 0 and run again."


async def test_a_new_optimization_clears_the_last_ones_analysis():
    app = make_app(profile=PROFILE, samples=SAMPLES, start="optimization")
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.press("ctrl+r")
        await settle(pilot)
        await pilot.press("f5")
        screen = app.screen
        screen.query_one("#sizes", Input).value = "30"
        screen.query_one("#repeats", Input).value = "2"
        screen.query_one("#bootstrap", Input).value = "10"
        await pilot.press("ctrl+r")
        await wait_until(pilot, lambda: app.session.analysis is not None, "the analysis")
        shown = message(app)
        # Back from another screen, the same optimization's analysis stays, message and all.
        await pilot.press("f4", "f5")
        assert screen.query_one("#spread", DataTable).row_count == 1 and message(app) == shown
        await pilot.press("f4", "ctrl+r")
        await settle(pilot)
        await pilot.press("f5")
        assert screen.query_one("#spread", DataTable).row_count == 0
        assert screen.query_one(BootstrapTable).row_count == screen.query_one(HoldoutTable).row_count == 0
        assert screen.query_one("#plot-spread", PlotView).figure is None
        assert message(app, "#holdout-hint") == message(app, "#notes") == ""
        assert message(app).endswith("Run the analysis with ctrl+r.")
