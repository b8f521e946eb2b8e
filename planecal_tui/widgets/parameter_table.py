"""`ParameterTable`: every model parameter, initial and updated, with its std."""

from __future__ import annotations

from rich.text import Text

from planecal_core.calibration import CalibrationResult
from planecal_core.report_text import parameter_rows

from ..css import stylesheet
from .row_table import RowTable

#: Every number of the table in its parameter's display unit, to the same decimals,
#: so that a column reads down without switching to exponents.
DECIMALS = 6


def fixed(value: float, decimals: int = DECIMALS) -> str:
    """`value` to `decimals` places, without the ``-0.000000`` of a tiny negative."""
    text = f"{value:.{decimals}f}"
    return text.lstrip("-") if float(text) == 0 else text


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
            std_text = Text("not ident.", style="bold yellow") if std is None else Text(fixed(std), justify="right")
            self.add_row(
                name, unit, *(Text(fixed(v), justify="right") for v in (initial, value, corr)), std_text, key=name,
            )
