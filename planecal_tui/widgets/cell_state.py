"""`CellState`: connection state, laser reading and any fault, in two lines."""

from __future__ import annotations

from rich.text import Text
from textual.widgets import Static

from ..css import stylesheet

STYLES = {"connected": "bold green", "connecting": "bold yellow", "fault": "bold red", "closed": "bold red",
          "not connected": "bold red"}


class CellState(Static):
    """What the cell is doing, as the operator needs it at a glance."""

    DEFAULT_CSS = stylesheet(__file__)
    _shown: tuple[str, float | None, str | None, bool] | None = None

    def show(self, connection: str, laser_mm: float | None = None, fault: str | None = None,
             moving: bool = False) -> None:
        """Update the state.

        Parameters
        ----------
        connection : str
            ``"connected"``, ``"connecting"``, ``"fault"``, ``"closed"`` or ``"not connected"``.
        laser_mm : float or None
            The last laser reading (None: out of range or not read).
        fault : str or None
        moving : bool
        """
        key = (connection, laser_mm, fault, moving)
        if key == self._shown:
            return
        text = Text("Cell ", style="bold")
        text.append(connection, style=STYLES.get(connection, ""))
        if moving:
            text.append("  MOVING", style="bold reverse yellow")
        # Two spaces, not three: at 80 columns the reading keeps its unit.
        text.append("  laser ")
        text.append("-" if laser_mm is None else f"{laser_mm:.3f} mm")
        if fault:
            text.append(f"\n{fault}", style="red")
        # Only a fault appearing or going changes the height.
        self.update(text, layout=bool(fault) != bool(self._shown is not None and self._shown[2]))
        self._shown = key
