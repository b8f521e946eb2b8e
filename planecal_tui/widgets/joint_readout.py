"""`JointReadout`: live encoder counts and joint angles of the six joints."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from rich.table import Table
from textual.widgets import Static

from ..css import stylesheet


class JointReadout(Static):
    """Counts, the delta sent, and the joint angle in degrees, per joint."""

    DEFAULT_CSS = stylesheet(__file__)
    _shown: tuple[tuple[str, ...], ...] | None = None

    def on_mount(self) -> None:
        self.show(None, None, None)

    def show(self, current: NDArray[np.int64] | None, delta: NDArray[np.int64] | None,
             joints: NDArray[np.float64] | None) -> None:
        """Update the readout.

        Parameters
        ----------
        current : ndarray, shape (6,), int, or None
            Encoder counts.
        delta : ndarray, shape (6,), int, or None
            The delta being sent.
        joints : ndarray, shape (6,) or None
            Joint angles, rad.
        """
        degrees = None if joints is None else np.degrees(joints)
        rows = tuple(
            (f"q{j + 1}",
             "-" if current is None else f"{int(current[j])}",
             "-" if delta is None else f"{int(delta[j]):+d}",
             "-" if degrees is None else f"{degrees[j]:.3f}")
            for j in range(6)
        )
        if rows == self._shown:
            return
        table = Table(box=None, padding=(0, 1), header_style="bold", expand=False)
        # Fixed widths: the numbers change every poll, the table's size must not.
        for name, width in (("joint", 5), ("counts", 8), ("delta", 7), ("angle deg", 10)):
            table.add_column(name, justify="right", width=width)
        for row in rows:
            table.add_row(*row)
        # Seven lines of fixed width: redrawing at 10 Hz needs no new layout.
        self.update(table, layout=self._shown is None)
        self._shown = rows
