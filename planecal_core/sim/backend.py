"""The simulated cell as a device backend of `planecal_core.hal` (scheme ``sim``).

The hardware layer does not import this module: it finds `SimBackend`
through the ``planecal.devices`` entry point that ``pyproject.toml``
declares, as pyvisa finds pyvisa-sim. ``sim`` is a simulated cell with a
random truth, ``sim:SEED`` one whose truth and noise the seed fixes; its
robot and laser come together.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

from ..hal.factory import SIMULATED, CellSpec, Devices
from ..hal.motion import MotionLoop
from ..hal.specs import int_option
from .cell import SimCell
from .devices import SimLaser, SimRobot

if TYPE_CHECKING:
    from ..profile import Profile
    from .truth import CellTruth


@dataclass(frozen=True)
class SimSpec:
    """``sim`` or ``sim:SEED``: the simulated cell.

    Attributes
    ----------
    seed : int or None
        Seeds its hidden truth and its noise; None for a random cell.
    """

    seed: int | None = None

    scheme: ClassVar[str] = SIMULATED
    forms: ClassVar[tuple[str, ...]] = (SIMULATED, f"{SIMULATED}:SEED")

    @classmethod
    def parse(cls, text: str) -> SimSpec:
        """The spec of ``sim`` or ``sim:SEED``.

        Raises
        ------
        InputError
            A seed that is not an integer from 0 to 2**32 - 1.
        """
        text = text.strip()
        _, colon, seed = text.partition(":")
        return cls(int_option(seed, "robot seed", text, 0, 2**32 - 1) if colon else None)

    def url(self) -> str:
        """``sim`` or ``sim:SEED``."""
        return self.scheme if self.seed is None else f"{self.scheme}:{self.seed}"

    @property
    def name(self) -> str:
        return "simulated robot"


class SimBackend:
    """Opens a `SimCell`, its `SimRobot` and `SimLaser`, and a thread motion loop on the robot."""

    scheme: ClassVar[str] = SimSpec.scheme
    forms: ClassVar[tuple[str, ...]] = SimSpec.forms
    title: ClassVar[str] = "the simulated cell"
    own_laser: ClassVar[bool] = True

    def parse(self, text: str) -> SimSpec:
        return SimSpec.parse(text)

    def open(self, profile: Profile, spec: CellSpec, period: float, reply_timeout: float,
             truth: CellTruth | None = None, **cell_options: Any) -> Devices:
        """Open the simulated cell of ``spec.robot``.

        Parameters
        ----------
        profile : Profile
        spec : CellSpec
            Its robot a `SimSpec`.
        period, reply_timeout : float
            The motion loop's, s.
        truth : CellTruth, optional
            The cell's hidden truth (default drawn from the seed).
        **cell_options
            More `SimCell` arguments (servo lag, noise, start counts).
        """
        if not isinstance(spec.robot, SimSpec):
            raise TypeError(f"{self.title}: expected a SimSpec, got {spec.robot!r}")
        sim = SimCell(profile, truth=truth, seed=spec.robot.seed, **cell_options)
        robot = SimRobot(sim)
        return Devices(robot, SimLaser(sim), MotionLoop(robot, period=period, reply_timeout=reply_timeout), sim)
