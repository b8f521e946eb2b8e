"""`ParameterTable`: every model parameter, initial and updated, with its std."""

from __future__ import annotations

from rich.text import Text

from planecal_core.calibration import CalibrationResult
from planecal_core.report_text import parameter_rows

from ..css import stylesheet
from .row_table import RowTable


class ParameterTable(RowTable):
    """The results table of the optimization (seed 7.3.2, figure 53)."""

    DEFAULT_CSS = stylesheet(__file__)
    COLUMNS = ("parameter", "unit", "initial", "updated", "correction", "std")

    def show(self, result: CalibrationResult | None) -> None:
        """Fill the table from a `CalibrationResult` (None empties it)."""
        self.clear()
        if result is None:
            return
        for name, unit, initial, value, corr, std in parameter_rows(result):
            std_text = Text("not ident.", style="bold yellow") if std is None else Text(f"{std:.4g}", justify="right")
            self.add_row(
                name, unit, *(Text(f"{v:.6f}", justify="right") for v in (initial, value, corr)), std_text, key=name,
            )
