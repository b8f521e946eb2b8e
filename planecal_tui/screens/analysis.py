"""The analysis screen: can the offsets be trusted? (seed 8.4 and 9.3).

On the last optimization's samples, in a worker, `planecal_core.workflows.build_report`
(what ``planecal report`` runs) computes what the tabs show:

- Subsets: random subsets of each size calibrated; the spread of each
  joint's offset against the size, next to what the covariance predicts.
  Sizes left at ``auto`` are chosen from the pool (`choose_subset_sizes`),
  and the message says which.
- Bootstrap: the percentile intervals of the joint offsets.
- Hold-out: a fit on a share of the samples (`holdout_for`, as the report
  the optimization screen writes), validated on the others.
- Gauge block: the virtual gauge block, for a file sampled on the
  simulated cell in this session (its truth is known).

The figures are the report's: the optimization screen's report (ctrl+b)
takes this analysis' sizes, repeats, bootstrap and seed.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from rich.text import Text
from textual import on, work
from textual.app import ComposeResult
from textual.binding import Binding, BindingType
from textual.containers import Horizontal, VerticalScroll
from textual.message import Message
from textual.widgets import (
    Button,
    DataTable,
    Footer,
    Header,
    Input,
    Label,
    ProgressBar,
    Static,
    TabbedContent,
    TabPane,
)

from planecal_core.analysis.subsets import DEFAULT_REPEATS, SubsetAnalysis
from planecal_core.analysis.validation import DEFAULT_TRAIN_SHARE
from planecal_core.workflows import (
    DEFAULT_BOOTSTRAP,
    Analysis,
    AnalyzeRequest,
    CalibrationOutcome,
    Report,
    ReportRequest,
    SubsetSpec,
    build_report,
    holdout_for,
    options,
)
from planecal_core.workflows.options import AUTO

from .. import plotting
from ..base import SessionScreen
from ..css import stylesheet
from ..fields import FieldError, read_field
from ..widgets import BootstrapTable, GaugeTable, HoldoutTable, PlotView
from ..work import Failed, deliver

#: The seed of the analysis (``planecal report``'s default).
SEED = 0


class AnalysisScreen(SessionScreen):
    """Subset sizes, repeats and bootstrap, Run, then the tabs of the analysis."""

    DEFAULT_CSS = stylesheet(__file__)
    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("ctrl+r", "run", "Run analysis"),
        Binding("ctrl+t", "next_tab", "Next tab"),
    ]

    class Progress(Message):
        """`done` of `total` calibrations of the analysis are made."""

        def __init__(self, done: int, total: int) -> None:
            super().__init__()
            self.done = done
            self.total = total

    class Analysed(Message):
        """The analysis is done: `report` holds every section the screen shows."""

        def __init__(self, report: Report) -> None:
            super().__init__()
            self.report = report

    class AnalysisFailed(Failed):
        """The analysis failed."""

    #: The optimization being analysed in the worker, if any.
    _analysing: CalibrationOutcome | None = None

    def compose(self) -> ComposeResult:
        yield Header()
        with Horizontal(id="controls"):
            yield Label("Subset sizes", classes="label")
            yield Input(AUTO, id="sizes", compact=True, tooltip="sizes such as 30,50,100, or auto: from the pool")
            yield Label("Repeats", classes="label")
            yield Input(str(DEFAULT_REPEATS), id="repeats", compact=True, tooltip="subsets per size")
            yield Label("Bootstrap", classes="label")
            yield Input(str(DEFAULT_BOOTSTRAP), id="bootstrap", compact=True,
                        tooltip="resamples of the pool for the offsets' intervals (0 for none)")
            yield Button("Run", id="run", variant="primary", compact=True)
        yield ProgressBar(total=1, show_eta=False, id="bar")
        yield Static("", id="message")
        with TabbedContent(id="tabs"):
            with TabPane("Subsets", id="subsets"):
                yield DataTable(id="spread", cursor_type="row", zebra_stripes=True)
                # The analysis' notes can be long: they scroll (Tab to them) rather than being cut.
                with VerticalScroll(id="notes-box"):
                    yield Static("", id="notes")
                yield PlotView("Spread of the joint offsets [mrad] against subset size", id="plot-spread",
                               placeholder="run the analysis (ctrl+r) after an optimization (F4)")
            with TabPane("Bootstrap", id="bootstrap-tab"):
                yield Static("", id="bootstrap-hint", classes="hint")
                yield BootstrapTable(id="bootstrap-table")
            with TabPane("Hold-out", id="holdout-tab"):
                yield Static("", id="holdout-hint", classes="hint")
                yield HoldoutTable(id="holdout-table")
            with TabPane("Gauge block", id="gauge-tab"):
                yield Static("", id="gauge-hint", classes="hint")
                yield GaugeTable(id="gauge-table")
                yield Static("", id="accuracy", classes="hint")
        yield Footer(compact=True, show_command_palette=False)

    def on_screen_resume(self) -> None:
        calibration = self.session.calibration
        analysis = self.session.analysis
        if calibration is not None and (self._analysing is calibration or (
                analysis is not None and analysis.calibration is calibration)):
            return  # what the screen shows, or is computing, is still the last optimization's
        # Another optimization since (or none): the old figures are not its own.
        self._clear()
        if calibration is None:
            self._say("No optimization yet: run one on the optimization screen (F4).")
            return
        result = calibration.result
        self._say(f"Samples: {result.samples.path}, {result.samples_used} in use. Run the analysis with ctrl+r.")

    def _clear(self) -> None:
        """Show no analysis."""
        self.query_one("#spread", DataTable).clear(columns=True)
        self.query_one("#plot-spread", PlotView).show(None)
        self.query_one("#bar", ProgressBar).update(total=1, progress=0)
        self.query_one(BootstrapTable).show(None)
        self.query_one(HoldoutTable).show(None)
        self.query_one(GaugeTable).show(None)
        for static in ("#notes", "#bootstrap-hint", "#holdout-hint", "#gauge-hint", "#accuracy"):
            self.query_one(static, Static).update("")

    def on_button_pressed(self, event: Button.Pressed) -> None:
        self.action_run()

    def on_input_submitted(self, event: Input.Submitted) -> None:
        self.action_run()

    def report_request(self, calibration: CalibrationOutcome, subsets: SubsetSpec) -> ReportRequest:
        """What the screen computes: the report the optimization screen would write after this analysis.

        The hold-out fits on the default share of the samples when that
        determines the parameters (`holdout_for`); the truth is the
        simulated cell's, when this session sampled the file there.
        """
        truth = self.session.truths.get(calibration.request.samples.resolve())
        return ReportRequest(calibration.request, subsets, holdout_for(calibration), truth, seed=SEED)

    def action_run(self) -> None:
        """Analyse the last optimization's samples in a worker."""
        calibration = self.session.calibration
        if calibration is None:
            self._say("No optimization yet: run one on the optimization screen (F4).", error=True)
            return
        try:
            sizes = read_field(self.query_one("#sizes", Input), "Subset sizes", options.subset_sizes)
            repeats = read_field(self.query_one("#repeats", Input), "Repeats", options.repeats)
            bootstrap = read_field(self.query_one("#bootstrap", Input), "Bootstrap", options.bootstrap)
        except FieldError as exc:
            self._say(str(exc), error=True)
            return
        request = self.report_request(calibration, SubsetSpec(sizes, repeats, bootstrap))
        self.query_one("#run", Button).disabled = True
        self._analysing = calibration
        self._say("Calibrating the subsets, the bootstrap and the hold-out ...")
        self._analyse(request, calibration)

    @work(thread=True, exclusive=True, group="analysis", exit_on_error=False)
    def _analyse(self, request: ReportRequest, calibration: CalibrationOutcome) -> None:
        def progress(done: int, total: int) -> None:
            self.post_message(self.Progress(done, total))

        deliver(self, lambda: build_report(request, calibrated=calibration, progress=progress), self.Analysed,
                self.AnalysisFailed)

    @on(Progress)
    def _progress(self, message: Progress) -> None:
        self.query_one("#bar", ProgressBar).update(total=message.total, progress=message.done)

    @on(AnalysisFailed)
    def _failed(self, message: AnalysisFailed) -> None:
        self.query_one("#run", Button).disabled = False
        self._analysing = None
        self._say(message.text, error=True)

    @on(Analysed)
    def _analysed(self, message: Analysed) -> None:
        # Shown from the table's own message pump: it measures its columns
        # right after it gets its rows, before the screen draws it.
        self.query_one("#spread", DataTable).call_later(self._show, message.report)

    def _show(self, report: Report) -> None:
        self.query_one("#run", Button).disabled = False
        self._analysing = None
        if report.calibration is not self.session.calibration:
            self._say("Another optimization ran meanwhile: run the analysis again (ctrl+r).", error=True)
            return
        spec, subsets = report.request.subsets, report.subsets
        assert spec is not None and subsets is not None  # the screen always asks for them
        self._show_subsets(subsets, report.warnings)
        self._show_bootstrap(report)
        self._show_holdout(report)
        self._show_gauge(report)
        sizes = ", ".join(str(r.size) for r in subsets.rows)
        chosen = f" (auto for {subsets.pool_size} samples: {sizes})" if spec.sizes is None and sizes else ""
        self._say(f"{len(subsets.rows)} sizes analysed{chosen}. std: each offset's spread over the subsets; "
                  "pred: as the pool's covariance predicts; mrad.", error=not subsets.rows)
        # Last: the screens and the tests take the analysis as shown once it is here. The
        # optimization screen's report takes its subsets and seed from it.
        self.session.analysis = Analysis(AnalyzeRequest(report.request.calibration, spec, report.request.seed),
                                         report.calibration, report.identifiability, subsets)

    def _show_subsets(self, subsets: SubsetAnalysis, warnings: tuple[str, ...]) -> None:
        sizes, std, predicted = subsets.joint_spread_by_size()
        table: DataTable[str | Text] = self.query_one("#spread", DataTable)
        table.clear(columns=True)
        # Short headers, so that the table fits 80 columns; the message names the unit.
        table.add_columns("size", "fits", *(f"q{j} std" for j in subsets.joints),
                          *(f"q{j} pred" for j in subsets.joints))
        for row, s, p in zip(subsets.rows, std, predicted):
            table.add_row(str(row.size), f"{row.fits}/{row.repeats}",
                          *(Text(f"{v * 1e3:.4f}", justify="right") for v in np.concatenate([s, p])))
        plot = self.query_one("#plot-spread", PlotView)
        plot.show(plotting.Lines(sizes, std.T * 1e3, [f"q{j}" for j in subsets.joints], "subset size", log_y=True)
                  if len(sizes) else None)
        self.query_one("#notes", Static).update("\n".join(f"• {w}" for w in warnings))

    def _show_bootstrap(self, report: Report) -> None:
        assert report.subsets is not None
        b = report.subsets.bootstrap
        result = report.calibration.result
        # Zero counts mean nothing to a controller that reports joint angles (as planecal analyze).
        self.query_one(BootstrapTable).show(b, counts=not result.joint_unit.is_angle)
        self._hint("bootstrap", "No bootstrap: set Bootstrap above 0 and run again." if b is None else
                   f"{b.confidence:.0%} intervals of each joint offset's correction, from {b.resamples} "
                   "resamples of the pool, and as new zero-reference counts:")

    def _show_holdout(self, report: Report) -> None:
        h = report.holdout
        self.query_one(HoldoutTable).show(h)
        if h is None:
            self._hint("holdout", f"No hold-out validation: a fit on {DEFAULT_TRAIN_SHARE:.0%} of the "
                       f"{len(report.calibration.samples)} samples would not determine the parameters well "
                       "(planecal report --holdout can fit on a larger share).")
            return
        # The ratio says whether the fit generalises: near 1, the model explains samples it never saw.
        ratio = f" ({h.after.rms / h.fit.rms:.2f}x)" if h.fit.rms > 0 else ""
        self._hint("holdout", f"Fit on {len(h.train_rows)} samples, validated on the other {len(h.test_rows)}: "
                   f"held-out rms {h.after.rms:.4f} mm against the fit's {h.fit.rms:.4f} mm{ratio}.")

    def _show_gauge(self, report: Report) -> None:
        self.query_one(GaugeTable).show(report.gauge)
        if report.request.truth is None:
            self._hint("gauge", "No gauge block: it needs the simulated cell's truth, known for a file "
                       "sampled on the simulated cell in this session (F3).")
        elif report.gauge is None:
            self._hint("gauge", "No gauge block: it could not be placed (see the notes on the Subsets tab).")
        else:
            self._hint("gauge", f"A {report.request.gauge_length_mm:g} mm gauge block measured on the simulated "
                       "cell with the nominal (before) and the calibrated (after) model:")
        accuracy = "" if report.accuracy is None else self._accuracy_text(report.accuracy.to_dict())
        self.query_one("#accuracy", Static).update(accuracy)

    @staticmethod
    def _accuracy_text(acc: dict[str, Any]) -> str:
        """The report's accuracy section in two lines: the flange error over the grid, ISO 9283's worst AP_p."""
        before, after = acc["grid_before"], acc["grid_after"]
        ap_before, ap_after = acc["iso9283_before"]["ap_max_mm"], acc["iso9283_after"]["ap_max_mm"]
        return (f"Flange position error over {acc['grid_points']} grid poses, before -> after: mean "
                f"{before['mean_mm']:.4f} -> {after['mean_mm']:.4f} mm, max {before['max_mm']:.4f} -> "
                f"{after['max_mm']:.4f} mm; ISO 9283 AP_p max {ap_before:.4f} -> {ap_after:.4f} mm.")

    def _hint(self, tab: str, text: str) -> None:
        self.query_one(f"#{tab}-hint", Static).update(text)

    def _say(self, message: str, error: bool = False) -> None:
        self.query_one("#message", Static).update(Text(message, style="bold red" if error else ""))
