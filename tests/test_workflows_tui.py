"""The workflows as the terminal application runs them, driven with keys: the same answers as the command line."""

import asyncio
import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from textual.widgets import DataTable, Input, ProgressBar

from planecal_core.cli import main
from planecal_core.hal import CellSpec
from planecal_core.sim import make_truth
from planecal_core.sim.backend import SimSpec
from planecal_core.truth import save_truth
from planecal_core.workflows import DEFAULT_BOOTSTRAP, choose_subset_sizes
from planecal_tui import CellChoice, make_app
from planecal_tui.screens import AnalysisScreen, OptimizationScreen, PathDialog, SamplingScreen
from tests.support.tui import FAST, message, settle, type_into, wait_until

ROOT = Path(__file__).resolve().parents[1]
PROFILE = ROOT / "profiles" / "nachi_mc70.toml"
SAMPLES = ROOT / "examples" / "mc70_samples.txt"


def without_date(data):
    return {k: v for k, v in data.items() if k != "generated"}


def markdown_without_date(path):
    return [line for line in path.read_text().splitlines() if not line.startswith("Generated ")]


async def optimize(app, pilot):
    await pilot.press("ctrl+r")
    await settle(pilot)
    assert isinstance(app.screen, OptimizationScreen) and app.screen.outcome.success, message(app)
    return app.screen.outcome


async def analyse(app, pilot, sizes, repeats):
    await pilot.press("f5")
    screen = app.screen
    assert isinstance(screen, AnalysisScreen)
    screen.query_one("#sizes", Input).focus()
    await type_into(pilot, sizes)
    screen.query_one("#repeats", Input).focus()
    await type_into(pilot, repeats)
    await pilot.press("ctrl+r")
    await wait_until(pilot, lambda: app.session.analysis is not None, "the analysis")
    return screen


async def write_report(app, pilot, path):
    await pilot.press("f4", "ctrl+b")
    assert isinstance(app.screen, PathDialog)
    await type_into(pilot, str(path))
    await pilot.press("enter")
    await wait_until(pilot, lambda: not message(app).startswith("Writing "), "the report")
    assert message(app) == f"Report written to {path} and {path.with_suffix('.json')}."


def same_reports(tui, cli):
    """The two front ends' reports: the same sections with the same figures, and the same Markdown."""
    a, b = json.loads(tui.with_suffix(".json").read_text()), json.loads(cli.with_suffix(".json").read_text())
    assert without_date(a) == without_date(b)
    assert markdown_without_date(tui) == markdown_without_date(cli)
    return a


@pytest.mark.parametrize("analysed", [True, False], ids=["after-the-analysis", "without-it"])
async def test_the_report_key_writes_planecal_reports_report(tmp_path, analysed):
    app = make_app(profile=PROFILE, samples=SAMPLES, start="optimization")
    async with app.run_test(size=(100, 30)) as pilot:
        await optimize(app, pilot)
        if analysed:
            await analyse(app, pilot, "20,40", "4")
        await write_report(app, pilot, tmp_path / "tui.md")
    sizes = ["--sizes", "20,40", "--repeats", "4"] if analysed else []
    assert main(["report", str(SAMPLES), "--profile", str(PROFILE), "--out", str(tmp_path / "cli.md"),
                 "--holdout", "0.3", *sizes]) == 0
    data = same_reports(tmp_path / "tui.md", tmp_path / "cli.md")
    assert data["holdout"]["train_samples"] == 36 and data["holdout"]["validation_samples"] == 84
    assert data["holdout"]["validation_after"]["rms_mm"] < data["holdout"]["validation_before"]["rms_mm"] / 10
    expected = [20, 40] if analysed else list(choose_subset_sizes(120, 12))
    assert [s["size"] for s in data["subsets"]["sizes"]] == expected
    assert data["subsets"]["bootstrap"]["resamples"] == DEFAULT_BOOTSTRAP
    assert data["accuracy"] is None and data["gauge_block"] is None  # no truth for the shipped file


