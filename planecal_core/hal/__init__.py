"""The hardware layer: the cell's robot and laser, real or simulated.

Open a cell from configuration strings (or a `CellSpec`) and read it::

    cell = open_cell(profile, robot="sim:7")                   # simulated
    cell = open_cell(profile, robot="udp://192.168.1.10:5555?local_port=5556",
                     laser="/dev/ttyUSB0")                     # the real cell
    cell = open_cell(profile, CellSpec.from_options(rt="192.168.1.10", connection=profile.connection))
    cell.read_laser()          # one reading, mm, or None out of range
    cell.status()              # CellStatus: counts, joints, laser, connection, fault
    cell.motion.follow(rows)   # queue absolute deltas, one per 10 ms message
    cell.motion.stop()         # freeze the delta within one cycle
    cell.close()               # stops the motion, closes the devices

Layers, each its own module: `rt_protocol` and `zs_protocol` only encode and
decode bytes; `transports` moves them (UDP socket, pyserial port); `drivers`
are the real devices on top; `specs` parse and format where they are;
`factory` holds a backend per robot scheme (the RT system built in, the
simulated cell of `planecal_core.sim` plugged in through the
``planecal.devices`` entry points: this package never imports it);
`motion` is the 100 Hz loop with the step limit at the send point and the
one `Motion` interface to it, in a thread for the simulated robot and in a
process of its own (`motion_process`) for the real RT system; `cell` holds
it all.

The software is not the safety device: the teach pendant's enabling switch
is (seed 7.3.1).
"""

from .cell import Cell, CellStatus, ConnectionState, open_cell
from .drivers import Laser, Robot, RobotStatus, RtRobot, ZsLaser
from .factory import (
    DEVICE_GROUP,
    SIMULATED,
    CellSpec,
    ConnectionSettings,
    DeviceBackend,
    Devices,
    RobotSpec,
    RtBackend,
    device_backend,
    device_backends,
    parse_robot_spec,
)
from .faults import CellClosed, ConnectionLost, LaserSilent, ProtocolError, RobotBraked, RobotSilent
from .motion import (
    CYCLE,
    REPLY_TIMEOUT,
    CloseCommand,
    ClosedReport,
    CycleReport,
    FaultReport,
    FollowCommand,
    Motion,
    MotionController,
    MotionLink,
    MotionLoop,
    MotionRunner,
    MotionState,
    PriorityReport,
    StepGate,
    StopCommand,
)
from .motion_process import ProcessMotionLoop
from .rt_protocol import BIT_JUMP_LIMIT, MAX_STEP
from .specs import SerialSpec, UdpSpec

__all__ = [
    "BIT_JUMP_LIMIT",
    "CYCLE",
    "Cell",
    "CellClosed",
    "CellSpec",
    "CellStatus",
    "CloseCommand",
    "ClosedReport",
    "ConnectionSettings",
    "ConnectionLost",
    "ConnectionState",
    "CycleReport",
    "DEVICE_GROUP",
    "DeviceBackend",
    "Devices",
    "FaultReport",
    "FollowCommand",
    "Laser",
    "LaserSilent",
    "MAX_STEP",
    "Motion",
    "MotionController",
    "MotionLink",
    "MotionLoop",
    "MotionRunner",
    "MotionState",
    "PriorityReport",
    "ProcessMotionLoop",
    "ProtocolError",
    "REPLY_TIMEOUT",
    "Robot",
    "RobotBraked",
    "RobotSilent",
    "RobotSpec",
    "RobotStatus",
    "RtBackend",
    "RtRobot",
    "SIMULATED",
    "SerialSpec",
    "StepGate",
    "StopCommand",
    "UdpSpec",
    "ZsLaser",
    "device_backend",
    "device_backends",
    "open_cell",
    "parse_robot_spec",
]
