"""The hardware layer: the cell's robot and laser, real or simulated.

Open a cell from configuration strings and read it::

    cell = open_cell(profile, robot="sim:7")                   # simulated
    cell = open_cell(profile, robot="udp://192.168.1.10:5555?local_port=5556",
                     laser="/dev/ttyUSB0")                     # the real cell
    cell.read_laser()          # one reading, mm, or None out of range
    cell.status()              # CellStatus: counts, joints, laser, connection, fault
    cell.motion.follow(rows)   # queue absolute deltas, one per 10 ms message
    cell.motion.stop()         # freeze the delta within one cycle
    cell.close()               # stops the motion, closes the devices

Layers, each its own module: `rt_protocol` and `zs_protocol` only encode and
decode bytes; `transports` moves them (UDP socket, pyserial port); `drivers`
are the real devices on top; `planecal_core.sim.devices` the simulated ones
with the same interface; `factory` picks one from a configuration string;
`motion` is the 100 Hz loop with the step limit at the send point, in a
thread for the simulated robot and in a process of its own
(`motion_process`) for the real RT system; `cell` holds it all.

The software is not the safety device: the teach pendant's enabling switch
is (seed 7.3.1).
"""

from .cell import Cell, CellStatus, open_cell
from .drivers import RobotStatus, RtRobot, ZsLaser
from .factory import open_laser, open_robot, parse_laser_spec, parse_robot_spec
from .faults import CellClosed, LaserSilent, ProtocolError, RobotBraked, RobotSilent
from .motion import CYCLE, REPLY_TIMEOUT, MotionLoop, StepGate
from .motion_process import ProcessMotionLoop
from .rt_protocol import BIT_JUMP_LIMIT, MAX_STEP

__all__ = [
    "BIT_JUMP_LIMIT",
    "CYCLE",
    "Cell",
    "CellClosed",
    "CellStatus",
    "LaserSilent",
    "MAX_STEP",
    "MotionLoop",
    "ProcessMotionLoop",
    "ProtocolError",
    "REPLY_TIMEOUT",
    "RobotBraked",
    "RobotSilent",
    "RobotStatus",
    "RtRobot",
    "StepGate",
    "ZsLaser",
    "open_cell",
    "open_laser",
    "open_robot",
    "parse_laser_spec",
    "parse_robot_spec",
]
