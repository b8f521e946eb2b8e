"""`Cell`: the robot, the laser and the motion loop of one cell, opened together."""

from __future__ import annotations

import threading
from dataclasses import dataclass
from enum import StrEnum
from types import TracebackType
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ..encoder import joints_from_counts
from ..errors import DeviceError
from .drivers import Laser, Robot
from .factory import CellSpec
from .faults import CellClosed
from .motion import CYCLE, REPLY_TIMEOUT, Motion

if TYPE_CHECKING:
    from ..profile import Profile


class ConnectionState(StrEnum):
    """How the cell's devices are."""

    CONNECTED = "connected"
    FAULT = "fault"
    CLOSED = "closed"


@dataclass(frozen=True)
class CellStatus:
    """What the operator sees of the cell at one moment.

    Attributes
    ----------
    reference, current : ndarray, shape (6,), int64, or None
        FD11 reference and current encoder counts (None before the first answer).
    delta : ndarray, shape (6,), int64
        The delta last sent.
    joints : ndarray, shape (6,) or None
        Joint angles of `current` under the profile's encoder model, rad.
    laser_mm : float or None
        The last laser reading, None when out of range or not read yet.
    connection : ConnectionState
    fault : str or None
    moving : bool
    """

    reference: NDArray[np.int64] | None
    current: NDArray[np.int64] | None
    delta: NDArray[np.int64]
    joints: NDArray[np.float64] | None
    laser_mm: float | None
    connection: ConnectionState
    fault: str | None
    moving: bool


class Cell:
    """An open cell. Use `open_cell`; `close` stops the motion and the devices.

    Attributes
    ----------
    profile : Profile
    robot : Robot or None
        The simulated robot, or None: the real RT system's driver lives in
        the motion loop's own process.
    laser : Laser
        The laser driver (real or simulated).
    motion : Motion
        Running from the moment the cell opens, sending the held delta.
    sim : object or None
        The simulated cell behind the devices, when there is one.
    """

    def __init__(self, profile: Profile, robot: Robot | None, laser: Laser, motion: Motion, sim: object = None) -> None:
        self.profile = profile
        self.robot = robot
        self.laser = laser
        self.motion = motion
        self.sim = sim
        self.laser_mm: float | None = None
        self.laser_fault: DeviceError | None = None
        self.closed = False
        self._lock = threading.Lock()

    @property
    def fault(self) -> DeviceError | None:
        """The first device fault or None."""
        return self.motion.fault or self.laser_fault

    def read_laser(self) -> float | None:
        """One laser reading (the settings' laser read test), mm or None.

        A laser that does not answer stops the motion and latches the fault.

        Raises
        ------
        DeviceError
        """
        if self.closed:
            raise CellClosed("cell closed")
        try:
            value = self.laser.read()
        except DeviceError as exc:
            self.motion.stop()
            self.laser_fault = self.laser_fault or exc
            raise
        self.laser_mm = value
        return value

    def status(self) -> CellStatus:
        """The current `CellStatus`."""
        st = self.motion.status
        joints = None
        if st is not None:
            p = self.profile
            joints = joints_from_counts(st.current, p.zero, p.gain, p.coupling)
        fault = self.fault
        if self.closed:
            connection = ConnectionState.CLOSED
        else:
            connection = ConnectionState.FAULT if fault else ConnectionState.CONNECTED
        return CellStatus(
            reference=None if st is None else st.reference,
            current=None if st is None else st.current,
            delta=self.motion.delta.copy(),
            joints=joints,
            laser_mm=self.laser_mm,
            connection=connection,
            fault=None if fault is None else str(fault),
            moving=self.motion.moving,
        )

    def close(self) -> None:
        """Stop the motion, then close both devices. Safe to call twice."""
        with self._lock:
            if self.closed:
                return
            self.closed = True
        self.motion.stop()
        # Let the held delta go out once more before the RT system stops hearing from us.
        self.motion.wait_cycles(1, 1.0)
        self.motion.close()
        if self.robot is not None:
            self.robot.close()
        self.laser.close()

    def __enter__(self) -> Cell:
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 traceback: TracebackType | None) -> None:
        self.close()


def open_cell(profile: Profile, robot: str | CellSpec = "sim", laser: str | None = None, period: float = CYCLE,
              reply_timeout: float = REPLY_TIMEOUT, **backend_options: Any) -> Cell:
    """Open a cell from configuration strings (or a `CellSpec`) and start its motion loop.

    Parameters
    ----------
    profile : Profile
    robot : str or CellSpec
        ``sim``, ``sim:SEED`` or ``udp://HOST:PORT?local_port=P`` (see
        `factory`); or the whole cell as a `CellSpec` (then no `laser`).
    laser : str, optional
        The simulated robot's own laser by default; for the RT system a
        serial device or ``serial:///dev/...?baud=B``.
    period : float
        The motion loop's cycle, s (10 ms; shorter only against a simulation).
    reply_timeout : float
        s of RT silence that stop the motion.
    **backend_options
        For the robot's backend: the simulated cell takes ``truth`` (its
        hidden truth) and `SimCell`'s keywords (servo lag, noise, start counts).

    Returns
    -------
    Cell

    Raises
    ------
    InputError
        A configuration that cannot be used.
    DeviceError
        A device that cannot be opened or does not answer.
    """
    if isinstance(robot, CellSpec):
        if laser is not None:
            raise TypeError("open_cell: a CellSpec already names the laser")
        spec = robot
    else:
        spec = CellSpec.parse(robot, laser)
    devices = spec.backend.open(profile, spec, period, reply_timeout, **backend_options)
    try:
        devices.motion.start(timeout=max(1.0, 10 * reply_timeout))
    except Exception:
        if devices.robot is not None:
            devices.robot.close()
        devices.laser.close()
        raise
    return Cell(profile, devices.robot, devices.laser, devices.motion, devices.simulation)
