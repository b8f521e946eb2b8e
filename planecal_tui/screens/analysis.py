"""The analysis screen: how the joint offsets spread with the number of samples.

Seed 9.3's result analysis on the last optimization's samples:
`planecal_core.workflows.analyze` (what ``planecal analyze`` runs)
calibrates random subsets of each size in a worker; the table and the plot
show the spread of each joint's offset against the size, next to what the
covariance predicts. Sizes left at ``auto`` are chosen from the pool.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from rich.text import Text
from textual import on, work
from textual.app import ComposeResult
from textual.binding import Binding, BindingType
from textual.containers import Horizontal, VerticalScroll
from textual.message import Message
from textual.widgets import Button, DataTable, Footer, Header, Input, Label, ProgressBar, Static

from planecal_core.analysis.subsets import DEFAULT_REPEATS
from planecal_core.workflows import Analysis, AnalyzeRequest, CalibrationOutcome, SubsetSpec, analyze, options
from planecal_core.workflows.options import AUTO

from .. import plotting
from ..base import SessionScreen
from ..css import stylesheet
from ..fields import FieldError, read_field
from ..widgets import PlotView
from ..work import Failed, deliver


class AnalysisScreen(SessionScreen):
    """Subset sizes and repeats, Run, then the spread table and plot."""

    DEFAULT_CSS = stylesheet(__file__)
    BINDINGS: ClassVar[list[BindingType]] = [Binding("ctrl+r", "run", "Run analysis")]

    class Progress(Message):
        """`done` of `total` calibrations of the analysis are made."""

        def __init__(self, done: int, total: int) -> None:
            super().__init__()
            self.done = done
            self.total = total

    class Analysed(Message):
        """The analysis is done."""

        def __init__(self, analysis: Analysis) -> None:
            super().__init__()
            self.analysis = analysis

    class AnalysisFailed(Failed):
        """The analysis failed."""

    def compose(self) -> ComposeResult:
        yield Header()
        with Horizontal(id="controls"):
            yield Label("Subset sizes", classes="label")
            yield Input(AUTO, id="sizes", compact=True, tooltip="sizes such as 30,50,100, or auto: from the pool")
            yield Label("Repeats", classes="label")
            yield Input(str(DEFAULT_REPEATS), id="repeats", compact=True)
            yield Button("Run", id="run", variant="primary", compact=True)
        yield ProgressBar(total=1, show_eta=False, id="bar")
        yield Static("", id="message")
        yield DataTable(id="spread", cursor_type="row", zebra_stripes=True)
        # The analysis' notes can be long: they scroll (Tab to them) rather than being cut.
        with VerticalScroll(id="notes-box"):
            yield Static("", id="notes")
        yield PlotView("Spread of the joint offsets [mrad] against subset size", id="plot-spread",
                       placeholder="run the analysis (ctrl+r) after an optimization (F4)")
        yield Footer(compact=True, show_command_palette=False)

    def on_screen_resume(self) -> None:
        calibration = self.session.calibration
        if calibration is None:
            self._say("No optimization yet: run one on the optimization screen (F4).")
            return
        result = calibration.result
        self._say(f"Samples: {result.samples.path}, {result.samples_used} in use. Run the analysis with ctrl+r.")

    def on_button_pressed(self, event: Button.Pressed) -> None:
        self.action_run()

    def on_input_submitted(self, event: Input.Submitted) -> None:
        self.action_run()

    def action_run(self) -> None:
        """Analyse the last optimization's samples in a worker."""
        calibration = self.session.calibration
        if calibration is None:
            self._say("No optimization yet: run one on the optimization screen (F4).", error=True)
            return
        try:
            sizes = read_field(self.query_one("#sizes", Input), "Subset sizes", options.subset_sizes)
            repeats = read_field(self.query_one("#repeats", Input), "Repeats", options.repeats)
        except FieldError as exc:
            self._say(str(exc), error=True)
            return
        request = AnalyzeRequest(calibration.request, SubsetSpec(sizes, repeats))
        self.query_one("#run", Button).disabled = True
        self._say("Calibrating the subsets ...")
        self._analyse(request, calibration)

    @work(thread=True, exclusive=True, group="analysis", exit_on_error=False)
    def _analyse(self, request: AnalyzeRequest, calibration: CalibrationOutcome) -> None:
        def progress(done: int, total: int) -> None:
            self.post_message(self.Progress(done, total))

        deliver(self, lambda: analyze(request, calibrated=calibration, progress=progress), self.Analysed,
                self.AnalysisFailed)

    @on(Progress)
    def _progress(self, message: Progress) -> None:
        self.query_one("#bar", ProgressBar).update(total=message.total, progress=message.done)

    @on(AnalysisFailed)
    def _failed(self, message: AnalysisFailed) -> None:
        self.query_one("#run", Button).disabled = False
        self._say(message.text, error=True)

    @on(Analysed)
    def _analysed(self, message: Analysed) -> None:
        # Shown from the table's own message pump: it measures its columns
        # right after it gets its rows, before the screen draws it.
        self.query_one("#spread", DataTable).call_later(self._show, message.analysis)

    def _show(self, analysis: Analysis) -> None:
        self.query_one("#run", Button).disabled = False
        subsets = analysis.subsets
        sizes, std, predicted = subsets.joint_spread_by_size()
        table: DataTable[str | Text] = self.query_one("#spread", DataTable)
        table.clear(columns=True)
        # Short headers, so that the table fits 80 columns; the message names the unit.
        table.add_columns("size", "fits", *(f"q{j} std" for j in subsets.joints),
                          *(f"q{j} pred" for j in subsets.joints))
        for row, s, p in zip(subsets.rows, std, predicted):
            table.add_row(str(row.size), f"{row.fits}/{row.repeats}",
                          *(Text(f"{v * 1e3:.4f}", justify="right") for v in np.concatenate([s, p])))
        if len(sizes):
            self.query_one("#plot-spread", PlotView).show(plotting.Lines(
                sizes, std.T * 1e3, [f"q{j}" for j in subsets.joints], "subset size", log_y=True))
        self._say(f"{len(subsets.rows)} sizes analysed: the spread (std) of each offset over the subsets and "
                  "the spread the pool's covariance predicts (pred), mrad.", error=not subsets.rows)
        self.query_one("#notes", Static).update("\n".join(f"• {w}" for w in subsets.warnings))
        # Last: the screens and the tests take the analysis as shown once it is here.
        self.session.analysis = analysis

    def _say(self, message: str, error: bool = False) -> None:
        self.query_one("#message", Static).update(Text(message, style="bold red" if error else ""))
