"""`HelpDialog`: the keys of the screen in use and of the whole app (F1)."""

from __future__ import annotations

from collections.abc import Iterable
from typing import ClassVar

from rich.table import Table
from textual.app import ComposeResult
from textual.binding import Binding, BindingType
from textual.containers import VerticalScroll
from textual.screen import ModalScreen
from textual.widgets import Static

from ..css import stylesheet


class HelpDialog(ModalScreen[None]):
    """The keys, as (key, what it does) rows; Escape, F1, ``q`` or Enter close it.

    Parameters
    ----------
    title : str
        Whose keys these are (the screen's name).
    keys : iterable of (str, str)
    """

    DEFAULT_CSS = stylesheet(__file__)
    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("escape", "close", "Close"),
        Binding("f1", "close", "Close", show=False),
        Binding("q", "close", "Close", show=False),
        Binding("enter", "close", "Close", show=False),
    ]

    def __init__(self, title: str, keys: Iterable[tuple[str, str]]) -> None:
        super().__init__()
        self.title_text = title
        self.keys = list(keys)

    def compose(self) -> ComposeResult:
        table = Table(show_header=False, box=None, padding=(0, 2, 0, 0))
        table.add_column(style="bold", no_wrap=True)
        table.add_column()
        for key, what in self.keys:
            table.add_row(key, what)
        with VerticalScroll(id="dialog"):
            yield Static(f"Keys: {self.title_text}", id="help-title")
            yield Static(table, id="keys")
            yield Static("Esc closes this help.", id="help-foot")

    def action_close(self) -> None:
        """Back to the screen."""
        self.dismiss(None)
