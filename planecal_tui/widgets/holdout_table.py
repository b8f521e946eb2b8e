"""`HoldoutTable`: the hold-out validation's model errors (seed 8.4)."""

from __future__ import annotations

from rich.text import Text

from planecal_core.analysis.validation import ErrorStats, HoldoutResult

from ..css import stylesheet
from .parameter_table import fixed
from .row_table import RowTable


class HoldoutTable(RowTable):
    """The held-out samples' model error with the initial and the updated parameters, and the fit's own."""

    DEFAULT_CSS = stylesheet(__file__)
    COLUMNS = ("samples", "parameters", "count", "rms mm", "max abs mm", "mean mm")

    def show(self, holdout: HoldoutResult | None) -> None:
        """Fill the table (None empties it)."""
        self.clear()
        if holdout is None:
            return
        h = holdout
        for key, samples, parameters, stats in (("before", "held out", "initial", h.before),
                                                ("after", "held out", "updated", h.after),
                                                ("fit", "fitted", "updated", h.fit)):
            self.add_row(samples, parameters, *self._cells(stats), key=key)

    @staticmethod
    def _cells(stats: ErrorStats) -> list[Text]:
        return [Text(str(stats.count), justify="right"),
                *(Text(fixed(v, 4), justify="right") for v in (stats.rms, stats.max_abs, stats.mean))]
