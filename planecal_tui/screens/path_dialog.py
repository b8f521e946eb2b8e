"""`PathDialog`: ask for a file to open or to write, keyboard first."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any, ClassVar

from rich.text import Text
from textual.app import ComposeResult
from textual.binding import Binding, BindingType
from textual.containers import Horizontal, Vertical
from textual.screen import ModalScreen
from textual.widgets import Button, DirectoryTree, Input, Label, OptionList, Static
from textual.widgets.option_list import Option

from ..css import stylesheet


class _FileTree(DirectoryTree):
    """A directory tree that lists folders and files with the given suffixes."""

    def __init__(self, root: Path, suffixes: Sequence[str], **kwargs: Any) -> None:
        super().__init__(root, **kwargs)
        self.suffixes = tuple(suffixes)

    def filter_paths(self, paths: Iterable[Path]) -> Iterable[Path]:
        return [p for p in paths if not p.name.startswith(".") and (p.is_dir() or p.suffix.lower() in self.suffixes)]


class PathDialog(ModalScreen[Path | None]):
    """Returns the chosen `Path`, or None when cancelled (Escape).

    Parameters
    ----------
    title : str
    default : Path or None
        Put in the path field.
    suggestions : list of (label, Path)
        Offered first (the file just sampled, for example).
    browse : Path or None
        Root of a file tree to pick from; None for no tree (saving).
    suffixes : tuple of str
        Files the tree lists.
    must_exist : bool
        Refuse a path that is not an existing file.
    new_folder : bool
        Take a file whose folder does not exist yet (the caller makes it);
        otherwise a missing folder is refused.
    """

    DEFAULT_CSS = stylesheet(__file__)
    BINDINGS: ClassVar[list[BindingType]] = [Binding("escape", "cancel", "Cancel")]

    def __init__(self, title: str, default: Path | None = None, suggestions: Iterable[tuple[str, Path]] = (),
                 browse: Path | None = None, suffixes: Sequence[str] = (".txt", ".csv"),
                 must_exist: bool = True, new_folder: bool = False) -> None:
        super().__init__()
        self.title_text = title
        self.default = default
        self.suggestions = list(suggestions)
        self.browse = browse
        self.suffixes = suffixes
        self.must_exist = must_exist
        self.new_folder = new_folder

    def compose(self) -> ComposeResult:
        with Vertical(id="dialog", classes="-browse" if self.browse is not None else ""):
            yield Label(self.title_text, id="dialog-title")
            yield Input(str(self.default or ""), placeholder="path of the file", id="path")
            yield Static("", id="problem")
            if self.suggestions:
                yield OptionList(*(Option(Text(f"{label}: {path}"), id=str(path)) for label, path in self.suggestions),
                                 id="suggestions")
            if self.browse is not None:
                yield _FileTree(self.browse, self.suffixes, id="tree")
            with Horizontal(id="buttons"):
                yield Button("OK", variant="primary", id="ok", compact=True)
                yield Button("Cancel", id="cancel", compact=True)

    def on_mount(self) -> None:
        self.query_one("#path", Input).focus()

    def on_option_list_option_selected(self, event: OptionList.OptionSelected) -> None:
        self._choose(Path(str(event.option.id)))

    def on_directory_tree_file_selected(self, event: DirectoryTree.FileSelected) -> None:
        self._choose(event.path)

    def on_input_submitted(self, event: Input.Submitted) -> None:
        self._choose(Path(event.value.strip()))

    def on_button_pressed(self, event: Button.Pressed) -> None:
        if event.button.id == "ok":
            self._choose(Path(self.query_one("#path", Input).value.strip()))
        else:
            self.dismiss(None)

    def action_cancel(self) -> None:
        self.dismiss(None)

    def _choose(self, path: Path) -> None:
        self.query_one("#path", Input).value = str(path)
        problem = self._problem(path)
        self.query_one("#problem", Static).update(Text(problem))
        if not problem:
            self.dismiss(path)

    def _problem(self, path: Path) -> str:
        if not str(path) or str(path) == ".":
            return "Enter a file name."
        if self.must_exist and not path.is_file():
            return f"{path}: no such file"
        if not self.must_exist and not self.new_folder and not path.parent.is_dir():
            return f"{path.parent}: no such folder"
        return ""
