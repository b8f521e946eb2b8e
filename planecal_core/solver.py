"""Identification: Gauss-Newton with an SVD pseudo-inverse, damped when needed.

The seed's optimizer (7.2, eq. 6.18-6.19) takes full Gauss-Newton steps
``dx = J^+ e``. Here each step is solved on the column-scaled Jacobian, so
that radians, metres and 1/m weigh alike, and Levenberg-Marquardt damping is
added only when a full step does not reduce the cost. Outliers are
eliminated from a converged fit and the fit is repeated, because the nominal
model's millimetres of systematic error would otherwise flag good samples.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import InputError
from .model import SystemModel, actuators_from_counts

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


@dataclass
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

    def to_dict(self):
        return {
            "iteration": self.iteration,
            "max_abs_error_mm": self.max_abs_error * 1e3,
            "rms_error_mm": self.rms_error * 1e3,
            "samples_used": self.samples_used,
            "improvement": self.improvement,
            "damping": self.damping,
            "outliers_removed": self.outliers_removed,
        }


@dataclass
class Unidentifiable:
    """A parameter the data cannot determine, and what it trades off against."""

    name: str
    partners: list

    def message(self):
        with_ = f" (it trades off exactly against {', '.join(self.partners)})" if self.partners else ""
        return f"{self.name} is not identifiable from these data{with_}; it is left at its initial value"


@dataclass
class Fit:
    """The identification proper, in parameter-vector form.

    Attributes
    ----------
    x : ndarray, shape (n_params,)
    x0 : ndarray, shape (n_params,)
    std : ndarray, shape (n_params,)
        1-sigma from ``s^2 (J^T J)^-1``; 0 for frozen parameters.
    covariance : ndarray, shape (n_params, n_params)
    singular_values : ndarray, shape (n_free,)
        Of the column-scaled Jacobian at the solution.
    free : ndarray, shape (n_params,), bool
        False for parameters frozen as unidentifiable.
    used : ndarray, shape (n_samples,), bool
        Samples in use at the end (not outliers).
    residuals : ndarray, shape (n_samples,)
        Measured minus predicted, m, every sample, final parameters.
    initial_residuals : ndarray, shape (n_samples,)
    """

    x: np.ndarray
    x0: np.ndarray
    std: np.ndarray
    covariance: np.ndarray
    singular_values: np.ndarray
    free: np.ndarray
    used: np.ndarray
    residuals: np.ndarray
    initial_residuals: np.ndarray
    iterations: int
    converged: bool
    success: bool
    reason: str
    history: list = field(default_factory=list)
    unidentifiable: list = field(default_factory=list)

    @property
    def correlation(self):
        """Correlation matrix, shape (n_params, n_params); 0 rows for frozen parameters."""
        return correlation_from_covariance(self.covariance, self.free)

    @property
    def condition_number(self):
        s = self.singular_values
        return float(s[0] / s[-1]) if len(s) and s[-1] > 0 else float("inf")


def correlation_from_covariance(covariance, free):
    """Correlation matrix of a covariance whose frozen rows and columns are 0.

    Parameters
    ----------
    covariance : ndarray, shape (n_params, n_params)
    free : ndarray, shape (n_params,), bool

    Returns
    -------
    ndarray, shape (n_params, n_params)
    """
    std = np.sqrt(np.clip(np.diag(covariance), 0.0, None))
    outer = np.outer(std, std)
    with np.errstate(divide="ignore", invalid="ignore"):
        correlation = np.where(outer > 0, covariance / outer, 0.0)
    np.fill_diagonal(correlation, np.where(free, 1.0, 0.0))
    return correlation


def _scaled_svd(J):
    scale = np.linalg.norm(J, axis=0)
    scale[scale == 0] = 1.0
    U, S, Vt = np.linalg.svd(J / scale, full_matrices=False)
    return scale, U, S, Vt


@dataclass
class _Linearization:
    """The column-scaled Jacobian of the free parameters at one point.

    The SVD found the null directions and froze them, so what is left is
    well enough conditioned for the eigen-decomposition of the scaled normal
    matrix, which is several times cheaper than an SVD of the tall Jacobian.
    """

    scale: np.ndarray        # (n_free,)
    eigenvalues: np.ndarray  # (n_free,), the squared singular values, descending
    vectors: np.ndarray      # (n_free, n_free), columns
    projection: np.ndarray   # (n_free,), V^T Js^T r
    _gauss_newton: np.ndarray | None = None

    @classmethod
    def at(cls, J, r):
        normal = J.T @ J
        scale = np.sqrt(np.diag(normal))
        scale[scale == 0] = 1.0
        w, V = np.linalg.eigh(normal / np.outer(scale, scale))
        w, V = np.maximum(w[::-1], 0.0), V[:, ::-1]
        return cls(scale, w, V, V.T @ ((r @ J) / scale))

    def full_rank(self):
        """True when no direction comes near the null threshold (no SVD needed)."""
        return self.eigenvalues[-1] > (CLEARLY_FULL_RANK**2) * self.eigenvalues[0]

    @property
    def singular_values(self):
        return np.sqrt(self.eigenvalues)

    def _inverse(self, damping):
        keep = self.eigenvalues > (NULL_RCOND * self.eigenvalues[0] ** 0.5) ** 2
        return np.where(keep, 1.0 / np.where(keep, self.eigenvalues + damping, 1.0), 0.0)

    def step(self, damping=0.0):
        """Parameter step (unscaled) for a Levenberg-Marquardt damping, shape (n_free,)."""
        if damping == 0.0:
            if self._gauss_newton is None:
                self._gauss_newton = (self.vectors @ (self._inverse(0.0) * self.projection)) / self.scale
            return self._gauss_newton
        return (self.vectors @ (self._inverse(damping) * self.projection)) / self.scale

    def predicted_decrease(self):
        """Cost decrease a full Gauss-Newton step promises (linear model)."""
        return float((self.step() * self.scale) @ (self.vectors @ self.projection))

    def covariance(self, s2):
        """``s^2 (J^T J)^-1`` of the free parameters."""
        return (self.vectors * self._inverse(0.0)) @ self.vectors.T / np.outer(self.scale, self.scale) * s2


def find_unidentifiable(J, names, prefer=()):
    """Freeze parameters until the column-scaled Jacobian has full rank.

    Each null direction freezes one parameter: the one of `prefer` (the joint
    offsets, which are what the user asked for) with the largest component,
    else the largest component overall.

    Parameters
    ----------
    J : ndarray, shape (n_samples, n_params)
    names : list of str
    prefer : collection of int
        Indices to freeze first.

    Returns
    -------
    free : ndarray, shape (n_params,), bool
    found : list of Unidentifiable
    """
    free = np.ones(J.shape[1], dtype=bool)
    found = []
    while free.any():
        idx = np.flatnonzero(free)
        _, _, S, Vt = _scaled_svd(J[:, idx])
        if S[-1] > NULL_RCOND * S[0] and np.linalg.norm(J[:, idx], axis=0).min() > 0:
            break
        zero_cols = np.flatnonzero(np.linalg.norm(J[:, idx], axis=0) == 0)
        if len(zero_cols):
            worst, v = idx[zero_cols[0]], None
        else:
            v = np.abs(Vt[-1])
            preferred = [i for i in range(len(idx)) if idx[i] in prefer and v[i] > PARTNER_SHARE]
            pick = max(preferred, key=lambda i: v[i]) if preferred else int(np.argmax(v))
            worst = idx[pick]
        partners = [] if v is None else [names[idx[i]] for i in np.argsort(-v) if v[i] > PARTNER_SHARE and idx[i] != worst]
        found.append(Unidentifiable(names[worst], partners))
        free[worst] = False
    return free, found


def _take(a, mask, axis=0):
    """`a` where `mask` holds, along `axis`; `a` itself when it holds everywhere (no copy)."""
    if mask.all():
        return a
    return a[mask] if axis == 0 else a[:, mask]


def _stats(r):
    return float(np.max(np.abs(r))), float(np.sqrt(np.mean(r**2)))


def identify(
    model,
    x0,
    actuators,
    distances,
    planes,
    max_iterations=50,
    improvement_limit=1e-10,
    outlier_sigma=4.0,
    eliminate_outliers=True,
):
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
    max_iterations : int
    improvement_limit : float
        Stop when the mean absolute correction of an iteration falls below it.
    outlier_sigma : float
        Eliminate samples outside mean +- k std of the errors of a converged fit.
    eliminate_outliers : bool

    Returns
    -------
    Fit
    """
    n_params = len(x0)
    names = model.layout.names
    used = np.ones(len(distances), dtype=bool)
    x = x0.copy()

    state = model.state(x, actuators, planes)
    initial_residuals = distances - state.distances
    if not np.all(np.isfinite(initial_residuals)) or np.any(~(state.distances > 0)):
        bad = np.flatnonzero(~np.isfinite(initial_residuals) | ~(state.distances > 0))
        raise InputError(
            f"the initial model has the beam of {len(bad)} sample(s) pointing away from its plane "
            f"(first: sample {bad[0] + 1}); check the profile's plane and sensor against the samples"
        )
    J = model.jacobian(x, state, planes)
    lin = _Linearization.at(J, initial_residuals)
    free, unidentifiable = np.ones(n_params, dtype=bool), []
    if not lin.full_rank():
        free, unidentifiable = find_unidentifiable(J, names, prefer=range(model.layout.n_joints))
        lin = _Linearization.at(J[:, free], initial_residuals)
    if free.sum() > len(distances):
        raise InputError(f"{len(distances)} samples cannot determine {int(free.sum())} parameters; take more samples")

    r = initial_residuals
    cost = float(r @ r)
    history = [IterationRecord(0, *_stats(r), int(used.sum()))]
    damping = 0.0
    converged = False
    success = True
    reason = f"stopped after the maximum of {max_iterations} iterations"
    iteration = 0
    while iteration < max_iterations:
        iteration += 1
        improvement = float(np.mean(np.abs(lin.step())))
        # Below rounding a full step gains nothing: the fit is as good as it gets.
        at_floor = lin.predicted_decrease() <= COST_RTOL * cost
        record = IterationRecord(iteration, 0.0, 0.0, int(used.sum()), improvement)
        if improvement >= improvement_limit and not at_floor:
            step = _damped_step(model, x, actuators, distances, planes, used, free, lin, cost, damping)
            if step is None and lin.predicted_decrease() > STALL_RTOL * cost:
                success = False
                reason = "diverged: no damped step lowers the cost, though the linear model says one should"
                history.append(record)
                break
            if step is None:
                at_floor = True
            else:
                x, state, r, cost, record.damping = step
                damping = record.damping / 10.0 if record.damping > 1e-12 * lin.eigenvalues[0] else 0.0
                J = model.jacobian(x, state, planes)
                lin = _Linearization.at(_take(_take(J, used), free, axis=1), _take(r, used))
        record.max_abs_error, record.rms_error = _stats(_take(r, used))
        history.append(record)
        if improvement >= improvement_limit and not at_floor:
            continue
        # Converged: eliminate outliers from this fit (seed 7.2) and fit again.
        record.outliers_removed = _eliminate(r, used, outlier_sigma) if eliminate_outliers else 0
        if record.outliers_removed == 0:
            converged = True
            reason = (
                f"converged: mean correction {improvement:.3g} below the improvement limit {improvement_limit:.3g}"
                if improvement < improvement_limit
                else f"converged: no step lowers the cost further (mean correction {improvement:.3g})"
            )
            break
        if free.sum() > used.sum():
            success = False
            reason = "outlier elimination left too few samples"
            break
        cost = float(r[used] @ r[used])
        lin = _Linearization.at(_take(_take(J, used), free, axis=1), _take(r, used))

    dof = max(int(used.sum()) - int(free.sum()), 1)
    r_used = _take(r, used)
    covariance = lin.covariance(float(r_used @ r_used) / dof)
    if not free.all():
        covariance_free, covariance = covariance, np.zeros((n_params, n_params))
        covariance[np.ix_(free, free)] = covariance_free
    std = np.sqrt(np.clip(np.diag(covariance), 0.0, None))
    return Fit(
        x=x, x0=x0, std=std, covariance=covariance, singular_values=lin.singular_values, free=free,
        used=used, residuals=r, initial_residuals=initial_residuals, iterations=iteration, converged=converged,
        success=success, reason=reason, history=history, unidentifiable=unidentifiable,
    )


