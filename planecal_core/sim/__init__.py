"""The simulated cell: a hidden truth, a virtual robot and laser, emulators.

::

    truth = make_truth(profile, seed=7)        # a planecal_core.truth.CellTruth
    cell = SimCell(profile, truth=truth, seed=7)
    cell.command(delta)        # one RT message -> (reference, current)
    cell.laser_reading()       # mm or None
    save_truth(truth, "truth.json")            # planecal_core.truth
    RtEmulator(cell).start()   # the RT UDP protocol on loopback (.port)
    LaserEmulator(cell).start()  # the ZS serial protocol on a pty (.path)
    simulate_samples(profile, 30, "samples.txt", "truth.json", seed=7)  # at rest, no timing
"""

from .cell import SimCell
from .devices import SimLaser, SimRobot
from .emulator import LaserEmulator, RtEmulator
from .simulate import SimulationResult, simulate_samples
from .truth import make_truth

__all__ = ["LaserEmulator", "RtEmulator", "SimCell", "SimLaser", "SimRobot", "SimulationResult", "make_truth",
           "simulate_samples"]
