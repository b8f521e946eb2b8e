"""The optimization screen (seed 7.3.2, figures 53-54).

Open a sample file, set the controls, calibrate it with
`planecal_core.workflows.calibrate_file` in a worker thread, review the
parameters, the quality gates' verdict with the identifiability of the
joints (`planecal_core.analysis.identifiability_of_result`), the zero
references and the four plots of figure 54, save the
calibrated profile, and write the report of `planecal_core.workflows.build_report`
(the one ``planecal report`` writes).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from rich.text import Text
from textual import on, work
from textual.app import ComposeResult
from textual.binding import Binding, BindingType
from textual.containers import Grid, Horizontal, Vertical, VerticalScroll
from textual.message import Message
from textual.widgets import Button, Footer, Header, Input, Label, Static, TabbedContent, TabPane

from planecal_core import PlanecalError, Profile, SampleSet, SolverOptions, load_samples, solver_options
from planecal_core.analysis import Identifiability, identifiability_of_result
from planecal_core.calibration import CalibrationResult
from planecal_core.files import backup_path
from planecal_core.quality import QualityStatus
from planecal_core.workflows import (
    CalibrateRequest,
    CalibrationOutcome,
    ReportRequest,
    SolverOverrides,
    SubsetSpec,
    build_report,
    calibrate_file,
    holdout_for,
    options,
    outlier_threshold,
    save_calibrated_profile,
    write_report,
)

from .. import plotting
from ..base import SessionScreen
from ..css import stylesheet
from ..fields import FieldError, read_field
from ..session import shown
from ..widgets import ParameterTable, PlotView, QualityReport, ResultSummary, ZeroTable
from ..widgets.quality_report import verdict
from ..work import Failed, deliver
from .confirm import ConfirmDialog
from .path_dialog import PathDialog

#: Above the zero references of an accepted fit; and of one not accepted.
ZEROS_HINT = "New zero-reference counts to enter into the controller (decimal and hex; bold where they change):"
ZEROS_REFUSED = "Zero-reference counts of a fit not to be used (quality ✗ FAILED): not for the controller."
#: The message line's width before it is drawn, in columns (80 less the padding).
MESSAGE_WIDTH = 78


def packed(head: str, items: list[str], width: int, separator: str = " · ") -> list[str]:
    """`head`, then `items` by `separator`, in lines of at most `width` columns with no item split over two."""
    lines, glue = [head], " "
    for item in items:
        if len(lines[-1]) + len(glue) + len(item) <= width:
            lines[-1] += glue + item
        else:
            lines.append(item)
        glue = separator
    return lines


class OptimizationScreen(SessionScreen):
    """Sample file, solver controls, results, plots, save, report.

    Attributes
    ----------
    outcome : CalibrationOutcome or None
        The optimization shown.
    """

    DEFAULT_CSS = stylesheet(__file__)
    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("ctrl+o", "open", "Open"),
        Binding("ctrl+r", "run", "Run"),
        Binding("ctrl+s", "save", "Save"),
        Binding("ctrl+b", "report", "Report"),
        Binding("ctrl+t", "next_tab", "Next tab", show=False),
    ]

    class Loaded(Message):
        """A sample file was read (to preview it)."""

        def __init__(self, samples: SampleSet) -> None:
            super().__init__()
            self.samples = samples

    class Calibrated(Message):
        """A sample file was calibrated; `identifiability` is that of its own samples."""

        def __init__(self, outcome: CalibrationOutcome, identifiability: Identifiability) -> None:
            super().__init__()
            self.outcome = outcome
            self.identifiability = identifiability

    class OptimizationFailed(Failed):
        """Reading or calibrating the sample file failed."""

    class ReportWritten(Message):
        """The report's two files are written."""

        def __init__(self, files: tuple[Path, Path]) -> None:
            super().__init__()
            self.files = files

    class ReportFailed(Failed):
        """The report could not be made or written."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.outcome: CalibrationOutcome | None = None
        self._generation: int | None = None
        self._offered: Path | None = None

    @property
    def result(self) -> CalibrationResult | None:
        """The fit shown."""
        return None if self.outcome is None else self.outcome.result

    def compose(self) -> ComposeResult:
        yield Header()
        with Vertical(id="controls"):
            with Horizontal():
                yield Label("Samples", classes="label")
                yield Input(placeholder="sample file (ctrl+o to browse)", id="samples", compact=True)
                yield Button("Open", id="open", compact=True)
            with Horizontal():
                yield Label("Outliers σ", classes="label")
                yield Input(id="outlier_sigma", compact=True, classes="number",
                            tooltip="eliminate samples beyond this many standard deviations; 0 = off")
                yield Label("Improv. limit", classes="label")
                yield Input(id="improvement_limit", compact=True, classes="number",
                            tooltip="stop when the mean correction of an iteration is below this")
                yield Label("Max iter.", classes="label")
                yield Input(id="max_iterations", compact=True, classes="number short")
                yield Button("Run", id="run", variant="primary", compact=True)
                yield Button("Save", id="save", compact=True, disabled=True)
        yield Static("", id="message")
        with TabbedContent(id="tabs"):
            with TabPane("Results", id="results"):
                yield ResultSummary(id="summary")
                yield ParameterTable(id="parameters")
            with TabPane("Quality", id="quality"), VerticalScroll(id="quality-box", can_focus=True):
                # Long gate messages and advice scroll (Tab to them) rather than being cut.
                yield QualityReport(id="quality-report")
            with TabPane("Zero counts", id="zeros"):
                yield Static(ZEROS_HINT, id="zeros-hint")
                yield ZeroTable(id="zero-table")
            with TabPane("Plots", id="plots"):
                with Grid(id="plot-grid"):
                    yield PlotView("Measured distance [mm]", id="plot-distances")
                    yield PlotView("Max |model error| per iteration [mm]", id="plot-convergence")
                    yield PlotView("Model error, initial parameters [mm]", id="plot-initial")
                    yield PlotView("Model error, updated parameters [mm]", id="plot-updated")
        yield Footer(compact=True, show_command_palette=False)

    def on_mount(self) -> None:
        self.query_one(ResultSummary).show(None)

    def on_screen_resume(self) -> None:
        session = self.session
        if self._generation != session.profile_generation:
            self._generation = session.profile_generation
            self._reset_controls()
        if session.last_samples is not None and session.last_samples != self._offered:
            # A file sampled since this screen was last shown comes first.
            self._offered = session.last_samples
            self.query_one("#samples", Input).value = str(session.last_samples)

    def _reset_controls(self) -> None:
        """Fill the controls from the profile's solver options (the solver's without a profile); clear old results."""
        profile = self.session.profile
        settings = solver_options(profile) if profile is not None else SolverOptions()
        self.query_one("#outlier_sigma", Input).value = f"{outlier_threshold(settings):g}"
        self.query_one("#improvement_limit", Input).value = f"{settings.improvement_limit:g}"
        self.query_one("#max_iterations", Input).value = str(settings.max_iterations)
        self._show(None)

    # -- reading the controls -------------------------------------------------

    def _overrides(self) -> SolverOverrides:
        """The solver options the controls set; `FieldError` names a bad control."""
        threshold = read_field(self.query_one("#outlier_sigma", Input), "Outlier threshold",
                               options.outlier_threshold)
        limit = read_field(self.query_one("#improvement_limit", Input), "Improvement limit",
                           options.improvement_limit)
        iterations = read_field(self.query_one("#max_iterations", Input), "Max iterations", options.max_iterations)
        return SolverOverrides.with_threshold(threshold, limit, iterations)

    def _samples_path(self) -> Path:
        text = self.query_one("#samples", Input).value.strip()
        if not text:
            raise FieldError("Samples: choose a sample file first (ctrl+o)")
        return Path(text)

    # -- actions --------------------------------------------------------------

    def action_open(self) -> None:
        """Choose a sample file in the file dialog."""
        session = self.session
        suggestions = [("just sampled", session.last_samples)] if session.last_samples is not None else []
        current = self.query_one("#samples", Input).value.strip()
        default = Path(current) if current else session.last_samples
        self.app.push_screen(
            PathDialog("Open a sample file", default=default, suggestions=suggestions, browse=session.sample_dir),
            self._opened,
        )

    def _opened(self, path: Path | None) -> None:
        if path is None:
            return
        self.query_one("#samples", Input).value = str(path)
        self._preview(path)

    def on_input_submitted(self, event: Input.Submitted) -> None:
        if event.input.id == "samples":
            try:
                self._preview(self._samples_path())
            except FieldError as exc:
                self._say(str(exc), error=True)
        else:
            self.action_run()

    def on_button_pressed(self, event: Button.Pressed) -> None:
        {"open": self.action_open, "run": self.action_run, "save": self.action_save}[str(event.button.id)]()

    def _preview(self, path: Path) -> None:
        """Load the file in a worker; the distance histogram shows what it holds."""
        profile = self.session.profile
        if profile is None:
            self._say("Choose a profile first (F2).", error=True)
            return
        self._say(f"Loading {path} ...")
        # What was shown belongs to the file before: not to be saved under this one's name.
        self._show(None)
        self._load(path, profile)

    @work(thread=True, exclusive=True, group="optimization", exit_on_error=False)
    def _load(self, path: Path, profile: Profile) -> None:
        deliver(self, lambda: load_samples(path, profile), self.Loaded, self.OptimizationFailed)

    def action_run(self) -> None:
        """Calibrate the sample file with the controls' options."""
        profile = self.session.profile
        if profile is None:
            self._say("Choose a profile first (F2).", error=True)
            return
        try:
            request = CalibrateRequest(profile, self._samples_path(), overrides=self._overrides())
        except FieldError as exc:
            self._say(str(exc), error=True)
            return
        self._say(f"Optimizing on {request.samples} ...")
        self.query_one("#run", Button).disabled = True
        self._calibrate(request)

    @work(thread=True, exclusive=True, group="optimization", exit_on_error=False)
    def _calibrate(self, request: CalibrateRequest) -> None:
        def fit() -> tuple[CalibrationOutcome, Identifiability]:
            outcome = calibrate_file(request)
            return outcome, identifiability_of_result(outcome.result)

        deliver(self, fit, lambda done: self.Calibrated(*done), self.OptimizationFailed)

    @on(Loaded)
    def _loaded(self, message: Loaded) -> None:
        samples = message.samples
        self.query_one("#run", Button).disabled = False
        bad = f", {samples.bad_reads} bad reads" if samples.bad_reads else ""
        self._say(f"{samples.path}: {len(samples)} samples{bad}. Run with ctrl+r.")
        self._show(None)
        self._plot_distances(samples)

    @on(Calibrated)
    def _calibrated(self, message: Calibrated) -> None:
        # Shown from the parameter table's own message pump: it measures its
        # columns right after it gets its rows, before the screen draws it (a
        # table drawn in between keeps its first, too narrow, cells).
        self.query_one(ParameterTable).call_later(self._show_calibration, message.outcome, message.identifiability)

    def _show_calibration(self, outcome: CalibrationOutcome, identifiability: Identifiability) -> None:
        self.query_one("#run", Button).disabled = False
        self._show(outcome, identifiability)
        quality = outcome.quality
        path = outcome.samples.path
        if outcome.accepted and quality.status is QualityStatus.OK:
            self._say(f"Optimized on {path}: quality {verdict(quality)}. Save the calibrated profile with ctrl+s.")
            return
        # What is not plainly good is shown where it says why.
        self.query_one("#tabs", TabbedContent).active = "quality"
        if outcome.accepted:
            self._say(f"Optimized on {path}: quality {verdict(quality)}, {len(quality.warnings)} to read in the "
                      "Quality tab before saving (ctrl+s).")
        else:
            self._say(f"{path}: quality {verdict(quality)}, not to be used: the Quality tab says why.", error=True)

    @on(OptimizationFailed)
    def _optimization_failed(self, message: OptimizationFailed) -> None:
        self.query_one("#run", Button).disabled = False
        self._say(message.text, error=True)

    def action_save(self) -> None:
        """Save the calibrated profile: asks for the file, and first, for a fit not to be trusted, whether to."""
        outcome = self.outcome
        if outcome is None:
            self._say("Nothing to save: run an optimization first (ctrl+r).", error=True)
            return
        if not outcome.success:
            self._say(f"Nothing to save: {outcome.reason}.", error=True)
            return
        if outcome.accepted:
            self._ask_target(outcome, force=False)
            return

        def answered(yes: bool | None) -> None:
            if yes:
                self._ask_target(outcome, force=True)
            else:
                self._say("Not saved.")

        self.app.push_screen(ConfirmDialog(
            f"This fit is not to be trusted ({verdict(outcome.quality)}): {outcome.quality.reason()}.\n\n"
            "Its zero references must not go into the controller. Save it anyway? Its [provenance] will say "
            'quality = "failed".', yes="Save anyway", no="Cancel"), answered)

    def _ask_target(self, outcome: CalibrationOutcome, force: bool) -> None:
        """Ask for the file to save `outcome` in (`force`: it is not accepted, and the user said save it)."""
        source = outcome.request.profile.path
        stem = source.stem if source is not None else "profile"
        default = self.session.save_dir / f"{stem}-calibrated.toml"
        self.app.push_screen(
            # The user's profile folder does not exist on a fresh machine: saving makes it.
            PathDialog("Save the calibrated profile as", default=default, browse=None, must_exist=False,
                       new_folder=True),
            lambda path: self._check_target(outcome, path, force),
        )

    def _check_target(self, outcome: CalibrationOutcome, path: Path | None, force: bool) -> None:
        """Write to a new file at once; replace an existing one, or the profile in use, only when the user says so."""
        if path is None:
            return
        active = self._is_active(path)
        if not (active or path.is_file()):
            self._write(outcome, path, force, overwrite=False)
            return
        what = "is the profile in use (chosen on F2)" if active else "exists"
        later = (" planecal goes on with the values loaded before until you choose the profile again (F2)."
                 if active else "")
        question = (f"{shown(path)} {what}. Replace it with the calibrated profile? The old file is kept as "
                    f"{backup_path(path).name}.{later}")

        def answered(yes: bool | None) -> None:
            if yes:
                self._write(outcome, path, force, overwrite=True)
            else:
                self._say(f"Not saved: {shown(path)} is unchanged.")

        self.app.push_screen(ConfirmDialog(question, yes="Replace", no="Cancel"), answered)

    def _is_active(self, path: Path) -> bool:
        """`path` is the file of the profile in use."""
        profile = self.session.profile
        return profile is not None and profile.path is not None and profile.path.resolve() == path.resolve()

    def _write(self, outcome: CalibrationOutcome, path: Path, force: bool, overwrite: bool) -> None:
        """Save `outcome` to `path`, making its folder; the message names the file, its backup and the zeros."""
        made = not path.parent.is_dir()
        try:
            backup = save_calibrated_profile(outcome, path, overwrite=overwrite, force=force, create_folder=True)
        except PlanecalError as exc:
            self._say(str(exc), error=True)
            return
        where = f"Written to {shown(path)}"
        if backup is not None:
            # Named within the file's folder: a second long path would not fit 80 columns.
            where += f"; the old file kept beside it as {backup.name}"
        elif made:
            where += " (its folder made)"
        if force:
            self._say(f"{where}. Quality {verdict(outcome.quality)}: its zero references are not for the "
                      "controller (its [provenance] says so).", error=True)
            return
        result = outcome.result
        zeros = [f"q{j + 1} {c} ({h})" for j, (c, h) in enumerate(
            zip(result.encoder_zero_counts, result.encoder_zero_hex)) if (j + 1) in result.joints]
        # The zero references first, none split over two lines; a long path must not push them out of view.
        width = self.query_one("#message", Static).content_size.width or MESSAGE_WIDTH
        self._say("\n".join([*packed("New zero references:", zeros, width), f"{where}."]))
        self.query_one("#tabs", TabbedContent).active = "zeros"

    def action_report(self) -> None:
        """Write the calibration report (asks for the file)."""
        outcome = self.outcome
        if outcome is None or not outcome.success:
            self._say("Nothing to report: run a successful optimization first.", error=True)
            return
        samples = outcome.request.samples
        default = samples.with_name(f"{samples.stem}-report.md")
        self.app.push_screen(
            PathDialog("Write the calibration report (Markdown, with a .json twin) as", default=default,
                       must_exist=False),
            self._report_to,
        )

    def report_request(self, outcome: CalibrationOutcome) -> ReportRequest:
        """The report of `outcome`: ``planecal report``'s with a hold-out validation, the subsets as last analysed.

        The hold-out fits on 30% of the samples when they determine the
        parameters (`holdout_for`). The subset analysis is the Analysis
        screen's, when it ran on this optimization (the default ``planecal
        report``'s otherwise). The accuracy and the gauge block are in when
        the file was sampled on the simulated cell in this session, whose
        truth is known.
        """
        session = self.session
        analysis = session.analysis
        analysed = analysis is not None and analysis.calibration is outcome
        subsets = analysis.request.subsets if analysis is not None and analysed else SubsetSpec()
        seed = analysis.request.seed if analysis is not None and analysed else 0
        truth = session.truths.get(outcome.request.samples.resolve())
        return ReportRequest(outcome.request, subsets, holdout_for(outcome), truth, seed=seed)

    def _report_to(self, path: Path | None) -> None:
        outcome = self.outcome
        if path is None or outcome is None:
            return
        self._say(f"Writing {path} ...")
        self._write_report(self.report_request(outcome), outcome, path)

    @work(thread=True, exclusive=True, group="report", exit_on_error=False)
    def _write_report(self, request: ReportRequest, outcome: CalibrationOutcome, path: Path) -> None:
        deliver(self, lambda: write_report(build_report(request, calibrated=outcome), path), self.ReportWritten,
                self.ReportFailed)

    @on(ReportWritten)
    def _report_written(self, message: ReportWritten) -> None:
        markdown, data = message.files
        self._say(f"Report written to {markdown} and {data}.")

    @on(ReportFailed)
    def _report_failed(self, message: ReportFailed) -> None:
        self._say(message.text, error=True)

    # -- showing --------------------------------------------------------------

    def _say(self, message: str, error: bool = False) -> None:
        self.query_one("#message", Static).update(Text(message, style="bold red" if error else ""))

    def _show(self, outcome: CalibrationOutcome | None, identifiability: Identifiability | None = None) -> None:
        self.outcome = outcome
        if outcome is not None and outcome.success:
            self.session.calibration, self.session.analysis = outcome, None
        result = None if outcome is None else outcome.result
        self.query_one(ResultSummary).show(result)
        self.query_one(QualityReport).show(None if outcome is None else outcome.quality, identifiability)
        self.query_one(ParameterTable).show(result)
        self.query_one(ZeroTable).show(result)
        self.query_one("#zeros-hint", Static).update(ZEROS_HINT if result is None or result.accepted else ZEROS_REFUSED)
        # A fit that did not diverge may be saved; one not accepted only after a confirmation.
        self.query_one("#save", Button).disabled = result is None or not result.success
        for plot_id in ("plot-distances", "plot-convergence", "plot-initial", "plot-updated"):
            self.query_one(f"#{plot_id}", PlotView).show(None)
        if result is None:
            return
        self._plot_distances(result.samples)
        history = result.history
        self.query_one("#plot-convergence", PlotView).show(plotting.Curve(
            np.array([h.iteration for h in history]), np.array([h.max_abs_error for h in history]) * 1e3,
            "iteration", log_y=True,
        ))
        self.query_one("#plot-initial", PlotView).show(
            plotting.Histogram(result.initial_residuals[result.used] * 1e3))
        self.query_one("#plot-updated", PlotView).show(plotting.Histogram(result.residuals[result.used] * 1e3))

    def _plot_distances(self, samples: SampleSet) -> None:
        self.query_one("#plot-distances", PlotView).show(plotting.Histogram(samples.distances * 1e3))
