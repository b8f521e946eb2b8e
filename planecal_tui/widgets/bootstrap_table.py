"""`BootstrapTable`: the bootstrap intervals of the joint offsets (seed 9.3)."""

from __future__ import annotations

from rich.text import Text

from planecal_core.analysis.subsets import Bootstrap

from ..css import stylesheet
from .parameter_table import fixed
from .row_table import RowTable


class BootstrapTable(RowTable):
    """Per joint: the interval of its offset's correction, mrad, its spread, and the interval as zero counts."""

    DEFAULT_CSS = stylesheet(__file__)
    COLUMNS = ("joint", "low mrad", "high mrad", "std mrad", "zero counts")

    def show(self, bootstrap: Bootstrap | None, counts: bool = True) -> None:
        """Fill the table (None empties it); `counts` False leaves the zero counts out (a file of joint angles)."""
        self.clear()
        if bootstrap is None:
            return
        b = bootstrap
        for i, joint in enumerate(b.joints):
            zero = f"{b.low_counts[i]:.1f} .. {b.high_counts[i]:.1f}" if counts else "-"
            mrad = (Text(fixed(v * 1e3, 4), justify="right") for v in (b.low[i], b.high[i], b.std[i]))
            self.add_row(f"q{joint}", *mrad, Text(zero, justify="right"), key=f"q{joint}")