async def test_auto_subset_sizes_are_planecal_analyzes_and_progress_arrives_by_messages(capsys):
    app = make_app(profile=PROFILE, samples=SAMPLES, start="optimization")
    async with app.run_test(size=(100, 30)) as pilot:
        await optimize(app, pilot)
        screen = await analyse(app, pilot, "auto", "10")
        table = screen.query_one("#spread", DataTable)
        rows = [[str(c) for c in table.get_row_at(i)] for i in range(table.row_count)]
        bar = screen.query_one("#bar", ProgressBar)
        assert bar.total == bar.progress == len(rows) * 10 + DEFAULT_BOOTSTRAP
    assert main(["analyze", str(SAMPLES), "--profile", str(PROFILE), "--json"]) == 0
    cli = json.loads(capsys.readouterr().out)["subsets"]
    assert [int(r[0]) for r in rows] == [s["size"] for s in cli["sizes"]] == [24, 48, 72, 96]
    for row, size in zip(rows, cli["sizes"]):
        joints = [p for p in size["parameters"] if p["kind"] == "joint_offset"]
        assert row[2:6] == [f"{p['std'] * 1e3:.4f}" for p in joints]
        assert row[6:10] == [f"{p['predicted_std'] * 1e3:.4f}" for p in joints]


async def test_a_file_sampled_on_the_simulated_cell_is_reported_with_its_truth(mc70, tmp_path):
    seed = 11
    fast = dataclasses.replace(mc70, sampling=dataclasses.replace(mc70.sampling, buffer_size=20))
    app = make_app(profile=fast, cell=CellChoice(CellSpec(SimSpec(seed)), period=FAST, timeout=1.0),
                   sample_dir=tmp_path, save_dir=tmp_path)
    async with app.run_test(size=(120, 40)) as pilot:
        await wait_until(pilot, lambda: app.session.link is not None, "the simulated cell")
        screen = app.screen
        assert isinstance(screen, SamplingScreen)
        # planecal sample's sequence, step by step: the calibration move, then a path that allows for the
        # distance bias read there.
        await pilot.click("#kind-calibration")
        await pilot.press("ctrl+g")
        await wait_until(pilot, lambda: screen.plan is not None, "the path to the calibration position")
        await pilot.press("ctrl+r")
        await wait_until(pilot, lambda: app.session.run is None and "position reached" in message(app), "the move")
        await pilot.click("#kind-samples")
        screen.query_one("#count", Input).focus()
        await type_into(pilot, "15")
        await pilot.press("ctrl+g")
        await wait_until(pilot, lambda: screen.plan is not None, "the sampling path")
        assert "mm off nominal" in str(screen.query_one("#plan-info").render())
        run_started = screen.last_run
        await pilot.press("ctrl+r")
        assert screen.last_run is not run_started, message(app)
        await asyncio.to_thread(screen.last_run.join, 120)
        await wait_until(pilot, lambda: app.session.run is None, "the samples")
        out = app.session.last_samples
        truth = app.session.truths[out.resolve()]
        np.testing.assert_array_equal(truth.encoder_zero, make_truth(fast, seed).encoder_zero)
        # Done with the cell: its fast loop would share the interpreter with the report's hundreds of fits.
        app.session.disconnect()
        await pilot.press("f4")
        result = (await optimize(app, pilot)).result
        await write_report(app, pilot, tmp_path / "tui.md")
    save_truth(truth, tmp_path / "truth.json")
    # 15 samples for 12 parameters fail the degrees-of-freedom gate: the report is written, and says so, status 1.
    assert main(["report", str(out), "--profile", str(PROFILE), "--out", str(tmp_path / "cli.md"), "--truth",
                 str(tmp_path / "truth.json")]) == 1
    assert "do NOT enter them into the controller" in (tmp_path / "tui.md").read_text()
    data = same_reports(tmp_path / "tui.md", tmp_path / "cli.md")
    # 15 samples: too few to hold 70% of them out; the truth adds the accuracy and the gauge block.
    assert data["holdout"] is None
    assert data["accuracy"]["grid_points"] > 0 and data["gauge_block"]["after"]["true_length_mm"] == 100.0
    joints = [j - 1 for j in result.joints]
    error = np.abs(result.encoder_zero - truth.encoder_zero)[joints]
    assert np.all(error < 3 * result.encoder_zero_std[joints]), (error, result.encoder_zero_std[joints])
