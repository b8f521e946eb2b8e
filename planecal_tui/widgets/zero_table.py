"""`ZeroTable`: the new zero-reference counts to enter into the controller."""

from __future__ import annotations

from rich.text import Text

from planecal_core.calibration import CalibrationResult
from planecal_core.report_text import zero_rows

from ..css import stylesheet
from .row_table import RowTable


class ZeroTable(RowTable):
    """Zero references per joint, decimal and hex (seed Table 4 and 5.3)."""

    DEFAULT_CSS = stylesheet(__file__)
    COLUMNS = ("joint", "old", "new", "rounded", "hex", "std")

    def show(self, result: CalibrationResult | None) -> None:
        """Fill the table from a `CalibrationResult` (None empties it)."""
        self.clear()
        if result is None:
            return
        for joint, old, new, rounded, hx, std in zero_rows(result):
            changed = rounded != round(old)
            self.add_row(
                f"q{joint}",
                Text(f"{old:.0f}", justify="right"),
                Text(f"{new:.3f}", justify="right"),
                Text(f"{rounded:d}", justify="right", style="bold" if changed else ""),
                Text(hx, justify="right", style="bold" if changed else ""),
                Text("-" if std is None else f"{std:.2f}", justify="right"),
                key=f"q{joint}",
            )
