"""`RunProgress`: how far a move or sampling run is, and its ETA."""

from __future__ import annotations

from textual.app import ComposeResult
from textual.containers import Vertical
from textual.widgets import Label, ProgressBar

from ..css import stylesheet


class RunProgress(Vertical):
    """A progress bar over the plan's targets and a line of counts and ETA."""

    DEFAULT_CSS = stylesheet(__file__)
    _shown: tuple[int, int, int, int, int, int, bool] | None = None

    def compose(self) -> ComposeResult:
        yield ProgressBar(total=1, show_eta=False, id="bar")
        yield Label("no run yet", id="progress-text")

    def show(self, done: int, total: int, eta_s: float, samples: int = 0, bad_reads: int = 0,
             reads_laser: bool = True) -> None:
        """Update from a run's snapshot (eta in s)."""
        minutes, seconds = divmod(int(round(eta_s)), 60)
        key = (done, total, minutes, seconds, samples, bad_reads, reads_laser)
        if key == self._shown:
            return
        self._shown = key
        self.query_one(ProgressBar).update(total=max(total, 1), progress=done)
        # The ETA first: the half screen of 80 columns cuts the end of the line.
        text = f"ETA {minutes}:{seconds:02d} · {done}/{total} poses"
        if reads_laser:
            text += f" · {samples} samples · {bad_reads} bad"
        self.query_one("#progress-text", Label).update(text)
