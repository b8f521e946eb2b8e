"""`CellSettings`: where the cell is (RT host and ports, laser port and baud)."""

from __future__ import annotations

from rich.text import Text
from textual.app import ComposeResult
from textual.containers import Horizontal, Vertical
from textual.message import Message
from textual.widgets import Button, Checkbox, Input, Label, Static

from planecal_core import PlanecalError
from planecal_core.hal import CellSpec, ConnectionSettings, SerialSpec, UdpSpec
from planecal_core.sim.backend import SimSpec
from planecal_core.workflows import options

from ..base import session_app
from ..css import stylesheet
from ..fields import FieldError, read_field
from ..session import CellChoice
from .toggles import Check

FIELDS = (
    ("seed", "Seed"),
    ("rt_host", "RT host"),
    ("rt_port", "RT port"),
    ("local_port", "Local port"),
    ("laser_port", "Laser port"),
    ("laser_baud", "Baud"),
)


class CellSettings(Vertical):
    """The settings of seed 7.3.1: the cell's addresses and a laser read test."""

    DEFAULT_CSS = stylesheet(__file__)

    class Connect(Message):
        """The operator asks to (re)connect to `choice`."""

        def __init__(self, choice: CellChoice) -> None:
            super().__init__()
            self.choice = choice

    class LaserTest(Message):
        """The operator asks for one laser reading."""

    def compose(self) -> ComposeResult:
        yield Check("Simulated cell", value=True, id="simulated", compact=True)
        for key, label in FIELDS:
            with Horizontal(classes="row"):
                yield Label(label, classes="label")
                yield Input(id=key, compact=True)
        with Horizontal(classes="row buttons"):
            yield Button("Connect", id="connect", compact=True)
            yield Button("Laser read test", id="laser-test", compact=True)
        yield Static("", id="settings-result")

    def fill(self, choice: CellChoice, connection: ConnectionSettings) -> None:
        """Show `choice`, the profile's ``[connection]`` filling what it leaves open.

        Parameters
        ----------
        choice : CellChoice
        connection : ConnectionSettings
            The profile's ``[connection]`` section.
        """
        values = {k: str(getattr(connection, k)) for k in ("rt_host", "rt_port", "local_port", "laser_port",
                                                             "laser_baud")}
        values["seed"] = "" if choice.seed is None else str(choice.seed)
        robot, laser = choice.spec.robot, choice.spec.laser
        if isinstance(robot, UdpSpec):
            values.update(rt_host=robot.host, rt_port=str(robot.port), local_port=str(robot.local_port))
        if laser is not None:
            values.update(laser_port=laser.device, laser_baud=str(laser.baud))
        for key, value in values.items():
            self.query_one(f"#{key}", Input).value = value
        self.query_one("#simulated", Checkbox).value = choice.simulated
        self._enable()

    def choice(self, period: float) -> CellChoice:
        """The `CellChoice` the fields describe.

        Raises
        ------
        FieldError
        """
        def field(key: str) -> Input:
            return self.query_one(f"#{key}", Input)

        if self.query_one("#simulated", Checkbox).value:
            seed = None
            if field("seed").value.strip():
                seed = read_field(field("seed"), "Seed", options.seed)
            return CellChoice(CellSpec(SimSpec(seed)), period=period)
        host = field("rt_host").value.strip()
        laser = field("laser_port").value.strip()
        if not host:
            raise FieldError("RT host: expected the RT system's address, got nothing")
        if not laser:
            raise FieldError("Laser port: expected a serial device such as /dev/ttyUSB0, got nothing")
        rt_port = read_field(field("rt_port"), "RT port", options.rt_port)
        local_port = read_field(field("local_port"), "Local port", options.local_port)
        baud = read_field(field("laser_baud"), "Baud", options.baud)
        try:
            # A pyserial URL (socket://, rfc2217://) carries its own options.
            return CellChoice(CellSpec(UdpSpec(host, rt_port, local_port), SerialSpec.parse(laser, baud)))
        except PlanecalError as exc:
            raise FieldError(str(exc)) from None

    def say(self, text: str) -> None:
        """Show `text` under the buttons (the laser read test's reading, a field's error)."""
        self.query_one("#settings-result", Static).update(Text(text))

    def _enable(self) -> None:
        simulated = self.query_one("#simulated", Checkbox).value
        for key, _ in FIELDS:
            self.query_one(f"#{key}", Input).disabled = simulated != (key == "seed")

    def on_checkbox_changed(self, event: Checkbox.Changed) -> None:
        event.stop()
        self._enable()

    def on_button_pressed(self, event: Button.Pressed) -> None:
        event.stop()
        if event.button.id == "laser-test":
            self.post_message(self.LaserTest())
            return
        try:
            self.post_message(self.Connect(self.choice(session_app(self).session.cell.period)))
        except FieldError as exc:
            self.say(str(exc))
