"""`PlanecalApp` and `make_app`, the one way the CLI and the tests build it."""

from __future__ import annotations

import asyncio
import signal
from collections.abc import Iterable
from pathlib import Path
from typing import ClassVar

from textual.app import SystemCommand
from textual.binding import Binding, BindingType
from textual.screen import Screen

from planecal_core import Profile
from planecal_core.workflows import open_profile

from .base import SessionApp
from .screens import AnalysisScreen, OptimizationScreen, ProfileScreen, SamplingScreen
from .session import CellChoice, Session

#: Screens and the function keys that switch to them (no text input uses these).
SCREENS = (
    ("profiles", "f2", "Profiles", "pick the robot and cell profile"),
    ("sampling", "f3", "Sampling", "move the robot and take samples"),
    ("optimization", "f4", "Optimize", "calibrate from a sample file"),
    ("analysis", "f5", "Analysis", "spread of the offsets against the number of samples"),
)


class PlanecalApp(SessionApp):
    """The operator's application: one screen per step of the calibration.

    Parameters
    ----------
    session : Session
    start : str
        The first screen's mode (``"profiles"``, ``"sampling"``, ...).
    """

    TITLE = "planecal"
    CSS_PATH = "app.tcss"
    MODES = {"profiles": ProfileScreen, "sampling": SamplingScreen, "optimization": OptimizationScreen,
             "analysis": AnalysisScreen}
    BINDINGS: ClassVar[list[BindingType]] = [Binding(key, f"switch_mode('{mode}')", label)
                                             for mode, key, label, _ in SCREENS]

    def __init__(self, session: Session, start: str = "profiles") -> None:
        super().__init__(session)
        self.start = start

    def on_mount(self) -> None:
        self.update_subtitle()
        self.switch_mode(self.start)
        hangup = getattr(signal, "SIGHUP", None)
        if hangup is not None:
            asyncio.get_running_loop().add_signal_handler(hangup, self.hang_up)

    def on_unmount(self) -> None:
        hangup = getattr(signal, "SIGHUP", None)
        if hangup is not None:
            asyncio.get_running_loop().remove_signal_handler(hangup)
        self.session.close()

    def hang_up(self) -> None:
        """The terminal went away (a dropped SSH session): stop the robot, then quit."""
        self.session.stop()
        self.exit(return_code=129)

    def get_system_commands(self, screen: Screen[object]) -> Iterable[SystemCommand]:
        """Textual's commands, then one per screen."""
        yield from super().get_system_commands(screen)
        for mode, key, label, help_text in SCREENS:
            yield SystemCommand(f"{label} screen ({key.upper()})", help_text, lambda m=mode: self.switch_mode(m))


def make_app(profile: Profile | str | Path | None = None, cell: CellChoice | None = None,
             profile_dirs: Iterable[str | Path] | None = None, save_dir: str | Path | None = None,
             sample_dir: str | Path | None = None, samples: str | Path | None = None,
             start: str | None = None) -> PlanecalApp:
    """Build the app.

    Parameters
    ----------
    profile : Profile or str or Path, optional
        The profile in use at start, or its file or name (``nachi_mc70``);
        without one the profile picker opens.
    cell : CellChoice, optional
        The cell to connect to (default: the simulated cell).
    profile_dirs : list of Path, optional
        Folders the picker lists (default: the packaged profiles, ``profiles/`` and the user's).
    save_dir, sample_dir : Path, optional
        Default folders for calibrated profiles and sample files.
    samples : Path, optional
        A sample file offered first on the optimization screen.
    start : str, optional
        The first screen (``"profiles"``, ``"optimization"``, ...).

    Returns
    -------
    PlanecalApp
    """
    session = Session()
    if cell is not None:
        session.cell = cell
    if profile_dirs is not None:
        session.profile_dirs = [Path(d) for d in profile_dirs]
    if save_dir is not None:
        session.save_dir = Path(save_dir)
    if sample_dir is not None:
        session.sample_dir = Path(sample_dir)
    if samples is not None:
        session.last_samples = Path(samples)
    if isinstance(profile, (str, Path)):
        profile = open_profile(profile)
    if profile is not None:
        session.use_profile(profile)
    if start is None:
        start = "sampling" if profile is not None else "profiles"
    return PlanecalApp(session, start)
