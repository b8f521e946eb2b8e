"""`PlateCounts`: a sampling run's samples and bad reads on each plate."""

from __future__ import annotations

from collections.abc import Sequence

from rich.text import Text
from textual.widgets import Static

from planecal_core.workflows import PLATE_LOSS_WARNING, PlateTally

from ..css import stylesheet


class PlateCounts(Static):
    """One line per plate the run visits; a plate that loses too many poses to bad reads is marked ``!``."""

    DEFAULT_CSS = stylesheet(__file__)

    def show(self, tallies: Sequence[PlateTally]) -> None:
        """Show `planecal_core.workflows.plate_tallies` (empty: nothing)."""
        text = Text()
        for tally in tallies:
            line = (f"plate {tally.plate} {tally.samples:>4} samples {tally.bad_reads:>4} bad"
                    f" / {tally.planned}{' !' if tally.lossy else ''}")
            text.append(line + "\n", style="bold red" if tally.lossy else "")
        if any(t.lossy for t in tallies):
            text.append(f"! more than {PLATE_LOSS_WARNING:.0%} of the plate's poses bad", style="bold red")
        text.rstrip()
        self.update(text)
