"""Planned poses: choose the N sample poses that determine the offsets best.

Random poses (seed 7.1.2) waste samples on directions the data already
know. From a large pool of reachable, collision-free candidates (the
sampling engine's random poses, or an earlier run's), a greedy optimal
design picks N poses for one or several plates:

* ``"d"``: D-optimal, maximizing ``det(J^T J)`` of all identified
  parameters (the product of singular values, observability index O1);
* ``"joints"``: A-optimal on the joint offsets, minimizing the sum of
  their (scaled) variances; it starts D-optimal until ``J^T J`` is
  well-posed.

Each greedy step adds the candidate with the largest gain, with the
inverse of ``J^T J`` kept up to date by Sherman-Morrison. The columns are
scaled once, by the pool's RMS, so that all parameters weigh alike and the
criterion is the same for every subset.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..calibration import calibrate, solver_options
from ..errors import FitError, InputError
from ..model import ParameterKind, SystemModel, actuators_from_counts
from ..samples import SampleSet
from ..solver import find_unidentifiable
from .identifiability import DEFAULT_NOISE, Identifiability, identifiability, pose_jacobian

if TYPE_CHECKING:
    from ..profile import Profile
    from ..truth import CellTruth

CRITERIA = ("d", "joints")
#: Ridge on the scaled information matrix while it is still singular.
RIDGE = 1e-6


@dataclass(frozen=True, eq=False)
class PosePlan:
    """Poses chosen from a pool of candidates.

    Attributes
    ----------
    index : ndarray, shape (n,), int
        Chosen candidates, in the order they were picked.
    counts : ndarray, shape (n, 6), int64
    planes : ndarray, shape (n,), int
    criterion : str
    identifiability : Identifiability
        Of the chosen poses at the nominal parameters.
    """

    index: NDArray[np.intp]
    counts: NDArray[np.int64]
    planes: NDArray[np.intp]
    criterion: str
    identifiability: Identifiability

    def to_dict(self) -> dict[str, Any]:
        return {"criterion": self.criterion, "count": len(self.index), "candidates": self.index.tolist(),
                "per_plane": np.bincount(self.planes, minlength=len(self.identifiability.plane_counts)).tolist(),
                "identifiability": self.identifiability.to_dict()}


@dataclass(frozen=True, eq=False)
class _Pool:
    """The candidates' Jacobian of the identifiable parameters, columns scaled by their RMS.

    Attributes
    ----------
    Js : ndarray, shape (n_candidates, n_free)
    joint_columns : ndarray, shape (n_free_joints,), int
        The columns of `Js` that are joint offsets.
    joints : tuple of int
        Their 1-based joints.
    joint_scale : ndarray, shape (n_free_joints,)
        Their scale (1/rad): a scaled variance over its square is rad^2.
    """

    Js: NDArray[np.float64]
    joint_columns: NDArray[np.intp]
    joints: tuple[int, ...]
    joint_scale: NDArray[np.float64]


def _scaled_pool(profile: Profile, counts: NDArray[np.int64], planes: NDArray[np.intp],
                 joints: Sequence[int] | None) -> _Pool:
    model = SystemModel.from_profile(profile, joints)
    x = model.initial_parameters(profile)
    J = pose_jacobian(model, x, actuators_from_counts(counts, profile.zero, profile.gain), planes)
    free, _ = find_unidentifiable(J, model.layout.parameters)
    J = J[:, free]
    scale = np.sqrt(np.mean(J**2, axis=0))
    is_joint = model.layout.mask(ParameterKind.JOINT_OFFSET)
    joint_columns = np.flatnonzero(is_joint[free])
    free_joints = tuple(j for j, keep in zip(model.layout.joints, free[is_joint], strict=True) if keep)
    return _Pool(J / scale, joint_columns, free_joints, scale[joint_columns])


def plan_poses(profile: Profile, counts: ArrayLike, planes: ArrayLike, n: int, joints: Sequence[int] | None = None,
               criterion: str = "joints", noise: float | None = None,
               targets: Mapping[int, float] | None = None) -> PosePlan:
    """Choose `n` poses from candidates to maximize the identifiability, or the fewest that meet `targets`.

    With `targets`, the variance of each joint offset counts relative to its
    target's square (an A-optimal design on ``var_j / target_j^2``), and the
    greedy choice stops at the first count, from twice the parameters (the
    quality gates' degrees of freedom) up to `n`, whose predicted 1-sigma
    (at `noise`) meets every target.

    Parameters
    ----------
    profile : Profile
    counts : ndarray, shape (n_candidates, 6)
        Reachable, collision-free candidate poses.
    planes : ndarray, shape (n_candidates,), int
        0-based plate each candidate measures.
    n : int
        Poses to choose; with `targets`, at the most.
    joints : sequence of int, optional
    criterion : {"joints", "d"}
    noise : float, optional
        Reading noise for the plan's predicted precision, m.
    targets : mapping of int to float, optional
        1-sigma wanted of calibrated joints' offsets (1-based joint: rad);
        criterion ``"joints"`` only.

    Returns
    -------
    PosePlan

    Raises
    ------
    InputError
        A count the candidates cannot give, a target for a joint not
        calibrated or not identifiable, or targets `n` poses do not meet.
    """
    if criterion not in CRITERIA:
        raise InputError(f"planning: expected a criterion of {', '.join(CRITERIA)}, got {criterion!r}")
    counts = np.asarray(counts)
    planes = np.asarray(planes, dtype=int)
    noise = DEFAULT_NOISE if noise is None else noise
    if not 0 < n <= len(counts):
        raise InputError(f"planning: expected between 1 and {len(counts)} poses (the candidates), got {n}")
    pool = _scaled_pool(profile, counts, planes, joints)
    Js, joint_columns = pool.Js, pool.joint_columns
    m = Js.shape[1]
    if n <= m:
        raise InputError(f"planning: {n} poses cannot determine {m} parameters; plan more poses")
    weights = np.ones(len(joint_columns))
    wanted = None
    if targets is not None:
        if criterion != "joints":
            raise InputError("planning: targets go with the criterion 'joints'")
        unknown = sorted(set(targets) - set(pool.joints))
        if unknown:
            raise InputError(f"planning: a target for joint {unknown[0]}, which is not calibrated or not "
                             f"identifiable from these candidates (joints {', '.join(map(str, pool.joints))})")
        # A joint without a target keeps weight 1 and no limit.
        wanted = np.array([targets.get(j, np.inf) for j in pool.joints])
        weights = np.where(np.isfinite(wanted), 1.0 / (pool.joint_scale * wanted) ** 2, 1.0)
    inverse = np.eye(m) / RIDGE
    free = np.ones(len(Js), dtype=bool)
    chosen = []
    for step in range(n):
        projected = Js @ inverse  # (n_candidates, m): M^-1 j for every candidate
        leverage = np.einsum("ij,ij->i", projected, Js)
        if criterion == "d" or step < 2 * m:
            gain = leverage  # det(M + j j^T) = det(M) (1 + j^T M^-1 j)
        else:
            gain = (projected[:, joint_columns] ** 2 @ weights) / (1.0 + leverage)
        gain[~free] = -np.inf
        best = int(np.argmax(gain))
        chosen.append(best)
        free[best] = False
        u = projected[best]
        inverse -= np.outer(u, u) / (1.0 + leverage[best])
        if wanted is not None and step + 1 >= 2 * m:
            std = np.sqrt(np.diag(inverse)[joint_columns]) / pool.joint_scale * noise
            if np.all(std <= wanted):
                break
    index = np.array(chosen)
    summary = identifiability(profile, counts[index], planes[index], joints, noise=noise)
    if targets is not None:
        short = [p for p in summary.joints
                 if p.joint in targets and (p.std_rad is None or p.std_rad > targets[p.joint])]
        if short:
            p = short[0]
            raise InputError(f"planning: {len(index)} of the candidates determine joint {p.joint} to "
                             f"{(p.std_rad or np.inf) * 1e3:.3g} mrad, short of its target "
                             f"{targets[p.joint] * 1e3:.3g} mrad; give more candidates or plan more poses")
    return PosePlan(index, counts[index], planes[index], criterion, summary)


@dataclass(frozen=True, eq=False)
class DesignComparison:
    """Planned against random poses for the same N, predicted and simulated.

    Attributes
    ----------
    n : int
    joints : tuple of int
    predicted_planned, predicted_random : ndarray, shape (n_joints,)
        Predicted std of the joint offsets, rad (random: RMS over the draws).
    simulated_planned, simulated_random : ndarray, shape (n_joints,)
        Spread of the offsets over repeated simulated calibrations, rad.
    repeats : int
    """

    n: int
    joints: tuple[int, ...]
    predicted_planned: NDArray[np.float64]
    predicted_random: NDArray[np.float64]
    simulated_planned: NDArray[np.float64]
    simulated_random: NDArray[np.float64]
    repeats: int

    def to_dict(self) -> dict[str, Any]:
        def mrad(a: NDArray[np.float64]) -> list[float]:
            return (np.asarray(a) * 1e3).tolist()

        return {"n": self.n, "joints": list(self.joints), "repeats": self.repeats,
                "predicted_planned_mrad": mrad(self.predicted_planned),
                "predicted_random_mrad": mrad(self.predicted_random),
                "simulated_planned_mrad": mrad(self.simulated_planned),
                "simulated_random_mrad": mrad(self.simulated_random)}

    def lines(self) -> list[str]:
        """The comparison as a text table, mrad."""
        out = [f"{self.n} poses, std of the joint offsets in mrad ({self.repeats} simulated calibrations each):",
               f"{'joint':<7}{'pred. planned':>15}{'pred. random':>14}{'sim. planned':>14}{'sim. random':>13}"]
        for i, j in enumerate(self.joints):
            out.append(f"q{j:<6}{self.predicted_planned[i] * 1e3:>15.4f}{self.predicted_random[i] * 1e3:>14.4f}"
                       f"{self.simulated_planned[i] * 1e3:>14.4f}{self.simulated_random[i] * 1e3:>13.4f}")
        return out


def simulated_spread(profile: Profile, truth: CellTruth, counts: NDArray[np.int64], planes: NDArray[np.intp],
                     draw: Callable[[], NDArray[np.intp]], repeats: int, rng: np.random.Generator,
                     laser_noise: float, joints: Sequence[int] | None = None) -> NDArray[np.float64]:
    """Spread of the joint offsets over repeated calibrations on a simulated cell.

    Parameters
    ----------
    profile : Profile
    truth : CellTruth
    counts : ndarray, shape (n_candidates, 6)
    planes : ndarray, shape (n_candidates,)
    draw : callable() -> ndarray of int
        The candidates to sample in one repeat (fixed for a plan).
    repeats : int
    rng : numpy.random.Generator
    laser_noise : float
        m.
    joints : sequence of int, optional

    Returns
    -------
    ndarray, shape (n_joints,)
        rad.

    Raises
    ------
    FitError
        Fewer than two of the simulated calibrations succeeded.
    """
    # Simulated readings have no outliers to eliminate.
    options = replace(solver_options(profile), eliminate_outliers=False)
    offsets = []
    for _ in range(repeats):
        index = draw()
        d = truth.distances(profile, counts[index], planes[index], rng, laser_noise)
        samples = SampleSet(counts[index], d, planes[index], np.arange(1, len(index) + 1))
        result = calibrate(profile, samples, joints, options=options)
        if result.success:
            offsets.append(result.corrections[result.layout.mask(ParameterKind.JOINT_OFFSET)])
    if len(offsets) < 2:
        raise FitError("simulated calibrations failed; check the candidates against the profile")
    return np.std(offsets, axis=0, ddof=1)


def compare_designs(profile: Profile, truth: CellTruth, counts: NDArray[np.int64], planes: NDArray[np.intp],
                    n: int, repeats: int = 30, rng: np.random.Generator | None = None, laser_noise: float = 2e-6,
                    joints: Sequence[int] | None = None, criterion: str = "joints") -> DesignComparison:
    """Planned against random poses on a simulated cell (the gain of planning).

    Parameters
    ----------
    profile : Profile
    truth : CellTruth
    counts : ndarray, shape (n_candidates, 6)
    planes : ndarray, shape (n_candidates,), int
    n : int
        Poses to plan, and to draw at random.
    repeats : int
        Random draws, and simulated calibrations of each design.
    rng : numpy.random.Generator, optional
    laser_noise : float
        m.
    joints : sequence of int, optional
    criterion : {"joints", "d"}

    Returns
    -------
    DesignComparison
    """
    rng = np.random.default_rng(0) if rng is None else rng
    plan = plan_poses(profile, counts, planes, n, joints, criterion, noise=laser_noise)
    n_joints = len(plan.identifiability.joints)

    def random_draw() -> NDArray[np.intp]:
        return rng.choice(len(counts), n, replace=False)

    random_std = [[p.std_rad or np.nan for p in identifiability(
        profile, counts[i], planes[i], joints, noise=laser_noise).joints] for i in
        (random_draw() for _ in range(repeats))]
    return DesignComparison(
        n=n, joints=tuple(p.joint for p in plan.identifiability.joints),
        predicted_planned=np.array([p.std_rad or np.nan for p in plan.identifiability.joints]),
        predicted_random=np.sqrt(np.nanmean(np.array(random_std).reshape(-1, n_joints) ** 2, axis=0)),
        simulated_planned=simulated_spread(profile, truth, counts, planes, lambda: plan.index, repeats, rng,
                                           laser_noise, joints),
        simulated_random=simulated_spread(profile, truth, counts, planes, random_draw, repeats, rng,
                                          laser_noise, joints),
        repeats=repeats,
    )
