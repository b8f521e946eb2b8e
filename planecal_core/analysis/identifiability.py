"""Identifiability of the parameters from a set of poses, and what to do about it.

For a profile and poses (measured or planned) the linearized model gives,
before any reading is taken, how well each parameter will be determined:
``cov = s^2 (J^T J)^-1`` (seed 6.2, eq. 6.18), with ``s`` the standard
deviation of one reading. On the column-scaled Jacobian (every column of
unit length, so that radians, metres and 1/m weigh alike) the singular
values give the observability indices of Borm and Menq:

* ``O1 = (s_1 s_2 ... s_m)^(1/m)``, the geometric mean (the m-th root of the
  product, so that sets with different numbers of parameters compare);
* ``O3 = s_m``, the smallest singular value;

and ``cond = s_1 / s_m``. The inflation of a parameter,
``sqrt(((J_s^T J_s)^-1)_ii)``, says how many times larger its standard
deviation is than if it were the only unknown: it is large when the
parameter trades off against others (seed 9.3's "small un-modeled linear
relationships").
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..kinematics import geometric_jacobians
from ..model import (
    Parameter,
    ParameterKind,
    ParameterLayout,
    SystemModel,
    actuators_from_counts,
    actuators_from_samples,
)
from ..solver import Linearization, Unidentifiable, find_unidentifiable

if TYPE_CHECKING:
    from ..calibration import CalibrationResult
    from ..profile import Profile

#: Standard deviation of one reading assumed for poses without readings, m.
#: The laser's own noise is about 2 um; joint noise and unmodelled effects
#: make the model error of a real cell several times larger (seed Table 9).
DEFAULT_NOISE = 1e-5
#: Parameter pairs with a larger absolute correlation are named as collinear.
COLLINEAR_LIMIT = 0.9
#: A joint whose offset moves the flange by more than this (1-sigma, mm) is
#: poorly determined.
TARGET_FLANGE_MM = 0.02
#: A joint whose standard deviation is inflated more than this by trade-offs
#: with other parameters is poorly determined, whatever the noise.
INFLATION_LIMIT = 4.0
#: Plates whose normals are closer than this add little (degrees).
MIN_PLANE_ANGLE_DEG = 45.0
#: Joints whose offset no set of plates can tell from another motion (seed 6.2),
#: and that motion.
INDISTINGUISHABLE_JOINTS = {1: "rotating the plates about the base axis",
                            6: "turning the sensor about the flange axis"}


@dataclass(frozen=True)
class JointPrecision:
    """How well one joint offset is determined.

    Attributes
    ----------
    joint : int
        1-based.
    std_rad : float or None
        Predicted 1-sigma of the actuator offset; None when not identifiable.
    std_counts : float or None
    std_flange_mm : float or None
        RMS over the poses of the flange displacement a 1-sigma offset causes.
    inflation : float or None
        Standard deviation relative to the parameter alone (see module).
    """

    joint: int
    std_rad: float | None
    std_counts: float | None
    std_flange_mm: float | None
    inflation: float | None

    def to_dict(self) -> dict[str, Any]:
        return {
            "joint": self.joint,
            "std_mrad": None if self.std_rad is None else self.std_rad * 1e3,
            "std_counts": self.std_counts,
            "std_flange_mm": self.std_flange_mm,
            "inflation": self.inflation,
        }


class CollinearPair(NamedTuple):
    """Two parameters whose estimates are nearly collinear."""

    first: Parameter
    second: Parameter
    correlation: float


@dataclass(frozen=True, eq=False)
class Identifiability:
    """The identifiability summary of one pose set.

    Attributes
    ----------
    parameters : tuple of Parameter
        Every parameter of the model, shape (n_params,).
    singular_values : ndarray, shape (n_free,)
        Of the column-scaled Jacobian of the identifiable parameters.
    condition_number, o1, o3 : float
    std : ndarray, shape (n_params,)
        Predicted 1-sigma of every parameter (rad, m, 1/m); 0 where frozen.
    correlation : ndarray, shape (n_params, n_params)
    free : ndarray, shape (n_params,), bool
    unidentifiable : tuple of solver.Unidentifiable
    collinear : list of CollinearPair
        Parameter pairs with ``|correlation| > COLLINEAR_LIMIT``, most correlated first.
    joints : list of JointPrecision
    noise : float
        Standard deviation of one reading used, m.
    n_samples : int
    plane_counts : list of int
        Poses on each plate.
    plane_angle_deg : float or None
        Largest angle between two used plates' normals; None with one plate.
    joint1_span_deg : list of float
        Range of joint 1 over the poses on each plate (0 for an unused plate).
    recommendations : list of str
    """

    parameters: tuple[Parameter, ...]
    singular_values: NDArray[np.float64]
    condition_number: float
    o1: float
    o3: float
    std: NDArray[np.float64]
    correlation: NDArray[np.float64]
    free: NDArray[np.bool_]
    unidentifiable: tuple[Unidentifiable, ...]
    collinear: list[CollinearPair]
    joints: list[JointPrecision]
    noise: float
    n_samples: int
    plane_counts: list[int]
    plane_angle_deg: float | None
    joint1_span_deg: list[float] = field(default_factory=list)
    recommendations: list[str] = field(default_factory=list)

    @property
    def names(self) -> tuple[str, ...]:
        """Parameter names, shape (n_params,)."""
        return tuple(p.name for p in self.parameters)

    def joint(self, j: int) -> JointPrecision:
        """The `JointPrecision` of 1-based joint `j`."""
        return next(p for p in self.joints if p.joint == j)

    def to_dict(self) -> dict[str, Any]:
        return {
            "n_samples": self.n_samples,
            "plane_counts": list(self.plane_counts),
            "plane_angle_deg": self.plane_angle_deg,
            "joint1_span_deg": list(self.joint1_span_deg),
            "noise_mm": self.noise * 1e3,
            "singular_values": self.singular_values.tolist(),
            "condition_number": self.condition_number,
            "o1": self.o1,
            "o3": self.o3,
            "parameters": [
                {"name": p.name, "predicted_std": float(self.std[p.index]) if self.free[p.index] else None}
                for p in self.parameters
            ],
            "unidentifiable": [u.message() for u in self.unidentifiable],
            "collinear": [{"a": a.name, "b": b.name, "correlation": r} for a, b, r in self.collinear],
            "joints": [p.to_dict() for p in self.joints],
            "recommendations": list(self.recommendations),
        }

    def summary_lines(self) -> list[str]:
        """Plain-text summary for the terminal and the report."""
        lines = [
            f"{self.n_samples} poses on {sum(1 for c in self.plane_counts if c)} plate(s) "
            f"({', '.join(str(c) for c in self.plane_counts)}), reading noise {self.noise * 1e3:.4f} mm",
            f"scaled Jacobian: condition number {self.condition_number:.4g}, O1 {self.o1:.4g}, O3 {self.o3:.4g}",
            f"{'joint':<7}{'std mrad':>10}{'std counts':>12}{'flange mm':>11}{'inflation':>11}",
        ]
        for p in self.joints:
            if p.std_rad is None:
                lines.append(f"q{p.joint:<6}{'not identifiable':>44}")
            else:
                lines.append(f"q{p.joint:<6}{p.std_rad * 1e3:>10.4f}{p.std_counts:>12.2f}"
                             f"{p.std_flange_mm:>11.4f}{p.inflation:>11.2f}")
        lines += [f"collinear: {a.name} ~ {b.name} (correlation {r:+.3f})" for a, b, r in self.collinear]
        lines += [f"recommendation: {r}" for r in self.recommendations]
        return lines


def pose_jacobian(model: SystemModel, x: NDArray[np.float64], actuators: NDArray[np.float64],
                  planes: NDArray[np.intp]) -> NDArray[np.float64]:
    """Parameter Jacobian of the predicted distances at `x` (seed 6.2.2).

    Parameters
    ----------
    model : SystemModel
    x : ndarray, shape (n_params,)
    actuators : ndarray, shape (n, 6)
    planes : ndarray, shape (n,), int

    Returns
    -------
    ndarray, shape (n, n_params)
    """
    return model.jacobian(x, model.state(x, actuators, planes), planes)


def flange_lever_arms(profile: Profile, layout: ParameterLayout, x: NDArray[np.float64],
                      actuators: NDArray[np.float64]) -> NDArray[np.float64]:
    """RMS flange displacement per radian of each calibrated actuator offset.

    Parameters
    ----------
    profile : Profile
    layout : ParameterLayout
    x : ndarray, shape (n_params,)
    actuators : ndarray, shape (n, 6)

    Returns
    -------
    ndarray, shape (n_joints,)
        m/rad, in the order of ``layout.joints``.
    """
    qs = (actuators + layout.offsets(x)) @ profile.coupling.T
    linear = geometric_jacobians(profile.dh, qs)[:, :3, :]
    index = [j - 1 for j in layout.joints]
    moves = linear @ profile.coupling[:, index]
    return np.sqrt(np.mean(np.sum(moves**2, axis=1), axis=0))


def identifiability(profile: Profile, counts: ArrayLike, planes: ArrayLike, joints: Sequence[int] | None = None,
                    x: NDArray[np.float64] | None = None, noise: float | None = None) -> Identifiability:
    """Identifiability summary of a pose set.

    Parameters
    ----------
    profile : Profile
    counts : ndarray, shape (n, 6)
        Encoder counts of the poses.
    planes : ndarray, shape (n,), int
        0-based plate of each pose.
    joints : sequence of int, optional
        1-based joints to calibrate (default: the profile's).
    x : ndarray, shape (n_params,), optional
        Where to linearize (default: the profile's nominal values).
    noise : float, optional
        Standard deviation of one reading, m (default `DEFAULT_NOISE`).

    Returns
    -------
    Identifiability
    """
    model = SystemModel.from_profile(profile, joints)
    x = model.initial_parameters(profile) if x is None else x
    planes = np.asarray(planes, dtype=int)
    actuators = actuators_from_counts(counts, profile.zero, profile.gain)
    J = pose_jacobian(model, x, actuators, planes)
    free, unidentifiable = find_unidentifiable(J, model.layout.parameters)
    noise = DEFAULT_NOISE if noise is None else noise
    lin = Linearization.at(J, free=free, variance=noise**2)
    return _summary(profile, model.layout, x, actuators, planes, lin, unidentifiable)


def identifiability_of_result(result: CalibrationResult) -> Identifiability:
    """Identifiability summary of a calibration's own samples, at its solution.

    It is the fit's own linearization (samples in use, free parameters), with
    the residual standard deviation of the fit as the reading noise: the
    predicted standard deviations are the ones `calibrate` reports.

    Parameters
    ----------
    result : CalibrationResult

    Returns
    -------
    Identifiability
    """
    samples = result.samples.subset(result.used)
    actuators = actuators_from_samples(samples, result.profile)
    return _summary(result.profile, result.layout, result.parameters, actuators, samples.planes,
                    result.linearization, result.unidentifiable)


def _summary(
    profile: Profile, layout: ParameterLayout, x: NDArray[np.float64], actuators: NDArray[np.float64],
    planes: NDArray[np.intp], lin: Linearization, unidentifiable: tuple[Unidentifiable, ...],
) -> Identifiability:
    """The summary of a linearization at `x` of the poses `actuators` (n, 6) on `planes` (n,).

    The reading noise is the linearization's; `unidentifiable` names its frozen parameters.
    """
    parameters = layout.parameters
    std, correlation = lin.std, lin.correlation
    collinear = [
        CollinearPair(a, b, float(correlation[a.index, b.index]))
        for i, a in enumerate(parameters) for b in parameters[i + 1:]
        if abs(correlation[a.index, b.index]) > COLLINEAR_LIMIT
    ]
    collinear.sort(key=lambda c: -abs(c.correlation))
    levers = flange_lever_arms(profile, layout, x, actuators)
    precisions = []
    for j, p, lever in zip(layout.joints, layout.of_kind(ParameterKind.JOINT_OFFSET), levers):
        if not lin.free[p.index]:
            precisions.append(JointPrecision(j, None, None, None, None))
            continue
        s = float(std[p.index])
        precisions.append(JointPrecision(j, s, s * abs(float(profile.gain[j - 1])), s * lever * 1e3,
                                         float(lin.inflation[p.index])))
    normals = [profile.planes[k].normal for k in range(len(profile.planes)) if np.any(planes == k)]
    angle = None
    if len(normals) > 1:
        cosines = [abs(float(np.dot(a, b))) for i, a in enumerate(normals) for b in normals[i + 1:]]
        angle = float(np.degrees(np.arccos(np.clip(min(cosines), -1.0, 1.0))))
    q1 = ((actuators + layout.offsets(x)) @ profile.coupling.T)[:, 0]
    spans = [float(np.degrees(np.ptp(q1[planes == k]))) if np.any(planes == k) else 0.0
             for k in range(len(profile.planes))]
    S = lin.singular_values
    summary = Identifiability(
        parameters=parameters, singular_values=S, condition_number=lin.condition_number,
        o1=float(np.exp(np.mean(np.log(np.maximum(S, 1e-300))))), o3=float(S[-1]), std=std,
        correlation=correlation, free=lin.free, unidentifiable=unidentifiable, collinear=collinear,
        joints=precisions, noise=float(np.sqrt(lin.variance)), n_samples=len(planes),
        plane_counts=[int(np.sum(planes == k)) for k in range(len(profile.planes))], plane_angle_deg=angle,
        joint1_span_deg=spans,
    )
    return replace(summary, recommendations=recommendations(summary))


def recommendations(summary: Identifiability, target_mm: float = TARGET_FLANGE_MM) -> list[str]:
    """What the operator can do about poorly determined joint offsets.

    Parameters
    ----------
    summary : Identifiability
    target_mm : float
        Wanted 1-sigma flange displacement of each joint offset.

    Returns
    -------
    list of str
    """
    out = []
    for u in summary.unidentifiable:
        if u.parameter.kind is not ParameterKind.JOINT_OFFSET:
            continue
        joint = u.parameter.joint
        if joint in INDISTINGUISHABLE_JOINTS:
            out.append(f"joint {joint} cannot be calibrated on plates: its offset is "
                       f"indistinguishable from {INDISTINGUISHABLE_JOINTS[joint]} (seed 6.2); "
                       "leave it out of [calibration] joints")
        else:
            out.append(f"joint {joint} is not identifiable from these poses; "
                       "take poses that move it, on more than one plate")
    n_used = sum(1 for c in summary.plane_counts if c)
    offsets = {p.joint: p for p in summary.parameters if p.kind is ParameterKind.JOINT_OFFSET}
    poor = [(p.joint, p.std_rad, p.std_flange_mm, p.inflation) for p in summary.joints
            if p.std_rad is not None and p.std_flange_mm is not None and p.inflation is not None
            and (p.std_flange_mm > target_mm or p.inflation > INFLATION_LIMIT)]
    for joint, std_rad, flange_mm, inflation in sorted(poor, key=lambda t: -t[2]):
        where = (f"joint {joint} is poorly determined with {'one plane' if n_used == 1 else f'{n_used} planes'} "
                 f"(predicted {std_rad * 1e3:.2g} mrad, {flange_mm:.2g} mm at the flange, "
                 f"{inflation:.1f} times what it would be alone)")
        offset = offsets[joint]
        partners = [(b if a == offset else a).name for a, b, _ in summary.collinear if offset in (a, b)]
        if partners:
            where += f"; it trades off against {', '.join(partners)}"
        if joint == 2:
            # At a fixed joint 1 a turn of joint 2 is a rigid tilt of the plate
            # (the plate's own parameters absorb it); only joint 1 turning
            # between poses on one plate tells them apart.
            span = max(summary.joint1_span_deg)
            where += (f"; a turn of joint 2 looks like a tilt of the plate unless joint 1 turns between the poses "
                      f"on it (here it spans at most {span:.0f} degrees): spread the poses on each plate over more "
                      "of joint 1 (a wider plate or orientation cone, or planned poses)")
        if n_used == 1:
            out.append(f"{where}; add a plane with a normal at least {MIN_PLANE_ANGLE_DEG:.0f} degrees from this one")
        elif summary.plane_angle_deg is not None and summary.plane_angle_deg < MIN_PLANE_ANGLE_DEG:
            out.append(f"{where}; the plates' normals are at most {summary.plane_angle_deg:.0f} degrees apart: "
                       f"add or turn a plate to at least {MIN_PLANE_ANGLE_DEG:.0f} degrees from the others")
        else:
            needed = int(np.ceil(summary.n_samples * (flange_mm / target_mm) ** 2))
            more = (f"about {needed} samples would reach {target_mm} mm" if needed <= 4 * summary.n_samples
                    else f"more samples alone would need about {needed} to reach {target_mm} mm")
            out.append(f"{where}; {more}; plan the poses (planecal plan) and widen the orientation cone")
    return out