def _damped_step(model, x, actuators, distances, planes, used, free, lin, cost, damping):
    """The first step, from `damping` up, that lowers the cost (Levenberg-Marquardt).

    Returns
    -------
    tuple (x, state, residuals, cost, damping) or None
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


def _eliminate(r, used, k):
    """Mark samples outside mean +- k std of the errors in use (seed 7.2)."""
    mean, std = r[used].mean(), r[used].std()
    outside = used & (np.abs(r - mean) > k * std)
    used &= ~outside
    return int(outside.sum())


def fit_samples(profile, samples, joints=None, **options):
    """Identify `profile`'s parameters from `samples`; see `identify`.

    Returns
    -------
    model : SystemModel
    fit : Fit
    """
    if len(samples) == 0:
        raise InputError(f"{samples.path or 'samples'}: no valid samples to calibrate with")
    n_planes = len(profile.planes)
    if samples.planes.max() >= n_planes:
        i = int(np.argmax(samples.planes >= n_planes))
        raise InputError(
            f"{samples.path}: data row {samples.rows[i]} names plane {samples.planes[i] + 1}, "
            f"but the profile has {n_planes} plane(s)"
        )
    model = SystemModel.from_profile(profile, joints)
    actuators = actuators_from_counts(samples.counts, profile.zero, profile.gain)
    fit = identify(model, model.initial_parameters(profile), actuators, samples.distances, samples.planes, **options)
    return model, fit
