"""Planned poses in the order the robot visits them: ``planecal plan`` (and the TUI's planning).

`analysis.planning.plan_poses` picks the poses that determine the offsets
best, one by one; `sampling.ordering.order_poses` then orders them so that
the robot spends the least time moving between them (a move's time is its
largest joint change at the step limit). Both orders are planned as the
sampling run would plan them, from the calibration position where a run
starts, so that the robot times quoted are the run's own estimate
(`Plan.duration_s`, collisions and all).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ..analysis.identifiability import DEFAULT_NOISE
from ..analysis.planning import PosePlan, plan_poses
from ..errors import InputError
from ..sampling.ordering import order_poses
from ..sampling.planner import Plan, PlanKind, RobotPosition, calibration_counts, plan_path

if TYPE_CHECKING:
    from collections.abc import Mapping, Sequence

    from ..profile import Profile


@dataclass(frozen=True)
class PlanRequest:
    """What to plan.

    Attributes
    ----------
    count : int
        Poses to choose.
    criterion : str
        ``"joints"`` or ``"d"`` (`analysis.planning.CRITERIA`).
    noise : float
        Reading noise for the predicted precision, m.
    joints : tuple of int or None
        1-based joints to calibrate (None: the profile's).
    targets : mapping of int to float, or None
        1-sigma wanted of joints' offsets (1-based joint: rad): the fewest
        poses, up to `count`, that meet them (`analysis.planning.plan_poses`).
    """

    count: int
    criterion: str = "joints"
    noise: float = DEFAULT_NOISE
    joints: tuple[int, ...] | None = None
    targets: Mapping[int, float] | None = None


@dataclass(frozen=True, eq=False)
class PlannedPoses:
    """Chosen poses, the order to visit them in, and the robot time of both orders.

    Attributes
    ----------
    chosen : PosePlan
        In the order picked (best first).
    order : ndarray, shape (n,), int
        The visiting order: ``chosen.counts[order]`` is the path.
    ordered, picked : Plan
        The sampling paths from the calibration position in the visiting
        order and in the order picked.
    """

    chosen: PosePlan
    order: NDArray[np.intp]
    ordered: Plan
    picked: Plan

    @property
    def counts(self) -> NDArray[np.int64]:
        """The poses in the visiting order, shape (n, 6), counts."""
        return self.chosen.counts[self.order]

    @property
    def planes(self) -> NDArray[np.intp]:
        """0-based plate of each pose in the visiting order, shape (n,)."""
        return self.chosen.planes[self.order]

    def lines(self) -> list[str]:
        """The robot times, for the terminal."""
        ordered, picked = self.ordered, self.picked
        lines = [f"robot time from the calibration position: {_minutes(ordered.duration_s)} in the order "
                 f"written ({_minutes(picked.duration_s)} in the order picked)"]
        if ordered.skipped:
            lines.append(f"warning: {len(ordered.skipped)} of the poses cannot be visited in this order "
                         f"(first: {ordered.skipped[0].reason}); the run will leave them out")
        return lines

    def to_dict(self) -> dict[str, Any]:
        return {**self.chosen.to_dict(), "order": self.order.tolist(),
                "robot_time_s": {"ordered": self.ordered.duration_s, "picked": self.picked.duration_s},
                "skipped_in_order": len(self.ordered.skipped)}


def _minutes(seconds: float) -> str:
    minutes, rest = divmod(int(round(seconds)), 60)
    return f"{minutes} min {rest:02d} s"


def plan_candidates(profile: Profile, counts: NDArray[np.int64], planes: NDArray[np.intp],
                    request: PlanRequest) -> PlannedPoses:
    """Choose `request.count` of the candidates and order them for the least robot time.

    Parameters
    ----------
    profile : Profile
    counts : ndarray, shape (n_candidates, 6), int
        Reachable candidate poses (a sample or pose file's).
    planes : ndarray, shape (n_candidates,), int
        0-based plate of each.
    request : PlanRequest

    Returns
    -------
    PlannedPoses

    Raises
    ------
    InputError
        A count the candidates cannot give, or targets they cannot meet, naming ``--count``.
    PlanningError
        No calibration position, or none of the poses can be visited.
    """
    try:
        chosen = plan_poses(profile, counts, planes, request.count, request.joints, request.criterion,
                            noise=request.noise, targets=request.targets)
    except InputError as exc:
        # The criterion is one of the choices: what the plan refuses is the number of poses.
        raise InputError(f"--count {request.count}: {exc}") from None
    start = calibration_counts(profile)
    order = order_poses(start, chosen.counts)
    position = RobotPosition(start, np.zeros(6, dtype=np.int64))

    def path(index: Sequence[int] | NDArray[np.intp]) -> Plan:
        return plan_path(profile, position, PlanKind.POSES, poses=(chosen.counts[index], chosen.planes[index]))

    return PlannedPoses(chosen, order, path(order), path(np.arange(len(order))))


__all__ = ["PlanRequest", "PlannedPoses", "plan_candidates"]
