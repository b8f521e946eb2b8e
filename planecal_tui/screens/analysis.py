"""The analysis screen: how the joint offsets spread with the number of samples.

Seed 9.3's result analysis on the last optimization's samples:
`planecal_core.analysis.subset_analysis` calibrates random subsets of each
size in a worker; the table and the plot show the spread of each joint's
offset against the size, next to what the covariance predicts.
"""

from __future__ import annotations

import numpy as np
from rich.text import Text
from textual import work
from textual.binding import Binding
from textual.containers import Horizontal
from textual.screen import Screen
from textual.widgets import Button, DataTable, Footer, Header, Input, Label, ProgressBar, Static
from textual.worker import WorkerState

from planecal_core.analysis import subset_analysis

from .. import plotting
from ..css import stylesheet
from ..errors import error_text
from ..fields import FieldError, read_number
from ..widgets import PlotView


class AnalysisScreen(Screen):
    """Subset sizes and repeats, Run, then the spread table and plot."""

    DEFAULT_CSS = stylesheet(__file__)
    BINDINGS = [Binding("ctrl+r", "run", "Run analysis")]

    def compose(self):
        yield Header()
        with Horizontal(id="controls"):
            yield Label("Subset sizes", classes="label")
            yield Input("30,50,100", id="sizes", compact=True)
            yield Label("Repeats", classes="label")
            yield Input("10", id="repeats", compact=True)
            yield Button("Run", id="run", variant="primary", compact=True)
        yield ProgressBar(total=1, show_eta=False, id="bar")
        yield Static("", id="message")
        yield DataTable(id="spread", cursor_type="row", zebra_stripes=True)
        yield PlotView("Spread of the joint offsets [mrad] against subset size", id="plot-spread",
                       placeholder="run the analysis (ctrl+r) after an optimization (F4)")
        yield Footer(compact=True)

    def on_screen_resume(self):
        result = self.app.session.result
        text = ("No optimization yet: run one on the optimization screen (F4)." if result is None else
                f"Samples: {result.samples.path}, {result.samples_used} in use. Run the analysis with ctrl+r.")
        self._say(text)

    def on_button_pressed(self, event):
        self.action_run()

    def on_input_submitted(self, event):
        self.action_run()

    def action_run(self):
        result = self.app.session.result
        if result is None:
            self._say("No optimization yet: run one on the optimization screen (F4).", error=True)
            return
        try:
            sizes = _sizes(self.query_one("#sizes", Input).value)
            repeats = read_number(self.query_one("#repeats", Input), "Repeats", "a whole number >= 2", int,
                                  lambda v: v >= 2)
        except FieldError as exc:
            self._say(str(exc), error=True)
            return
        self.query_one("#run", Button).disabled = True
        self._say(f"Calibrating {len(sizes) * repeats} subsets ...")
        self._analyse(result, sizes, repeats)

    @work(thread=True, exclusive=True, group="analysis", exit_on_error=False)
    def _analyse(self, result, sizes, repeats):
        bar = self.query_one("#bar", ProgressBar)

        def progress(done, total):
            self.app.call_from_thread(bar.update, total=total, progress=done)

        return subset_analysis(result.profile, result.samples, sizes=sizes, repeats=repeats, result=result,
                               rng=np.random.default_rng(0), progress=progress)

    def on_worker_state_changed(self, event):
        if event.worker.group != "analysis" or event.state not in (WorkerState.SUCCESS, WorkerState.ERROR):
            return
        self.query_one("#run", Button).disabled = False
        if event.state == WorkerState.ERROR:
            self._say(error_text(event.worker.error), error=True)
            return
        self._show(event.worker.result)

    def _show(self, analysis):
        self.app.session.analysis = analysis
        sizes, std, predicted = analysis.joint_spread_by_size()
        table = self.query_one("#spread", DataTable)
        table.clear(columns=True)
        table.add_columns("size", "fits", *(f"q{j} std mrad" for j in analysis.joints),
                          *(f"q{j} predicted" for j in analysis.joints))
        for row, s, p in zip(analysis.rows, std, predicted):
            table.add_row(str(row.size), f"{row.fits}/{row.repeats}",
                          *(Text(f"{v * 1e3:.4f}", justify="right") for v in np.concatenate([s, p])))
        if len(sizes):
            self.query_one("#plot-spread", PlotView).show(plotting.Lines(
                sizes, std.T * 1e3, [f"q{j}" for j in analysis.joints], "subset size", log_y=True))
        warnings = "; ".join(analysis.warnings)
        self._say(f"{len(analysis.rows)} sizes analysed. {warnings}".strip(), error=not analysis.rows)

    def _say(self, message, error=False):
        self.query_one("#message", Static).update(Text(message, style="bold red" if error else ""))


def _sizes(text):
    try:
        sizes = [int(t) for t in text.replace(" ", "").split(",") if t]
    except ValueError:
        sizes = []
    if not sizes or any(s < 2 for s in sizes):
        raise FieldError(f"Subset sizes: expected sizes such as 30,50,100, got {text!r}")
    return sizes
