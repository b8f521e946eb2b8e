"""Identification: Gauss-Newton with an SVD pseudo-inverse, damped when needed.

The seed's optimizer (7.2, eq. 6.18-6.19) takes full Gauss-Newton steps
``dx = J^+ e``. Here each step is solved on the column-scaled Jacobian, so
that radians, metres and 1/m weigh alike, and Levenberg-Marquardt damping is
added only when a full step does not reduce the cost. Outliers are
eliminated from a converged fit and the fit is repeated, because the nominal
model's millimetres of systematic error would otherwise flag good samples.
"""

from __future__ import annotations

from collections.abc import Collection, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from .errors import FitError, InputError
from .model import Parameter, ParameterKind, SystemModel, actuators_from_counts

if TYPE_CHECKING:
    from .model import BeamState
    from .profile import Profile
    from .samples import SampleSet

#: A scaled singular value below this share of the largest is a direction the
#: data do not determine.
NULL_RCOND = 1e-8
#: A scaled singular value ratio above this needs no SVD to call it full rank.
CLEARLY_FULL_RANK = 1e-5
#: Components of a null direction above this (scaled) name its partners.
PARTNER_SHARE = 0.1
MAX_DAMPING_TRIES = 12
#: A full Gauss-Newton step that would lower the cost by less than this share
#: of it is below floating-point rounding: the fit has converged.
COST_RTOL = 1e-13
#: No lower cost found while a full step promised this share of it: a stall.
STALL_RTOL = 1e-6


@dataclass(frozen=True)
class SolverOptions:
    """How the solver fits and when it stops (the profile's ``[calibration]``).

    Attributes
    ----------
    max_iterations : int
        Iterations before the fit is reported as not converged.
    improvement_limit : float
        Stop when the mean absolute correction of an iteration falls below it.
    outlier_sigma : float
        Eliminate samples outside mean +- k std of the errors of a converged fit.
    eliminate_outliers : bool
    """

    max_iterations: int = 50
    improvement_limit: float = 1e-10
    outlier_sigma: float = 4.0
    eliminate_outliers: bool = True


@dataclass(frozen=True)
class IterationRecord:
    """One iteration of the solver.

    Attributes
    ----------
    iteration : int
        0 is the initial model.
    max_abs_error : float
        Max absolute model error of the samples in use, m.
    rms_error : float
        m.
    samples_used : int
    improvement : float
        Mean absolute correction of this iteration (rad, m, 1/m); 0 for 0.
    damping : float
        Levenberg-Marquardt damping of the accepted step (0 for a pure
        Gauss-Newton step).
    outliers_removed : int
        Samples eliminated after this iteration.
    """

    iteration: int
    max_abs_error: float
    rms_error: float
    samples_used: int
    improvement: float = 0.0
    damping: float = 0.0
    outliers_removed: int = 0

    def to_dict(self) -> dict[str, Any]:
        return {
            "iteration": self.iteration,
            "max_abs_error_mm": self.max_abs_error * 1e3,
            "rms_error_mm": self.rms_error * 1e3,
            "samples_used": self.samples_used,
            "improvement": self.improvement,
            "damping": self.damping,
            "outliers_removed": self.outliers_removed,
        }


@dataclass(frozen=True)
class Unidentifiable:
    """A parameter the data cannot determine, and what it trades off against.

    Attributes
    ----------
    parameter : Parameter
    partners : tuple of Parameter
        The parameters of its null direction, largest share first.
    """

    parameter: Parameter
    partners: tuple[Parameter, ...]

    @property
    def name(self) -> str:
        return self.parameter.name

    def message(self) -> str:
        """One sentence for the user."""
        names = ", ".join(p.name for p in self.partners)
        with_ = f" (it trades off exactly against {names})" if self.partners else ""
        return f"{self.name} is not identifiable from these data{with_}; it is left at its initial value"


_Scalar = TypeVar("_Scalar", bound=np.generic)


