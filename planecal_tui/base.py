"""The app and the screens of one shared `Session`, typed: what every screen reaches through ``self.app``."""

from __future__ import annotations

from textual.app import App
from textual.message_pump import MessagePump
from textual.screen import Screen
from textual.widgets import TabbedContent, TabPane

from planecal_core import Profile

from .session import Session


class SessionApp(App[None]):
    """An app whose screens share one `Session`.

    Parameters
    ----------
    session : Session
    """

    def __init__(self, session: Session) -> None:
        super().__init__()
        self.session = session

    def use_profile(self, profile: Profile) -> None:
        """Make `profile` the one every screen works with."""
        self.session.use_profile(profile)
        self.update_subtitle()

    def update_subtitle(self) -> None:
        """Show `subtitle` in the header."""
        self.sub_title = self.subtitle()

    def subtitle(self) -> str:
        """The header's second line: the profile in use and the cell."""
        profile = self.session.profile
        name = profile.name if profile is not None else "no profile"
        return f"{name} · {self.session.cell.describe()}"


def session_app(node: MessagePump) -> SessionApp:
    """The `SessionApp` that `node` runs in.

    Raises
    ------
    TypeError
        `node` runs in another app.
    """
    app = node.app
    if not isinstance(app, SessionApp):
        raise TypeError(f"{type(node).__name__} runs in {type(app).__name__}, not a SessionApp")
    return app


class SessionScreen(Screen[None]):
    """A screen of a `SessionApp`; one with a ``#tabs`` `TabbedContent` cycles it with `action_next_tab`."""

    def action_next_tab(self) -> None:
        """Show the next tab of ``#tabs``."""
        tabs = self.query_one("#tabs", TabbedContent)
        panes = [pane.id for pane in tabs.query(TabPane)]
        # A widget keeping the focus in the pane being hidden would hand it to
        # its neighbour there, and that pulls its tab back into view.
        self.set_focus(None)
        tabs.active = str(panes[(panes.index(tabs.active) + 1) % len(panes)])

    @property
    def session_app(self) -> SessionApp:
        return session_app(self)

    @property
    def session(self) -> Session:
        """The state the screens share."""
        return session_app(self).session
