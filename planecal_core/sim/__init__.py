"""The simulated cell: a hidden truth, a virtual robot and laser, emulators.

::

    truth = make_truth(profile, seed=7)
    cell = SimCell(profile, truth=truth, seed=7)
    cell.command(delta)        # one RT message -> (reference, current)
    cell.laser_reading()       # mm or None
    truth.write_json("truth.json")
    RtEmulator(cell).start()   # the RT UDP protocol on loopback (.port)
    LaserEmulator(cell).start()  # the ZS serial protocol on a pty (.path)
"""

from .cell import SimCell
from .devices import SimLaser, SimRobot
from .emulator import LaserEmulator, RtEmulator
from .truth import CellTruth, Plate, make_truth, plate_from_plane

__all__ = ["CellTruth", "LaserEmulator", "Plate", "RtEmulator", "SimCell", "SimLaser", "SimRobot",
           "make_truth", "plate_from_plane"]
