"""The optimization screen, driven with keys as the operator would."""

import json
import re
import shutil

import numpy as np
from textual.widgets import DataTable, Input, OptionList, Static, TabbedContent

from planecal_core import load_profile
from planecal_core.analysis import identifiability_of_result
from planecal_core.quality import GateKind
from planecal_core.solver import SolverOptions
from planecal_tui import make_app
from planecal_tui.screens import ConfirmDialog, OptimizationScreen, PathDialog
from planecal_tui.widgets import PlotView
from tests.support.paths import ROOT
from tests.support.tui import message, settle, type_into, visible_text

PROFILE = ROOT / "profiles" / "nachi_mc70.toml"
SAMPLES = ROOT / "examples" / "mc70_samples.txt"


async def open_file(app, pilot, path):
    await pilot.press("ctrl+o")
    assert isinstance(app.screen, PathDialog)
    await type_into(pilot, str(path))
    await pilot.press("enter")
    await settle(pilot)


async def test_run_and_save_recovers_the_truth(tmp_path, monkeypatch):
    monkeypatch.chdir(ROOT)
    app = make_app(profile=PROFILE, save_dir=tmp_path, sample_dir=SAMPLES.parent, start="optimization")
    async with app.run_test(size=(100, 30)) as pilot:
        screen = app.screen
        assert isinstance(screen, OptimizationScreen)
        await open_file(app, pilot, "examples/mc70_samples.txt")
        assert "120 samples" in message(app)
        assert screen.query_one("#plot-distances", PlotView).figure is not None
        await pilot.press("ctrl+r")
        await settle(pilot)
        result = screen.result
        assert result is not None and result.success
        table = screen.query_one("#parameters", DataTable)
        assert table.row_count == len(result.names)
        std_column = [str(table.get_row_at(i)[5]) for i in range(table.row_count)]
        assert std_column[0] == f"{result.std[0] * 1e3:.6f}"
        columns = [[str(table.get_row_at(i)[c]) for i in range(table.row_count)] for c in (2, 3, 4, 5)]
        # One format down each column: fixed decimals, no exponents, no negative zero.
        assert all(re.fullmatch(r"-?\d+\.\d{6}|not ident\.", cell) for column in columns for cell in column)
        assert "-0.000000" not in {cell for column in columns for cell in column}
        history = [h.max_abs_error * 1e3 for h in result.history]
        np.testing.assert_allclose(screen.query_one("#plot-convergence", PlotView).figure.y, history)
        assert history[-1] < history[0]

        await pilot.press("ctrl+s")
        dialog = app.screen
        assert isinstance(dialog, PathDialog)
        assert dialog.query_one(Input).value == str(tmp_path / "nachi_mc70-calibrated.toml")
        await pilot.press("enter")
        await pilot.pause()
        assert f"Written to {tmp_path / 'nachi_mc70-calibrated.toml'}." in message(app)
        zeros = screen.query_one("#zero-table", DataTable)
        row = zeros.get_row("q2")
        assert str(row[3]) == str(result.encoder_zero_counts[1]) and str(row[4]) == result.encoder_zero_hex[1]

    saved = load_profile(tmp_path / "nachi_mc70-calibrated.toml")
    truth = json.loads((ROOT / "examples" / "mc70_truth.json").read_text())
    joints = [j - 1 for j in result.joints]
    error = np.abs(saved.zero - np.array(truth["encoder_zero_counts"]))[joints]
    assert np.all(error <= 3 * result.encoder_zero_std[joints]), (error, result.encoder_zero_std[joints])


