"""The optimization screen (seed 7.3.2, figures 53-54).

Open a sample file, set the controls, run `planecal_core.calibrate` in a
worker thread, review the parameters, the zero references and the four plots
of figure 54, and save the calibrated profile.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
from rich.text import Text
from textual import work
from textual.binding import Binding
from textual.containers import Grid, Horizontal, Vertical
from textual.screen import Screen
from textual.widgets import Button, Footer, Header, Input, Label, Static, TabbedContent, TabPane
from textual.worker import WorkerState

from planecal_core import PlanecalError, calibrate, load_samples, save_profile
from planecal_core.analysis import write_report
from planecal_core.calibration import CalibrationResult, solver_options
from planecal_core.profile import Profile
from planecal_core.solver import SolverOptions

from .. import plotting
from ..css import stylesheet
from ..errors import error_text
from ..fields import FieldError, read_number
from ..widgets import ParameterTable, PlotView, ResultSummary, ZeroTable
from .path_dialog import PathDialog

TABS = ("results", "zeros", "plots")


class OptimizationScreen(Screen):
    """Sample file, solver controls, results, plots, save."""

    DEFAULT_CSS = stylesheet(__file__)
    BINDINGS = [
        Binding("ctrl+o", "open", "Open"),
        Binding("ctrl+r", "run", "Run"),
        Binding("ctrl+s", "save", "Save"),
        Binding("ctrl+b", "report", "Report"),
        Binding("ctrl+t", "next_tab", "Next tab", show=False),
    ]

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.result = None
        self._generation = None
        self._offered = None

    def compose(self):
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
            with TabPane("Zero counts", id="zeros"):
                yield Static("New zero-reference counts to enter into the controller "
                             "(decimal and hex; bold where they change):", id="zeros-hint")
                yield ZeroTable(id="zero-table")
            with TabPane("Plots", id="plots"):
                with Grid(id="plot-grid"):
                    yield PlotView("Measured distance [mm]", id="plot-distances")
                    yield PlotView("Max |model error| per iteration [mm]", id="plot-convergence")
                    yield PlotView("Model error, initial parameters [mm]", id="plot-initial")
                    yield PlotView("Model error, updated parameters [mm]", id="plot-updated")
        yield Footer(compact=True)

    def on_mount(self):
        self.query_one(ResultSummary).show(None)

    def on_screen_resume(self):
        session = self.app.session
        if self._generation != session.profile_generation:
            self._generation = session.profile_generation
            self._reset_controls()
        if session.last_samples is not None and session.last_samples != self._offered:
            # A file sampled since this screen was last shown comes first.
            self._offered = session.last_samples
            self.query_one("#samples", Input).value = str(session.last_samples)

    def _reset_controls(self) -> None:
        """Fill the controls from the profile's solver options (the solver's without a profile); clear old results."""
        profile = self.app.session.profile
        options = solver_options(profile) if profile is not None else SolverOptions()
        sigma = options.outlier_sigma if options.eliminate_outliers else 0
        self.query_one("#outlier_sigma", Input).value = f"{sigma:g}"
        self.query_one("#improvement_limit", Input).value = f"{options.improvement_limit:g}"
        self.query_one("#max_iterations", Input).value = str(options.max_iterations)
        self._show(None)

    # -- reading the controls -------------------------------------------------

    def _settings(self, profile: Profile) -> SolverOptions:
        """The profile's solver options as the controls set them; `FieldError` names a bad control."""
        sigma = read_number(self.query_one("#outlier_sigma", Input), "Outlier threshold",
                            "a number of standard deviations >= 0 (0 = off)", float, lambda v: v >= 0)
        limit = read_number(self.query_one("#improvement_limit", Input), "Improvement limit", "a number >= 0",
                            float, lambda v: v >= 0)
        iterations = read_number(self.query_one("#max_iterations", Input), "Max iterations",
                                 "a positive whole number", int, lambda v: v > 0)
        changes = {"eliminate_outliers": sigma > 0, "improvement_limit": limit, "max_iterations": iterations}
        if sigma > 0:  # 0 is the control's "off": the threshold itself stays the profile's
            changes["outlier_sigma"] = sigma
        return replace(solver_options(profile), **changes)

    def _samples_path(self):
        text = self.query_one("#samples", Input).value.strip()
        if not text:
            raise FieldError("Samples: choose a sample file first (ctrl+o)")
        return Path(text)

    # -- actions --------------------------------------------------------------

    def action_open(self):
        session = self.app.session
        suggestions = [("just sampled", session.last_samples)] if session.last_samples is not None else []
        current = self.query_one("#samples", Input).value.strip()
        default = Path(current) if current else session.last_samples
        self.app.push_screen(
            PathDialog("Open a sample file", default=default, suggestions=suggestions, browse=session.sample_dir),
            self._opened,
        )

    def _opened(self, path):
        if path is None:
            return
        self.query_one("#samples", Input).value = str(path)
        self._preview(path)

    def on_input_submitted(self, event):
        if event.input.id == "samples":
            try:
                self._preview(self._samples_path())
            except FieldError as exc:
                self._say(str(exc), error=True)
        else:
            self.action_run()

    def on_button_pressed(self, event):
        {"open": self.action_open, "run": self.action_run, "save": self.action_save}[event.button.id]()

    def _preview(self, path):
        """Load the file in a worker; the distance histogram shows what it holds."""
        if self.app.session.profile is None:
            self._say("Choose a profile first (F2).", error=True)
            return
        self._say(f"Loading {path} ...")
        self._load(path, self.app.session.profile)

    @work(thread=True, exclusive=True, group="optimization", exit_on_error=False)
    def _load(self, path, profile):
        return load_samples(path, profile)

    def action_run(self):
        profile = self.app.session.profile
        if profile is None:
            self._say("Choose a profile first (F2).", error=True)
            return
        try:
            path = self._samples_path()
            options = self._settings(profile)
        except FieldError as exc:
            self._say(str(exc), error=True)
            return
        self._say(f"Optimizing on {path} ...")
        self.query_one("#run", Button).disabled = True
        self._calibrate(path, profile, options)

    @work(thread=True, exclusive=True, group="optimization", exit_on_error=False)
    def _calibrate(self, path: Path, profile: Profile, options: SolverOptions) -> CalibrationResult:
        return calibrate(profile, load_samples(path, profile), options=options)

    def on_worker_state_changed(self, event):
        worker = event.worker
        if worker.group not in ("optimization", "report") or event.state not in (WorkerState.SUCCESS,
                                                                                   WorkerState.ERROR):
            return
        if worker.group == "report":
            if event.state == WorkerState.SUCCESS:
                self._say(f"Report written to {worker.result} and {worker.result.with_suffix('.json')}.")
            else:
                self._say(error_text(worker.error), error=True)
            return
        self.query_one("#run", Button).disabled = False
        if event.state == WorkerState.ERROR:
            self._say(error_text(worker.error), error=True)
            return
        value = worker.result
        if worker.name == "_load":
            bad = f", {value.bad_reads} bad reads" if value.bad_reads else ""
            self._say(f"{value.path}: {len(value)} samples{bad}. Run with ctrl+r.")
            self._show(None)
            self._plot_distances(value)
        else:
            self._show(value)
            if value.success:
                self._say(f"Optimized on {value.samples.path}. Save the calibrated profile with ctrl+s.")
            else:
                self._say(f"{value.samples.path}: {value.reason}", error=True)

    def action_save(self):
        if self.result is None or not self.result.success:
            self._say("Nothing to save: run a successful optimization first.", error=True)
            return
        session = self.app.session
        source = getattr(self.result.profile, "path", None)
        stem = source.stem if source is not None else "profile"
        default = session.save_dir / f"{stem}-calibrated.toml"
        self.app.push_screen(
            PathDialog("Save the calibrated profile as", default=default, browse=None, must_exist=False),
            self._save_to,
        )

    def _save_to(self, path):
        if path is None:
            return
        try:
            save_profile(self.result.calibrated_profile, path)
        except PlanecalError as exc:
            self._say(str(exc), error=True)
            return
        zeros = ", ".join(f"q{j + 1} {c} ({h})" for j, (c, h) in enumerate(
            zip(self.result.encoder_zero_counts, self.result.encoder_zero_hex)) if (j + 1) in self.result.joints)
        self._say(f"Calibrated profile written to {path}. New zero references: {zeros}")
        self.query_one("#tabs", TabbedContent).active = "zeros"

    def action_report(self):
        if self.result is None or not self.result.success:
            self._say("Nothing to report: run a successful optimization first.", error=True)
            return
        default = self.result.samples.path.with_name(f"{self.result.samples.path.stem}-report.md")
        self.app.push_screen(
            PathDialog("Write the calibration report (Markdown, with a .json twin) as", default=default,
                       must_exist=False),
            self._report_to,
        )

    def _report_to(self, path):
        if path is None:
            return
        self._say(f"Writing {path} ...")
        self._write_report(self.result, self.app.session.analysis, path)

    @work(thread=True, exclusive=True, group="report", exit_on_error=False)
    def _write_report(self, result, analysis, path):
        sections = {} if analysis is None else {"subsets": analysis}
        write_report(result, path, json_path=path.with_suffix(".json"), **sections)
        return path

    def action_next_tab(self):
        tabs = self.query_one("#tabs", TabbedContent)
        tabs.active = TABS[(TABS.index(tabs.active) + 1) % len(TABS)]

    # -- showing --------------------------------------------------------------

    def _say(self, message, error=False):
        self.query_one("#message", Static).update(Text(message, style="bold red" if error else ""))

    def _show(self, result):
        self.result = result
        if result is not None and result.success:
            self.app.session.result, self.app.session.analysis = result, None
        self.query_one(ResultSummary).show(result)
        self.query_one(ParameterTable).show(result)
        self.query_one(ZeroTable).show(result)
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

    def _plot_distances(self, samples):
        self.query_one("#plot-distances", PlotView).show(plotting.Histogram(samples.distances * 1e3))

