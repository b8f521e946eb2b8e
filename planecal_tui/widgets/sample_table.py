"""`SampleTable`: the samples of the run, filling as they arrive."""

from __future__ import annotations

from rich.text import Text

from planecal_core.sampling import SampleRow

from ..css import stylesheet
from .row_table import RowTable


class SampleTable(RowTable):
    """One row per sample as written to the file; bad reads in red."""

    DEFAULT_CSS = stylesheet(__file__)
    # The reading and its plate first: at 80 columns the counts need scrolling, these must not.
    COLUMNS = ("#", "Dm mm", "plane", "q1", "q2", "q3", "q4", "q5", "q6")

    def add_sample(self, row: SampleRow) -> None:
        """Append a `planecal_core.sampling.SampleRow` and keep it in view."""
        distance = Text("bad read", style="bold red") if row.distance_mm is None else Text(
            f"{row.distance_mm:.5f}", justify="right")
        self.add_row(str(row.index), distance, str(row.plane), *(str(int(c)) for c in row.counts))
        self.move_cursor(row=self.row_count - 1)