def _take(a: NDArray[_Scalar], mask: NDArray[np.bool_], axis: int = 0) -> NDArray[_Scalar]:
    """`a` where `mask` holds, along `axis`; `a` itself when it holds everywhere (no copy)."""
    if mask.all():
        return a
    return a[mask] if axis == 0 else a[:, mask]


def _scaled_svd(J: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Column norms (1 for a zero column) and the SVD ``S, Vt`` of the column-scaled `J` (m, n)."""
    scale = np.linalg.norm(J, axis=0)
    scale[scale == 0] = 1.0
    _, S, Vt = np.linalg.svd(J / scale, full_matrices=False)
    return scale, S, Vt


def _clearly_full_rank(eigenvalues: NDArray[np.float64]) -> bool:
    """No eigenvalue of a scaled normal matrix (descending, (n,)) near the null threshold."""
    return bool(eigenvalues[-1] > (CLEARLY_FULL_RANK**2) * eigenvalues[0])


@dataclass(frozen=True, eq=False)
class Linearization:
    """The least-squares problem linearized at one point, on the free parameters.

    The decomposition of the column-scaled Jacobian ``J_s = J / scale``
    (every column of unit length, so that radians, metres and 1/m weigh
    alike) gives the Gauss-Newton and Levenberg-Marquardt steps, and at the
    solution the covariance ``s^2 (J^T J)^-1``, the standard deviations, the
    correlations, the singular values, the condition number and the
    inflations. Directions whose scaled singular value is below `NULL_RCOND`
    of the largest count as null in the inverse.

    Attributes
    ----------
    free : ndarray, shape (n_params,), bool
        The parameters linearized; the others are frozen (no spread, no correlation).
    variance : float
        Variance ``s^2`` of one reading, m^2.
    scale : ndarray, shape (n_free,)
        Column norms of the Jacobian of the free parameters.
    eigenvalues : ndarray, shape (n_free,)
        Of ``J_s^T J_s`` (the squared singular values of ``J_s``), descending.
    vectors : ndarray, shape (n_free, n_free)
        Their eigenvectors, as columns.
    projection : ndarray, shape (n_free,)
        ``V^T J_s^T r`` of the residuals ``r`` (zero without residuals).
    """

    free: NDArray[np.bool_]
    variance: float
    scale: NDArray[np.float64]
    eigenvalues: NDArray[np.float64]
    vectors: NDArray[np.float64]
    projection: NDArray[np.float64]

    @classmethod
    def at(cls, J: NDArray[np.float64], residuals: NDArray[np.float64] | None = None,
           free: NDArray[np.bool_] | None = None, variance: float | None = None) -> Linearization:
        """Linearization of a Jacobian and its residuals.

        Parameters
        ----------
        J : ndarray, shape (n_samples, n_params)
        residuals : ndarray, shape (n_samples,), optional
            Measured minus predicted distances, m. Without them there is no
            step, and `variance` is required.
        free : ndarray, shape (n_params,), bool, optional
            The columns to linearize (default: all).
        variance : float, optional
            Variance of one reading, m^2 (default: from the residuals,
            ``RSS / (n_samples - n_free)``).

        Returns
        -------
        Linearization
        """
        free = np.ones(J.shape[1], dtype=bool) if free is None else free
        Jf = _take(J, free, axis=1)
        # The eigen-decomposition of the scaled normal matrix is several times
        # cheaper than an SVD of the tall Jacobian, and exact enough while the
        # problem is clearly full rank.
        normal = Jf.T @ Jf
        scale = np.sqrt(np.diag(normal))
        scale[scale == 0] = 1.0
        w, V = np.linalg.eigh(normal / np.outer(scale, scale))
        w, V = np.maximum(w[::-1], 0.0), V[:, ::-1]
        if not _clearly_full_rank(w):
            # Near a null direction the normal matrix has lost half the digits; the SVD keeps them.
            scale, S, Vt = _scaled_svd(Jf)
            w, V = S**2, Vt.T
        if residuals is None:
            if variance is None:
                raise ValueError("a linearization without residuals needs the variance of one reading")
            return cls(free, float(variance), scale, w, V, np.zeros(len(w)))
        if variance is None:
            variance = float(residuals @ residuals) / max(len(residuals) - len(w), 1)
        return cls(free, float(variance), scale, w, V, V.T @ ((residuals @ Jf) / scale))

    def full_rank(self) -> bool:
        """True when no direction comes near the null threshold (no SVD needed)."""
        return _clearly_full_rank(self.eigenvalues)

    @property
    def singular_values(self) -> NDArray[np.float64]:
        """Of the column-scaled Jacobian, descending, shape (n_free,)."""
        return np.sqrt(self.eigenvalues)

    @property
    def condition_number(self) -> float:
        """Largest over smallest scaled singular value (inf when one is 0)."""
        s = self.singular_values
        return float(s[0] / s[-1]) if len(s) and s[-1] > 0 else float("inf")

    def _inverse(self, damping: float) -> NDArray[np.float64]:
        keep = self.eigenvalues > (NULL_RCOND * self.eigenvalues[0] ** 0.5) ** 2
        return np.where(keep, 1.0 / np.where(keep, self.eigenvalues + damping, 1.0), 0.0)

    @cached_property
    def _gauss_newton(self) -> NDArray[np.float64]:
        return (self.vectors @ (self._inverse(0.0) * self.projection)) / self.scale

    def step(self, damping: float = 0.0) -> NDArray[np.float64]:
        """Parameter step (unscaled) for a Levenberg-Marquardt damping, shape (n_free,)."""
        if damping == 0.0:
            return self._gauss_newton
        return (self.vectors @ (self._inverse(damping) * self.projection)) / self.scale

    def predicted_decrease(self) -> float:
        """Cost decrease a full Gauss-Newton step promises (linear model)."""
        return float((self.step() * self.scale) @ (self.vectors @ self.projection))

    @cached_property
    def scaled_inverse(self) -> NDArray[np.float64]:
        """``(J_s^T J_s)^-1`` of the free parameters, shape (n_free, n_free)."""
        return (self.vectors * self._inverse(0.0)) @ self.vectors.T

    def _embed(self, free_values: NDArray[np.float64]) -> NDArray[np.float64]:
        """A vector or matrix of the free parameters, zero-filled to all of them."""
        if self.free.all():
            return free_values
        n = len(self.free)
        if free_values.ndim == 1:
            out = np.zeros(n)
            out[self.free] = free_values
        else:
            out = np.zeros((n, n))
            out[np.ix_(self.free, self.free)] = free_values
        return out

    @cached_property
    def covariance(self) -> NDArray[np.float64]:
        """``s^2 (J^T J)^-1``, shape (n_params, n_params); 0 rows and columns for frozen parameters."""
        return self._embed(self.scaled_inverse / np.outer(self.scale, self.scale) * self.variance)

    @cached_property
    def std(self) -> NDArray[np.float64]:
        """1-sigma of every parameter, shape (n_params,); 0 for frozen parameters."""
        return np.sqrt(np.clip(np.diag(self.covariance), 0.0, None))

    @cached_property
    def inflation(self) -> NDArray[np.float64]:
        """``sqrt(((J_s^T J_s)^-1)_ii)``, shape (n_params,); 0 for frozen parameters.

        How many times larger a parameter's standard deviation is than if it
        were the only unknown.
        """
        return self._embed(np.sqrt(np.clip(np.diag(self.scaled_inverse), 0.0, None)))

    @cached_property
    def correlation(self) -> NDArray[np.float64]:
        """Correlation matrix, shape (n_params, n_params); 0 rows and columns for frozen parameters."""
        outer = np.outer(self.std, self.std)
        with np.errstate(divide="ignore", invalid="ignore"):
            correlation = np.where(outer > 0, self.covariance / outer, 0.0)
        np.fill_diagonal(correlation, np.where(self.free, 1.0, 0.0))
        return correlation


@dataclass(frozen=True, eq=False)
class Fit:
    """The identification proper, in parameter-vector form.

    Attributes
    ----------
    initial, parameters : ndarray, shape (n_params,)
        Before and after the fit (rad, m, 1/m).
    used : ndarray, shape (n_samples,), bool
        Samples in use at the end (not outliers).
    residuals : ndarray, shape (n_samples,)
        Measured minus predicted, m, every sample, final parameters.
    initial_residuals : ndarray, shape (n_samples,)
    iterations : int
    converged, success : bool
    reason : str
        Why the fit stopped.
    history : tuple of IterationRecord
    unidentifiable : tuple of Unidentifiable
        The frozen parameters (`free` is False there).
    linearization : Linearization
        At `parameters`, of the samples in use and the free parameters: the
        statistics below come from it.
    """

    initial: NDArray[np.float64]
    parameters: NDArray[np.float64]
    used: NDArray[np.bool_]
    residuals: NDArray[np.float64]
    initial_residuals: NDArray[np.float64]
    iterations: int
    converged: bool
    success: bool
    reason: str
    history: tuple[IterationRecord, ...]
    unidentifiable: tuple[Unidentifiable, ...]
    linearization: Linearization

    @property
    def free(self) -> NDArray[np.bool_]:
        """False for the parameters frozen as unidentifiable, shape (n_params,)."""
        return self.linearization.free

    @property
    def std(self) -> NDArray[np.float64]:
        """1-sigma of every parameter, shape (n_params,); 0 for frozen ones."""
        return self.linearization.std

    @property
    def covariance(self) -> NDArray[np.float64]:
        """``s^2 (J^T J)^-1``, shape (n_params, n_params)."""
        return self.linearization.covariance

    @property
    def correlation(self) -> NDArray[np.float64]:
        """Shape (n_params, n_params); 0 rows and columns for frozen parameters."""
        return self.linearization.correlation

    @property
    def singular_values(self) -> NDArray[np.float64]:
        """Of the column-scaled Jacobian, shape (n_free,)."""
        return self.linearization.singular_values

    @property
    def condition_number(self) -> float:
        return self.linearization.condition_number


def find_unidentifiable(
    J: NDArray[np.float64], parameters: Sequence[Parameter],
    prefer: Collection[ParameterKind] = (ParameterKind.JOINT_OFFSET,),
) -> tuple[NDArray[np.bool_], tuple[Unidentifiable, ...]]:
    """Freeze parameters until the column-scaled Jacobian has full rank.

    Each null direction freezes one parameter: the one of the `prefer` kinds
    (the joint offsets, which are what the user asked for) with the largest
    component, else the largest component overall.

    Parameters
    ----------
    J : ndarray, shape (n_samples, n_params)
    parameters : sequence of Parameter, length n_params
    prefer : collection of ParameterKind
        Kinds to freeze first.

    Returns
    -------
    free : ndarray, shape (n_params,), bool
    found : tuple of Unidentifiable
    """
    free = np.ones(J.shape[1], dtype=bool)
    found = []
    while free.any():
        idx = np.flatnonzero(free)
        _, S, Vt = _scaled_svd(J[:, idx])
        if S[-1] > NULL_RCOND * S[0] and np.linalg.norm(J[:, idx], axis=0).min() > 0:
            break
        zero_cols = np.flatnonzero(np.linalg.norm(J[:, idx], axis=0) == 0)
        if len(zero_cols):
            worst, v = idx[zero_cols[0]], None
        else:
            v = np.abs(Vt[-1])
            preferred = [i for i in range(len(idx)) if parameters[idx[i]].kind in prefer and v[i] > PARTNER_SHARE]
            pick = max(preferred, key=lambda i: v[i]) if preferred else int(np.argmax(v))
            worst = idx[pick]
        partners = () if v is None else tuple(
            parameters[idx[i]] for i in np.argsort(-v) if v[i] > PARTNER_SHARE and idx[i] != worst)
        found.append(Unidentifiable(parameters[worst], partners))
        free[worst] = False
    return free, tuple(found)


def _stats(r: NDArray[np.float64]) -> tuple[float, float]:
    return float(np.max(np.abs(r))), float(np.sqrt(np.mean(r**2)))


def identify(
    model: SystemModel,
    x0: NDArray[np.float64],
    actuators: NDArray[np.float64],
    distances: NDArray[np.float64],
    planes: NDArray[np.intp],
    options: SolverOptions,
) -> Fit:
    """Fit the parameter vector to measured distances (seed 7.2).

    Parameters
    ----------
    model : SystemModel
    x0 : ndarray, shape (n_params,)
    actuators : ndarray, shape (n_samples, 6)
        Nominal actuator angles, rad.
    distances : ndarray, shape (n_samples,)
        Measured distances, m.
    planes : ndarray, shape (n_samples,), int
    options : SolverOptions

    Returns
    -------
    Fit

    Raises
    ------
    FitError
        When the initial model has a beam pointing away from its plane, or
        there are fewer samples than free parameters (from the start or after
        outlier elimination).
    """
    n_params = len(x0)
    used = np.ones(len(distances), dtype=bool)
    x = x0.copy()

    state = model.state(x, actuators, planes)
    initial_residuals = distances - state.distances
    if not np.all(np.isfinite(initial_residuals)) or np.any(~(state.distances > 0)):
        bad = np.flatnonzero(~np.isfinite(initial_residuals) | ~(state.distances > 0))
        raise FitError(
            f"the initial model has the beam of {len(bad)} sample(s) pointing away from its plane "
            f"(first: sample {bad[0] + 1}); check the profile's plane and sensor against the samples"
        )
    J = model.jacobian(x, state, planes)
    lin = Linearization.at(J, initial_residuals)
    free = np.ones(n_params, dtype=bool)
    unidentifiable: tuple[Unidentifiable, ...] = ()
    if not lin.full_rank():
        free, unidentifiable = find_unidentifiable(J, model.layout.parameters)
        lin = Linearization.at(J, initial_residuals, free)
    if free.sum() > len(distances):
        raise FitError(f"{len(distances)} samples cannot determine {int(free.sum())} parameters; take more samples")

    r = initial_residuals
    cost = float(r @ r)
    history = [IterationRecord(0, *_stats(r), int(used.sum()))]
    damping = 0.0
    converged = False
    success = True
    reason = f"stopped after the maximum of {options.max_iterations} iterations"
    iteration = 0
    while iteration < options.max_iterations:
        iteration += 1
        samples_used = int(used.sum())
        improvement = float(np.mean(np.abs(lin.step())))
        # Below rounding a full step gains nothing: the fit is as good as it gets.
        at_floor = lin.predicted_decrease() <= COST_RTOL * cost
        step_damping = 0.0
        if improvement >= options.improvement_limit and not at_floor:
            step = _damped_step(model, x, actuators, distances, planes, used, free, lin, cost, damping)
            if step is None and lin.predicted_decrease() > STALL_RTOL * cost:
                success = False
                reason = "diverged: no damped step lowers the cost, though the linear model says one should"
                history.append(IterationRecord(iteration, *_stats(_take(r, used)), samples_used, improvement))
                break
            if step is None:
                at_floor = True
            else:
                x, state, r, cost, step_damping = step
                damping = step_damping / 10.0 if step_damping > 1e-12 * lin.eigenvalues[0] else 0.0
                J = model.jacobian(x, state, planes)
                lin = Linearization.at(_take(J, used), _take(r, used), free)
        errors = _stats(_take(r, used))
        if improvement >= options.improvement_limit and not at_floor:
            history.append(IterationRecord(iteration, *errors, samples_used, improvement, step_damping))
            continue
        # Converged: eliminate outliers from this fit (seed 7.2) and fit again.
        removed = _eliminate(r, used, options.outlier_sigma) if options.eliminate_outliers else 0
        history.append(IterationRecord(iteration, *errors, samples_used, improvement, step_damping, removed))
        if removed == 0:
            converged = True
            reason = (
                f"converged: mean correction {improvement:.3g} below the improvement limit "
                f"{options.improvement_limit:.3g}"
                if improvement < options.improvement_limit
                else f"converged: no step lowers the cost further (mean correction {improvement:.3g})"
            )
            break
        if free.sum() > used.sum():
            raise FitError(f"outlier elimination left {int(used.sum())} samples, too few for {int(free.sum())} "
                           "parameters; raise the outlier threshold or take more samples")
        cost = float(r[used] @ r[used])
        lin = Linearization.at(_take(J, used), _take(r, used), free)

    return Fit(
        initial=x0, parameters=x, used=used, residuals=r, initial_residuals=initial_residuals, iterations=iteration,
        converged=converged, success=success, reason=reason, history=tuple(history),
        unidentifiable=unidentifiable, linearization=lin,
    )


def _damped_step(
    model: SystemModel, x: NDArray[np.float64], actuators: NDArray[np.float64], distances: NDArray[np.float64],
    planes: NDArray[np.intp], used: NDArray[np.bool_], free: NDArray[np.bool_], lin: Linearization, cost: float,
    damping: float,
) -> tuple[NDArray[np.float64], BeamState, NDArray[np.float64], float, float] | None:
    """The first step, from `damping` up, that lowers the cost (Levenberg-Marquardt).

    Returns
    -------
    tuple (x (n_params,), state, residuals (n_samples,), cost, damping) or None
    """
    for _ in range(MAX_DAMPING_TRIES):
        x_new = x.copy()
        if free.all():
            x_new += lin.step(damping)
        else:
            x_new[free] += lin.step(damping)
        state = model.state(x_new, actuators, planes)
        r = distances - state.distances
        r_used = _take(r, used)
        cost_new = float(r_used @ r_used)
        if np.isfinite(cost_new) and cost_new < cost and np.all(_take(state.distances, used) > 0):
            return x_new, state, r, cost_new, damping
        damping = max(damping * 10.0, 1e-6 * lin.eigenvalues[0])
    return None


def _eliminate(r: NDArray[np.float64], used: NDArray[np.bool_], k: float) -> int:
    """Mark samples outside mean +- k std of the errors in use (seed 7.2); returns how many."""
    mean, std = r[used].mean(), r[used].std()
    outside = used & (np.abs(r - mean) > k * std)
    used &= ~outside
    return int(outside.sum())


def fit_samples(
    profile: Profile, samples: SampleSet, joints: Sequence[int] | None, options: SolverOptions
) -> tuple[SystemModel, Fit]:
    """Identify `profile`'s parameters from `samples`; see `identify`.

    Parameters
    ----------
    profile : Profile
    samples : SampleSet
    joints : sequence of int or None
        1-based joints to calibrate (None: the profile's).
    options : SolverOptions

    Returns
    -------
    model : SystemModel
    fit : Fit

    Raises
    ------
    InputError
        When a sample names a plane the profile lacks.
    FitError
        When there are no samples, or `identify` cannot fit them.
    """
    if len(samples) == 0:
        raise FitError(f"{samples.path or 'samples'}: no valid samples to calibrate with")
    n_planes = len(profile.planes)
    if samples.planes.max() >= n_planes:
        i = int(np.argmax(samples.planes >= n_planes))
        raise InputError(
            f"{samples.path}: data row {samples.rows[i]} names plane {samples.planes[i] + 1}, "
            f"but the profile has {n_planes} plane(s)"
        )
    model = SystemModel.from_profile(profile, joints)
    actuators = actuators_from_counts(samples.counts, profile.zero, profile.gain)
    fit = identify(model, model.initial_parameters(profile), actuators, samples.distances, samples.planes, options)
    return model, fit
