"""`RowTable`: a read-only table of whole rows, the base of the result tables."""

from __future__ import annotations

from rich.text import Text
from textual.widgets import DataTable

from ..css import stylesheet


class RowTable(DataTable[str | Text]):
    """A `DataTable` with a row cursor, zebra stripes and the class's `COLUMNS`."""

    DEFAULT_CSS = stylesheet(__file__)
    COLUMNS: tuple[str, ...] = ()

    def on_mount(self) -> None:
        self.cursor_type = "row"
        self.zebra_stripes = True
        self.add_columns(*self.COLUMNS)
