"""`PlanecalApp` and `make_app`, the one way the CLI and the tests build it."""

from __future__ import annotations

import asyncio
import signal
from collections.abc import Iterable
from pathlib import Path
from typing import ClassVar

from textual import events
from textual.app import SystemCommand
from textual.binding import Binding, BindingType
from textual.screen import Screen

from planecal_core import Profile
from planecal_core.workflows import open_profile

from .base import SessionApp
from .screens import (
    AnalysisScreen,
    ConfirmDialog,
    HelpDialog,
    OptimizationScreen,
    PlotDialog,
    ProfileScreen,
    SamplingScreen,
)
from .session import CellChoice, Session
from .widgets import PlotView

#: Screens and the function keys that switch to them (no text input uses these).
SCREENS = (
    ("profiles", "f2", "Profiles", "pick the robot and cell profile"),
    ("sampling", "f3", "Sampling", "move the robot and take samples"),
    ("optimization", "f4", "Optimize", "calibrate from a sample file"),
    ("analysis", "f5", "Analysis", "spread of the offsets against the number of samples"),
)

#: The palette's actions: title, the screen that does it, its action, what it does.
ACTIONS = (
    ("Generate path", "sampling", "generate", "plan the poses of a sampling run (ctrl+g)"),
    ("Move", "sampling", "move", "run the generated path (ctrl+r)"),
    ("Resume sample file", "sampling", "resume", "continue a stopped sample file (ctrl+o)"),
    ("Open sample file", "optimization", "open", "pick the sample file to calibrate (ctrl+o)"),
    ("Run calibration", "optimization", "run", "fit the model to the sample file (ctrl+r)"),
    ("Save calibrated profile", "optimization", "save", "write the calibrated profile (ctrl+s)"),
    ("Write report", "optimization", "report", "the calibration report with its analyses (ctrl+b)"),
    ("Run analysis", "analysis", "run", "spread of the offsets against the number of samples (ctrl+r)"),
)

#: The keys that act on every screen, as the help lists them.
APP_KEYS = (
    ("Esc, space, ctrl+c", "stop the robot, on every screen, while it moves"),
    ("F1", "this help"),
    *((key.upper(), f"{label}: {what}") for _, key, label, what in SCREENS),
    ("ctrl+p", "the command palette: screens and actions"),
    ("ctrl+q", "quit (asks first while the robot moves)"),
)

#: The keys that stop the robot while it moves, whatever the screen and the focus.
STOP_KEYS = frozenset({"escape", "space", "ctrl+c"})
#: How often the header's MOVING line is brought up to date, s.
STATUS_PERIOD = 0.25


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
    BINDINGS: ClassVar[list[BindingType]] = [
        *(Binding(key, f"switch_mode('{mode}')", label) for mode, key, label, _ in SCREENS),
        Binding("f1", "help", "Help"),
        # Textual's Keys panel has no key of its own to close it.
        Binding("escape", "hide_help_panel", "Close keys", show=False),
    ]

    def __init__(self, session: Session, start: str = "profiles") -> None:
        super().__init__(session)
        self.start = start

    def on_mount(self) -> None:
        self.update_subtitle()
        self.switch_mode(self.start)
        self.set_interval(STATUS_PERIOD, self.update_subtitle)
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

    def motion_status(self) -> str:
        """``MOVING 7/45`` (poses) while the robot moves, else empty: the header shows it on every screen."""
        run = self.session.run
        if run is None or not self.session.moving:
            return ""
        snap = run.snapshot()
        return f"MOVING {snap.done}/{snap.total}"

    def subtitle(self) -> str:
        """The header's second line: MOVING with the progress first, then the profile and the cell."""
        status = self.motion_status()
        return f"{status} · {super().subtitle()}" if status else super().subtitle()

    async def on_event(self, event: events.Event) -> None:
        # Not bindings: Textual hands a printable key such as space to a focused
        # text field even past a priority binding, and a stop must not depend
        # on where the focus is.
        if isinstance(event, events.Key) and not event.is_forwarded and event.key in STOP_KEYS \
                and self.session.moving:
            event.stop()
            event.prevent_default()
            self.action_stop()
            return
        await super().on_event(event)

    def check_action(self, action: str, parameters: tuple[object, ...]) -> bool | None:
        if action == "switch_mode":
            # The footer has no room at 80 columns for the key of the screen already shown.
            return parameters != (self.current_mode,)
        if action == "hide_help_panel":
            return bool(self.screen.query("HelpPanel"))
        return True

    def action_stop(self) -> None:
        """Stop the robot at once, whichever screen is shown."""
        self.session.stop()
        self.update_subtitle()
        self.notify("Stop: motion frozen.", severity="warning")

    def action_help(self) -> None:
        """The keys of this screen and of the app."""
        # A footer label kept short for 80 columns says the rest in its tooltip.
        screen_keys = [(b.binding.key_display or b.binding.key,
                        f"{b.binding.description}: {b.binding.tooltip}" if b.binding.tooltip else b.binding.description)
                       for b in self.screen.active_bindings.values()
                       if b.node is self.screen and b.binding.show and b.binding.description]
        title = next((label for mode, _, label, _ in SCREENS if mode == self.current_mode), "planecal")
        self.push_screen(HelpDialog(title, [*screen_keys, *APP_KEYS]))

    def on_plot_view_enlarge(self, message: PlotView.Enlarge) -> None:
        """A plot on the whole screen."""
        self.push_screen(PlotDialog(message.title, message.figure))

    async def action_quit(self) -> None:
        """Quit; while the robot moves, ask first, and stop it before quitting."""
        if not self.session.moving:
            self.exit()
            return

        def answered(yes: bool | None) -> None:
            if yes:
                self.session.stop()
                self.exit()

        self.push_screen(ConfirmDialog("The robot is moving. Stop it and quit planecal?", yes="Stop and quit",
                                       no="Keep moving"), answered)

    async def run_on(self, mode: str, action: str) -> None:
        """Show the screen of `mode`, then do its `action` there (the palette's actions)."""
        await self.switch_mode(mode)
        await self.screen.run_action(action)

    def get_system_commands(self, screen: Screen[object]) -> Iterable[SystemCommand]:
        """Textual's commands, one per screen, then the screens' actions and Stop."""
        yield from super().get_system_commands(screen)
        for mode, key, label, help_text in SCREENS:
            yield SystemCommand(f"{label} screen ({key.upper()})", help_text, lambda m=mode: self.switch_mode(m))
        for title, mode, action, help_text in ACTIONS:
            yield SystemCommand(title, help_text, lambda m=mode, a=action: self.run_on(m, a))
        yield SystemCommand("Stop", "stop the robot at once (Esc)", self.action_stop)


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
