"""`Cell`: the robot, the laser and the motion loop of one cell, opened together."""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np

from ..encoder import joints_from_counts
from ..errors import DeviceError, InputError
from .factory import SimSpec, open_laser, open_robot, parse_laser_spec, parse_robot_spec
from .motion_process import ProcessMotionLoop
from .faults import CellClosed
from .motion import CYCLE, REPLY_TIMEOUT, MotionLoop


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
    connection : str
        ``"connected"``, ``"fault"`` or ``"closed"``.
    fault : str or None
    moving : bool
    """

    reference: np.ndarray | None
    current: np.ndarray | None
    delta: np.ndarray
    joints: np.ndarray | None
    laser_mm: float | None
    connection: str
    fault: str | None
    moving: bool


class Cell:
    """An open cell. Use `open_cell`; `close` stops the motion and the devices.

    Attributes
    ----------
    profile : Profile
    robot
        The simulated robot, or None: the real RT system's driver lives in
        the motion loop's own process.
    laser
        The laser driver (real or simulated).
    motion : MotionLoop or ProcessMotionLoop
        Running from the moment the cell opens, sending the held delta.
    sim : SimCell or None
        The simulated cell, when there is one.
    """

    def __init__(self, profile, robot, laser, motion, sim=None):
        self.profile = profile
        self.robot = robot
        self.laser = laser
        self.motion = motion
        self.sim = sim
        self.laser_mm = None
        self.laser_fault = None
        self.closed = False
        self._lock = threading.Lock()

    @property
    def fault(self):
        """The first device fault (a DeviceError) or None."""
        return self.motion.fault or self.laser_fault

    def read_laser(self):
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

    def status(self):
        """The current `CellStatus`."""
        st = self.motion.status
        joints = None
        if st is not None:
            p = self.profile
            joints = joints_from_counts(st.current, p.zero, p.gain, p.coupling)
        fault = self.fault
        return CellStatus(
            reference=None if st is None else st.reference,
            current=None if st is None else st.current,
            delta=self.motion.delta.copy(),
            joints=joints,
            laser_mm=self.laser_mm,
            connection="closed" if self.closed else ("fault" if fault else "connected"),
            fault=None if fault is None else str(fault),
            moving=self.motion.moving,
        )

    def close(self):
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

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def open_cell(profile, robot="sim", laser=None, period=CYCLE, reply_timeout=REPLY_TIMEOUT, truth=None,
              sim_options=None):
    """Open a cell from configuration strings and start its motion loop.

    Parameters
    ----------
    profile : Profile
    robot : str
        ``sim``, ``sim:SEED`` or ``udp://HOST:PORT?local_port=P`` (see `factory`).
    laser : str, optional
        ``sim`` (the default with a simulated robot), a serial device or
        ``serial:///dev/...?baud=B``.
    period : float
        The motion loop's cycle, s (10 ms; shorter only against a simulation).
    reply_timeout : float
        s of RT silence that stop the motion.
    truth : CellTruth, optional
        For a simulated cell: its hidden truth (default drawn from the seed).
    sim_options : dict, optional
        More `SimCell` arguments (servo lag, noise, start counts).

    Returns
    -------
    Cell

    Raises
    ------
    InputError
        A configuration string that cannot be used.
    DeviceError
        A device that cannot be opened or does not answer.
    """
    from ..sim.cell import SimCell

    robot_spec = parse_robot_spec(robot)
    is_sim = isinstance(robot_spec, SimSpec)
    laser_spec = parse_laser_spec(laser if laser is not None else ("sim" if is_sim else ""))
    if is_sim != isinstance(laser_spec, SimSpec):
        raise InputError(f"robot {robot!r} with laser {laser!r}: the simulated robot and laser come together")
    sim = SimCell(profile, truth=truth, seed=robot_spec.seed, **(sim_options or {})) if is_sim else None
    laser_dev = open_laser(laser_spec, sim)
    robot_dev = None
    try:
        if is_sim:
            robot_dev = open_robot(robot_spec, sim)
            motion = MotionLoop(robot_dev, period=period, reply_timeout=reply_timeout)
        else:
            # The real RT system gets a process of its own: its deadlines must not
            # wait for the interpreter lock of the UI or a fit.
            motion = ProcessMotionLoop(robot_spec, period=period, reply_timeout=reply_timeout)
        motion.start(timeout=max(1.0, 10 * reply_timeout))
    except Exception:
        if robot_dev is not None:
            robot_dev.close()
        laser_dev.close()
        raise
    return Cell(profile, robot_dev, laser_dev, motion, sim)
