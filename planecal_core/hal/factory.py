"""Devices from configuration: one backend per robot scheme, as pyserial's URL handlers and pyvisa's backends.

A robot string names its backend by its scheme, what comes before its first
``:``::

    udp://HOST[:PORT][?local_port=P]     the RT system (built in)
    sim | sim:SEED                       the simulated cell (planecal_core.sim, a plug-in)

A backend for another scheme plugs in through the entry-point group
``planecal.devices``, named by its scheme, without this package knowing it::

    [project.entry-points."planecal.devices"]
    sim = "planecal_core.sim.backend:SimBackend"

The laser is a serial port (`SerialSpec`), or the robot backend's own laser
when it has one (the simulated cell's, ``sim``). A `CellSpec` holds both and
refuses a robot and a laser that do not go together.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib.metadata import entry_points
from typing import TYPE_CHECKING, Any, ClassVar, Protocol

from ..errors import InputError
from .drivers import Laser, Robot, ZsLaser
from .motion import MotionController
from .motion_process import ProcessMotionLoop
from .specs import LASER_FORMS, SerialSpec, UdpSpec

if TYPE_CHECKING:
    from ..profile import Profile

#: The entry-point group of device backends: name the scheme, value the backend class.
DEVICE_GROUP = "planecal.devices"
#: The scheme of the simulated cell (a backend of that group).
SIMULATED = "sim"


class RobotSpec(Protocol):
    """A parsed robot string: `UdpSpec`, or a plug-in backend's spec (the simulated cell's `SimSpec`)."""

    scheme: ClassVar[str]

    def url(self) -> str:
        """The string that parses back to this spec."""

    @property
    def name(self) -> str:
        """How messages name the robot."""


@dataclass(frozen=True)
class Devices:
    """What a backend opened for a cell; the motion loop is made, not started.

    Attributes
    ----------
    robot : Robot or None
        The robot driver when it lives in this process (None: in the motion loop's own process).
    laser : Laser
    motion : MotionController
    simulation : object or None
        The simulated cell behind the devices, when there is one (tests and demos inject faults through it).
    """

    robot: Robot | None
    laser: Laser
    motion: MotionController
    simulation: object = None


class DeviceBackend(Protocol):
    """Opens the devices of one robot scheme.

    Attributes
    ----------
    scheme : str
    forms : tuple of str
        The strings it reads, for the messages that refuse one.
    title : str
        What it opens, for messages ("the RT system", "the simulated cell").
    own_laser : bool
        It brings its own laser (the laser string is its scheme, or none);
        otherwise the laser is a serial port.
    """

    scheme: ClassVar[str]
    forms: ClassVar[tuple[str, ...]]
    title: ClassVar[str]
    own_laser: ClassVar[bool]

    def parse(self, text: str) -> RobotSpec:
        """The spec of a robot string of this scheme; `InputError` naming what is wrong."""

    def open(self, profile: Profile, spec: CellSpec, period: float, reply_timeout: float,
             **options: Any) -> Devices:
        """Open the devices `spec` names for `profile`; the motion loop at `period` s, not started."""


class RtBackend:
    """The real cell: the RT system over UDP, its loop in a process of its own, the ZS laser on a serial port."""

    scheme: ClassVar[str] = UdpSpec.scheme
    forms: ClassVar[tuple[str, ...]] = UdpSpec.forms
    title: ClassVar[str] = "the RT system"
    own_laser: ClassVar[bool] = False

    def parse(self, text: str) -> UdpSpec:
        return UdpSpec.parse(text)

    def open(self, profile: Profile, spec: CellSpec, period: float, reply_timeout: float,
             **options: Any) -> Devices:
        if not isinstance(spec.robot, UdpSpec) or spec.laser is None:
            raise TypeError(f"{self.title}: expected a UdpSpec and a SerialSpec, got {spec!r}")
        if options:
            raise TypeError(f"{self.title}: takes no options, got {', '.join(sorted(options))}")
        laser = ZsLaser.open(spec.laser)
        try:
            # The real RT system gets a process of its own: its deadlines must not
            # wait for the interpreter lock of the UI or a fit.
            motion = ProcessMotionLoop(spec.robot, period=period, reply_timeout=reply_timeout)
        except Exception:
            laser.close()
            raise
        return Devices(None, laser, motion)


BUILT_IN: dict[str, DeviceBackend] = {RtBackend.scheme: RtBackend()}
#: Installed backends loaded so far, by scheme.
_installed: dict[str, DeviceBackend] = {}


def device_backend(scheme: str) -> DeviceBackend | None:
    """The backend of `scheme`: built in, or installed in `DEVICE_GROUP`; None when there is none."""
    if scheme in BUILT_IN:
        return BUILT_IN[scheme]
    if scheme not in _installed:
        found = list(entry_points(group=DEVICE_GROUP, name=scheme))
        if not found:
            return None
        _installed[scheme] = found[0].load()()
    return _installed[scheme]


def device_backends() -> dict[str, DeviceBackend]:
    """Every backend there is, by scheme: the built-in ones, then the installed ones."""
    for point in entry_points(group=DEVICE_GROUP):
        if point.name not in BUILT_IN:
            device_backend(point.name)
    return {**BUILT_IN, **_installed}


def scheme_of(text: str) -> str:
    """The scheme of a device string: what comes before its first ``:`` (all of it when there is none)."""
    return text.strip().partition(":")[0]


def parse_robot_spec(text: str) -> RobotSpec:
    """The spec of a robot string, by its scheme's backend.

    Raises
    ------
    InputError
        No backend for the scheme (naming the strings there are), or the backend refuses the string.
    """
    backend = device_backend(scheme_of(text))
    if backend is None:
        forms = [f"'{form}'" for b in device_backends().values() for form in b.forms]
        raise InputError(f"robot {text.strip()!r}: expected {', '.join(forms[:-1])} or {forms[-1]}")
    return backend.parse(text)


class ConnectionSettings(Protocol):
    """Where the real cell is by default: the profile's ``[connection]`` section.

    Read-only (properties), so that a frozen record such as
    `planecal_core.profile.ConnectionSection` is one.
    """

    @property
    def rt_host(self) -> str: ...
    @property
    def rt_port(self) -> int: ...
    @property
    def local_port(self) -> int: ...
    @property
    def laser_port(self) -> str: ...
    @property
    def laser_baud(self) -> int: ...


@dataclass(frozen=True)
class CellSpec:
    """The robot and the laser of one cell.

    Attributes
    ----------
    robot : RobotSpec
    laser : SerialSpec or None
        The laser's port; None for the robot backend's own laser.

    Raises
    ------
    InputError
        A robot of no known backend, or a laser that does not go with it.
    """

    robot: RobotSpec
    laser: SerialSpec | None = None

    def __post_init__(self) -> None:
        backend = self.backend
        if backend.own_laser and self.laser is not None:
            raise InputError(f"robot {self.robot.url()!r} with laser {self.laser.url()!r}: {backend.title}'s "
                             "robot and laser come together")
        if not backend.own_laser and self.laser is None:
            raise InputError(f"laser: expected {LASER_FORMS}")

    @property
    def backend(self) -> DeviceBackend:
        """The backend that opens this cell."""
        backend = device_backend(self.robot.scheme)
        if backend is None:
            raise InputError(f"robot {self.robot.url()!r}: no device backend for {self.robot.scheme!r}")
        return backend

    @classmethod
    def parse(cls, robot: str, laser: str | None = None) -> CellSpec:
        """The cell of a robot string and a laser string (None, or a backend's scheme: its own laser).

        Raises
        ------
        InputError
        """
        robot_spec = parse_robot_spec(robot)
        if laser is None:
            return cls(robot_spec)
        backend = device_backend(scheme_of(laser))
        if backend is not None and backend.own_laser:
            if backend.scheme != robot_spec.scheme:
                raise InputError(f"robot {robot!r} with laser {laser!r}: {backend.title}'s robot and laser come "
                                 "together")
            return cls(robot_spec)
        return cls(robot_spec, SerialSpec.parse(laser))

    @classmethod
    def from_options(cls, connection: ConnectionSettings, rt: str | None = None, local_port: int | None = None,
                     laser: str | None = None, baud: int | None = None, sim_seed: int | None = None) -> CellSpec:
        """The cell of the command line's options: the simulated cell without `rt`, else the real one.

        Parameters
        ----------
        connection : ConnectionSettings
            What the options leave out: the profile's ``[connection]``
            (`planecal_core.profile.ConnectionSection`).
        rt : str, optional
            ``HOST[:PORT]`` of the RT system (``--rt``); None for the simulated cell.
        local_port : int, optional
            The PC's port for the RT system's answers (``--local-port``).
        laser : str, optional
            The laser's port or pyserial URL (``--laser``).
        baud : int, optional
            The laser's baud rate (``--baud``), for a port that names none.
        sim_seed : int, optional
            The simulated cell's seed (None: unseeded).

        Raises
        ------
        InputError
            Options of the real cell without `rt`, no laser for the real cell, or a string that does not parse.
        """
        if rt is None:
            given = [name for name, value in (("--laser", laser), ("--local-port", local_port), ("--baud", baud))
                     if value is not None]
            if given:
                raise InputError(f"{', '.join(given)}: only with --rt HOST[:PORT] (the simulated cell has its own "
                                 "laser)")
            return cls.parse(SIMULATED if sim_seed is None else f"{SIMULATED}:{sim_seed}")
        robot = UdpSpec.from_address(rt, connection.rt_port,
                                     connection.local_port if local_port is None else local_port)
        port = laser or connection.laser_port
        if not port:
            raise InputError("--laser: which serial port is the laser on? (or set connection.laser_port in the "
                             "profile)")
        return cls(robot, SerialSpec.parse(port, connection.laser_baud if baud is None else baud))


__all__ = ["BUILT_IN", "DEVICE_GROUP", "SIMULATED", "CellSpec", "ConnectionSettings",
           "DeviceBackend", "Devices", "RobotSpec", "RtBackend", "SerialSpec", "UdpSpec",
           "device_backend", "device_backends", "parse_robot_spec", "scheme_of"]
