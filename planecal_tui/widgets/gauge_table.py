"""`GaugeTable`: the virtual gauge block measured with the nominal and the calibrated model (seed 9.3)."""

from __future__ import annotations

from collections.abc import Mapping

from rich.text import Text

from planecal_core.analysis.validation import GaugeMeasurement

from ..css import stylesheet
from .parameter_table import fixed
from .row_table import RowTable


class GaugeTable(RowTable):
    """Per model (``before``, ``after``): the block's measured and true length, the error, the faces' parallelism."""

    DEFAULT_CSS = stylesheet(__file__)
    COLUMNS = ("model", "measured mm", "true mm", "error mm", "parallel deg")

    def show(self, gauge: Mapping[str, GaugeMeasurement] | None) -> None:
        """Fill the table (None empties it)."""
        self.clear()
        for model, g in (gauge or {}).items():
            true = "-" if g.true_length is None else fixed(g.true_length * 1e3, 4)
            error = "-" if g.error is None else fixed(g.error * 1e3, 4)
            self.add_row(model, *(Text(t, justify="right") for t in (fixed(g.length * 1e3, 4), true, error,
                                                                       fixed(g.parallelism_deg, 4))), key=model)
