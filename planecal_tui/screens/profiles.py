"""The profile picker: the packaged profiles, those of ``profiles/`` and of the user's folder."""

from __future__ import annotations

from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from rich.text import Text
from textual.app import ComposeResult
from textual.binding import Binding, BindingType
from textual.containers import Horizontal, Vertical
from textual.widgets import DataTable, Footer, Header, Static

from ..base import SessionScreen
from ..css import stylesheet
from ..session import ProfileEntry, find_profiles, shown


class ProfileScreen(SessionScreen):
    """Lists every profile found, shows the highlighted one, and uses it on Enter."""

    DEFAULT_CSS = stylesheet(__file__)
    BINDINGS: ClassVar[list[BindingType]] = [Binding("ctrl+l", "rescan", "Rescan folders")]

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.entries: list[ProfileEntry] = []

    def compose(self) -> ComposeResult:
        yield Header()
        with Horizontal():
            with Vertical(id="left"):
                yield Static("", id="cell")
                yield DataTable(id="profiles", cursor_type="row", zebra_stripes=True)
                yield Static("", id="folders")
            yield Static("", id="details")
        yield Footer(compact=True, show_command_palette=False)

    def on_mount(self) -> None:
        table: DataTable[str | Text] = self.query_one("#profiles", DataTable)
        table.add_columns("", "file", "robot")
        self.action_rescan()
        table.focus()

    def on_screen_resume(self) -> None:
        self._show_cell()

    def action_rescan(self) -> None:
        """List the folders' profiles again."""
        session = self.session
        self.entries = find_profiles(session.profile_dirs)
        table: DataTable[str | Text] = self.query_one("#profiles", DataTable)
        table.clear()
        for i, entry in enumerate(self.entries):
            style = "" if entry.profile is not None else "red"
            table.add_row(self._marker(entry), entry.path.name, Text(entry.title, style=style), key=str(i))
        folders = Text("Folders: ", style="bold")
        for folder in session.profile_dirs:
            folders.append(shown(folder) + ("" if folder.is_dir() else " (not there yet)") + "  ", style="dim")
        self.query_one("#folders", Static).update(folders)
        if not self.entries:
            self.query_one("#details", Static).update("No profiles found in the folders listed.")
        self._show_cell()

    def _marker(self, entry: ProfileEntry) -> str:
        current = self.session.profile
        path = None if current is None else current.path
        # One file may be named relative or absolute (./profiles is the packaged folder in a checkout).
        return "*" if path is not None and entry.path.resolve() == Path(path).resolve() else ""

    def _show_cell(self) -> None:
        text = Text("Cell: ", style="bold")
        text.append(self.session.cell.describe())
        text.append("\nEnter: use the highlighted profile", style="dim")
        self.query_one("#cell", Static).update(text)

    def on_data_table_row_highlighted(self, event: DataTable.RowHighlighted) -> None:
        if event.row_key.value is None:
            return
        self.query_one("#details", Static).update(_details(self.entries[int(event.row_key.value)]))

    def on_data_table_row_selected(self, event: DataTable.RowSelected) -> None:
        if event.row_key.value is None:
            return
        entry = self.entries[int(event.row_key.value)]
        if self.session.moving:
            self.notify("Stop the motion first (F3, then Esc).", title="The robot is moving", severity="error")
            return
        if entry.profile is None:
            self.notify(entry.error, title="Profile not usable", severity="error", markup=False)
            return
        self.session_app.use_profile(entry.profile)
        table: DataTable[str | Text] = self.query_one("#profiles", DataTable)
        for i, other in enumerate(self.entries):
            table.update_cell(str(i), table.ordered_columns[0].key, self._marker(other))
        self.notify(f"{entry.profile.name} from {entry.path}", title="Profile in use", markup=False)


def _details(entry: ProfileEntry) -> Text:
    """A few lines about one profile: robot, plates, sensor, calibrated joints."""
    text = Text()
    text.append(f"{shown(entry.path)}\n", style="bold")
    if entry.profile is None:
        text.append(entry.error, style="red")
        return text
    p = entry.profile
    text.append(f"robot      {p.name}\n")
    text.append(f"calibrates joints {', '.join(map(str, p.joints))}\n")
    text.append(f"sensor     origin {np.round(p.sensor_origin * 1e3, 1).tolist()} mm, "
                f"range {p.sensor_range[0] * 1e3:g}-{p.sensor_range[1] * 1e3:g} mm\n")
    text.append(f"plates     {len(p.planes)}\n")
    for k, plane in enumerate(p.planes, start=1):
        size = "" if plane.size is None else f", {plane.size[0] * 1e3:g} x {plane.size[1] * 1e3:g} mm"
        text.append(f"  {k}. {plane.name or 'plate'}: normal {np.round(plane.normal, 3).tolist()}{size}\n")
    text.append(f"zero refs  {[int(z) for z in p.zero]}")
    return text