async def test_malformed_sample_file_is_a_message_and_the_app_goes_on(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    lines = SAMPLES.read_text().splitlines()
    lines[5] = lines[5].replace("\t", "\tx", 1)
    (tmp_path / "bad.txt").write_text("\n".join(lines) + "\n")
    shutil.copy(SAMPLES, tmp_path / "good.txt")
    app = make_app(profile=PROFILE, sample_dir=tmp_path, start="optimization")
    async with app.run_test(size=(100, 30)) as pilot:
        await open_file(app, pilot, "bad.txt")
        assert "bad.txt:6: column 2 (q2): expected an integer encoder count, got 'x8378602'" in message(app)
        await pilot.press("ctrl+r")
        await settle(pilot)
        assert app.screen.result is None
        assert "expected an integer encoder count" in message(app)
        await open_file(app, pilot, "good.txt")
        await pilot.press("ctrl+r")
        await settle(pilot)
        assert app.screen.result.success


async def test_bad_control_values_are_named():
    app = make_app(profile=PROFILE, samples=SAMPLES, start="optimization")
    async with app.run_test(size=(100, 30)) as pilot:
        for field, value, expected in [
            ("outlier_sigma", "abc", "Outlier threshold: expected a number of standard deviations >= 0 (0 = off), "
                                     "got 'abc'"),
            ("improvement_limit", "-1", "Improvement limit: expected a number >= 0, got '-1'"),
            ("max_iterations", "2.5", "Max iterations: expected a positive integer, got '2.5'"),
        ]:
            app.screen.query_one(f"#{field}", Input).focus()
            await type_into(pilot, value)
            await pilot.press("ctrl+r")
            await settle(pilot)
            assert message(app) == expected
            assert app.screen.result is None
            await type_into(pilot, "4")


async def test_outliers_off_and_max_iterations_reach_the_solver(tmp_path):
    app = make_app(profile=PROFILE, samples=SAMPLES, start="optimization")
    async with app.run_test(size=(100, 30)) as pilot:
        app.screen.query_one("#outlier_sigma", Input).focus()
        await type_into(pilot, "0")
        app.screen.query_one("#max_iterations", Input).focus()
        await type_into(pilot, "1")
        await pilot.press("enter")
        await settle(pilot)
        result = app.screen.result
        assert result.iterations == 1 and not result.converged
        assert not result.options.eliminate_outliers and result.options.max_iterations == 1


async def test_the_file_just_sampled_is_offered_first(tmp_path):
    sampled = tmp_path / "run1.txt"
    shutil.copy(SAMPLES, sampled)
    app = make_app(profile=PROFILE, sample_dir=tmp_path, start="optimization")
    async with app.run_test(size=(100, 30)) as pilot:
        app.session.last_samples = sampled
        await pilot.press("ctrl+o")
        dialog = app.screen
        options = dialog.query_one("#suggestions", OptionList)
        assert "just sampled" in str(options.get_option_at_index(0).prompt)
        options.focus()
        await pilot.press("down", "enter")
        await settle(pilot)
        assert app.screen.query_one("#samples", Input).value == str(sampled)
        assert "120 samples" in message(app)


async def test_open_dialog_refuses_a_missing_file_and_escape_cancels(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    app = make_app(profile=PROFILE, sample_dir=tmp_path, start="optimization")
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.press("ctrl+o")
        await type_into(pilot, "nope.txt")
        await pilot.press("enter")
        dialog = app.screen
        assert isinstance(dialog, PathDialog)
        assert "no such file" in str(dialog.query_one("#problem", Static).render())
        await pilot.press("escape")
        assert isinstance(app.screen, OptimizationScreen)
        assert app.screen.query_one("#samples", Input).value == ""


def profile_with(tmp_path, settings):
    """The MC70 profile with `settings` added to its [calibration]."""
    text = PROFILE.read_text()
    assert text.count("joints = [2, 3, 4, 5]\n") == 1
    path = tmp_path / "settings.toml"
    path.write_text(text.replace("joints = [2, 3, 4, 5]\n", "joints = [2, 3, 4, 5]\n" + settings))
    return path


async def test_controls_start_from_the_profiles_solver_options(tmp_path):
    profile = profile_with(tmp_path, "max_iterations = 7\nimprovement_limit = 1e-8\noutlier_sigma = 3.5\n")
    app = make_app(profile=profile, samples=SAMPLES, start="optimization")
    async with app.run_test(size=(100, 30)) as pilot:
        values = [app.screen.query_one(f"#{name}", Input).value
                  for name in ("outlier_sigma", "improvement_limit", "max_iterations")]
        assert values == ["3.5", "1e-08", "7"]
        await pilot.press("ctrl+r")
        await settle(pilot)
        assert app.screen.result.options == SolverOptions(7, 1e-8, 3.5, True)


async def test_outliers_off_in_the_profile_is_a_zero_threshold(tmp_path):
    profile = profile_with(tmp_path, "outlier_sigma = 3.5\neliminate_outliers = false\n")
    app = make_app(profile=profile, samples=SAMPLES, start="optimization")
    async with app.run_test(size=(100, 30)) as pilot:
        assert app.screen.query_one("#outlier_sigma", Input).value == "0"
        await pilot.press("ctrl+r")
        await settle(pilot)
        assert app.screen.result.options == SolverOptions(outlier_sigma=3.5, eliminate_outliers=False)


async def test_opening_a_bad_file_clears_the_last_results(tmp_path, monkeypatch):
    monkeypatch.chdir(ROOT)
    bad = tmp_path / "bad.txt"
    bad.write_text("q1 q2 q3 q4 q5 q6 Dm\n1 2 3\n")
    app = make_app(profile=PROFILE, save_dir=tmp_path, sample_dir=SAMPLES.parent, start="optimization")
    async with app.run_test(size=(100, 30)) as pilot:
        screen = app.screen
        await open_file(app, pilot, "examples/mc70_samples.txt")
        await pilot.press("ctrl+r")
        await settle(pilot)
        assert screen.outcome is not None and screen.query_one("#parameters", DataTable).row_count
        await open_file(app, pilot, bad)
        assert str(bad) in message(app)
        assert screen.outcome is None and screen.query_one("#parameters", DataTable).row_count == 0
        await pilot.press("ctrl+s")
        await pilot.pause()
        assert not isinstance(app.screen, PathDialog) and "Nothing to save" in message(app)


def first_samples(tmp_path, n):
    """The example's first `n` samples, as their own file."""
    lines = SAMPLES.read_text().splitlines(keepends=True)
    data = [i for i, line in enumerate(lines) if line[:1].isdigit()]
    path = tmp_path / f"first{n}.txt"
    path.write_text("".join(lines[:data[n - 1] + 1]))
    return path


async def run_on(app, pilot, path, max_iterations=None):
    await open_file(app, pilot, path)
    if max_iterations is not None:
        app.screen.query_one("#max_iterations", Input).value = str(max_iterations)
    await pilot.press("ctrl+r")
    await settle(pilot)
    return app.screen.outcome


async def test_an_under_determined_fit_says_failed_with_its_gate_and_identifiability(tmp_path):
    weak = first_samples(tmp_path, 13)
    app = make_app(profile=PROFILE, save_dir=tmp_path, sample_dir=tmp_path, start="optimization")
    async with app.run_test(size=(80, 24)) as pilot:
        outcome = await run_on(app, pilot, weak)
        assert outcome.result.samples_used == 13 and outcome.result.converged and not outcome.accepted
        screen = app.screen
        assert screen.query_one("#tabs", TabbedContent).active == "quality"
        report = message(app, "#quality-report")
        assert report.startswith("Quality: ✗ FAILED: do not enter these zero references")
        (gate,) = outcome.quality.failed
        assert gate.kind is GateKind.DEGREES_OF_FREEDOM and f"✗ {gate.message}" in report
        ident = identifiability_of_result(outcome.result)
        assert f"condition number {ident.condition_number:.4g}" in report
        for joint in ident.joints:  # std in mrad, counts and mm at the flange, per joint
            assert (f"q{joint.joint:<5}{joint.std_rad * 1e3:>10.4f}{joint.std_counts:>12.2f}"
                    f"{joint.std_flange_mm:>11.4f}") in report
        a, b, r = ident.collinear[0]
        assert re.search(rf"{re.escape(a.name)} +~ {re.escape(b.name)} +{re.escape(f'{r:+.3f}')}", report)
        assert ident.recommendations and all(f"advice: {advice}" in report for advice in ident.recommendations)
        assert "quality ✗ FAILED" in message(app, "#summary")
        said = message(app)
        assert "FAILED" in said and "not to be used" in said and "ctrl+s" not in said


async def test_a_fit_stopped_at_the_iteration_limit_says_so_and_is_not_offered_for_saving(tmp_path):
    app = make_app(profile=PROFILE, save_dir=tmp_path, sample_dir=SAMPLES.parent, start="optimization")
    async with app.run_test(size=(80, 24)) as pilot:
        outcome = await run_on(app, pilot, SAMPLES, max_iterations=1)
        assert not outcome.result.converged
        report = message(app, "#quality-report")
        assert "✗ FAILED" in report and "✗ not converged: stopped after the maximum of 1 iterations" in report
        assert "FAILED" in message(app) and "ctrl+s" not in message(app)


async def test_a_good_fit_says_ok_and_offers_saving(tmp_path):
    app = make_app(profile=PROFILE, save_dir=tmp_path, sample_dir=SAMPLES.parent, start="optimization")
    async with app.run_test(size=(80, 24)) as pilot:
        outcome = await run_on(app, pilot, SAMPLES)
        assert outcome.accepted
        assert app.screen.query_one("#tabs", TabbedContent).active == "results"
        assert message(app, "#quality-report").startswith("Quality: ✓ OK: every quality gate passed")
        assert message(app, "#summary").startswith("quality ✓ OK\n")
        assert "quality ✓ OK. Save the calibrated profile with ctrl+s." in message(app)


async def save_as(app, pilot, path=None):
    """ctrl+s, then the file (or the default) in the path dialog."""
    await pilot.press("ctrl+s")
    await pilot.pause()
    assert isinstance(app.screen, PathDialog)
    if path is not None:
        await type_into(pilot, str(path))
    await pilot.press("enter")
    await pilot.pause()


def squeezed(text):
    """`text` without its white space (a long path folds over lines anywhere)."""
    return "".join(text.split())


def question(app):
    assert isinstance(app.screen, ConfirmDialog), type(app.screen)
    return str(app.screen.query_one("#question", Static).render())


async def test_a_gated_fit_is_saved_only_after_a_confirmation_and_says_so(tmp_path):
    weak = first_samples(tmp_path, 13)
    app = make_app(profile=PROFILE, save_dir=tmp_path, sample_dir=tmp_path, start="optimization")
    target = tmp_path / "nachi_mc70-calibrated.toml"
    async with app.run_test(size=(80, 24)) as pilot:
        outcome = await run_on(app, pilot, weak)
        await pilot.press("ctrl+s")
        await pilot.pause()
        asked = question(app)
        assert "not to be trusted (✗ FAILED)" in asked and outcome.quality.reason() in asked
        await pilot.press("n")
        await pilot.pause()
        assert isinstance(app.screen, OptimizationScreen) and message(app) == "Not saved."
        await pilot.press("ctrl+s")
        await pilot.pause()
        await pilot.press("y")
        await pilot.pause()
        await save_as(app, pilot)
        assert f"Written to {target}. Quality ✗ FAILED: its zero references are not for the" in message(app)
    assert load_profile(target).provenance.quality == "failed"


async def test_a_fresh_machine_gets_its_profile_folder_and_the_zeros_whole_at_80_columns(tmp_path):
    save_dir = tmp_path / "home" / ".config" / "planecal" / "profiles"
    app = make_app(profile=PROFILE, save_dir=save_dir, sample_dir=SAMPLES.parent, start="optimization")
    async with app.run_test(size=(80, 24)) as pilot:
        outcome = await run_on(app, pilot, SAMPLES)
        await save_as(app, pilot)
        target = save_dir / "nachi_mc70-calibrated.toml"
        assert isinstance(app.screen, OptimizationScreen) and target.is_file()
        shown = visible_text(app)
        result = outcome.result
        for j in result.joints:  # every zero reference on screen, whole
            assert f"q{j} {result.encoder_zero_counts[j - 1]} ({result.encoder_zero_hex[j - 1]})" in shown, shown
        # A path longer than the line is folded over lines, but not cut.
        assert squeezed(f"Written to {target} (its folder made).") in squeezed(shown)
    np.testing.assert_array_equal(np.rint(load_profile(target).zero), result.encoder_zero_counts)


async def test_an_existing_file_is_replaced_only_after_a_question_naming_it_and_kept_as_backup(tmp_path):
    target = tmp_path / "mine.toml"
    target.write_text("# the old one\n")
    app = make_app(profile=PROFILE, save_dir=tmp_path, sample_dir=SAMPLES.parent, start="optimization")
    async with app.run_test(size=(80, 24)) as pilot:
        await run_on(app, pilot, SAMPLES)
        await save_as(app, pilot, target)
        asked = question(app)
        assert f"{target} exists. Replace it" in asked and "kept as mine.toml.bak" in asked
        await pilot.press("n")
        await pilot.pause()
        assert target.read_text() == "# the old one\n" and f"Not saved: {target} is unchanged." in message(app)
        await save_as(app, pilot, target)
        await pilot.press("y")
        await pilot.pause()
        assert squeezed(f"Written to {target}; the old file kept beside it as mine.toml.bak.") in squeezed(
            visible_text(app))
    assert (tmp_path / "mine.toml.bak").read_text() == "# the old one\n"
    assert load_profile(target).provenance.quality == "ok"


async def test_saving_over_the_profile_in_use_says_so(tmp_path):
    active = tmp_path / "cell.toml"
    shutil.copy(PROFILE, active)
    original = active.read_text()
    app = make_app(profile=active, save_dir=tmp_path, sample_dir=SAMPLES.parent, start="optimization")
    async with app.run_test(size=(80, 24)) as pilot:
        await run_on(app, pilot, SAMPLES)
        await save_as(app, pilot, active)
        assert f"{active} is the profile in use" in question(app)
        await pilot.press("y")
        await pilot.pause()
    assert (tmp_path / "cell.toml.bak").read_text() == original
    assert load_profile(active).provenance.samples == str(SAMPLES.resolve())


async def test_outliers_are_named_by_their_line_in_the_file(tmp_path):
    # Data row 7 read 0.5 mm long: the file's line 10 (a header and two comments come first).
    lines = SAMPLES.read_text().splitlines()
    data = [i for i, line in enumerate(lines) if line[:1].isdigit()]
    fields = lines[data[6]].split("\t")
    fields[6] = f"{float(fields[6]) + 0.5:.5f}"
    lines[data[6]] = "\t".join(fields)
    path = tmp_path / "with_outlier.txt"
    path.write_text("\n".join(lines) + "\n")
    app = make_app(profile=PROFILE, save_dir=tmp_path, sample_dir=tmp_path, start="optimization")
    async with app.run_test(size=(80, 24)) as pilot:
        await open_file(app, pilot, path)
        await pilot.press("ctrl+r")
        await settle(pilot)
        assert app.screen.result.outlier_rows == (7,)
        assert f"outliers at lines {data[6] + 1} of with_outlier.txt" in str(app.screen.query_one("#summary").render())
