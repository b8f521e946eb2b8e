"""Widgets keep their styles in a ``.tcss`` file next to their module."""

from pathlib import Path


def stylesheet(module_file):
    """The text of the ``.tcss`` file that sits beside `module_file`."""
    return Path(module_file).with_suffix(".tcss").read_text(encoding="utf-8")
