"""Identification: Gauss-Newton with an SVD pseudo-inverse, damped when needed, robust from the start.

The seed's optimizer (7.2, eq. 6.18-6.19) takes full Gauss-Newton steps
``dx = J^+ e``. Here each step is solved on the column-scaled Jacobian, so
that radians, metres and 1/m weigh alike, and Levenberg-Marquardt damping is
added only when a full step does not reduce the cost. Before the seed's
outlier elimination, a robust start (iteratively reweighted least squares
with Tukey's biweight on a median-based scale) gives gross outliers no
weight, so that one bad reading cannot stop the fit from converging or pull
it somewhere wrong. Outliers are then eliminated from a converged
least-squares fit and the fit is repeated, because the nominal model's
millimetres of systematic error would otherwise flag good samples.
"""

from __future__ import annotations

from collections.abc import Callable, Collection, Iterator, Sequence
from dataclasses import dataclass, replace
from functools import cached_property
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from . import model as model_module
from .errors import FitError, InputError
from .model import Parameter, ParameterKind, SystemModel, actuators_from_samples, chunks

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
#: A fit is stationary when a further full step would lower its cost by less than this share of it.
STATIONARY_RTOL = 1e-6
#: Residuals below this (m) are floating-point rounding of distances of about 0.1 m: a cost under
#: ``n * ROUNDING**2`` cannot be lowered in any meaningful way.
ROUNDING = 1e-12
#: Tukey's biweight constant: 95% efficiency on Gaussian noise; residuals beyond this many robust
#: standard deviations get no weight.
TUKEY_C = 4.685
#: The median absolute residual of Gaussian noise times this is its standard deviation.
MAD_TO_SIGMA = 1.4826
#: The smallest robust scale, m: below any sensor's resolution, so that an exact fit (as many samples
#: as parameters, or one pose repeated) keeps its samples instead of dividing by zero.
SCALE_FLOOR = 1e-7
#: The robust start ends when a weighted step promises less than this share of the weighted cost ...
ROBUST_RTOL = 1e-2
#: ... and the robust scale changed by less than this share in the last iteration.
ROBUST_SCALE_RTOL = 5e-2
#: More than this share of samples with the beam pointing away from its plane in the initial model is
#: a wrong profile, not outliers.
MAX_AWAY_SHARE = 0.5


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
        Eliminate samples outside mean +- k std of the errors of a converged
        fit (and, after the robust start, outside k robust standard deviations).
    eliminate_outliers : bool
        Eliminate outliers, with a robust start; without it every sample is
        fitted by plain least squares.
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
    stage : int
        0 for the initial model and the robust start (its errors are of the
        samples with weight); 1, 2, ... for the least-squares passes, each
        ended by an outlier elimination.
    """

    iteration: int
    max_abs_error: float
    rms_error: float
    samples_used: int
    improvement: float = 0.0
    damping: float = 0.0
    outliers_removed: int = 0
    stage: int = 0

    def to_dict(self) -> dict[str, Any]:
        return {
            "iteration": self.iteration,
            "max_abs_error_mm": self.max_abs_error * 1e3,
            "rms_error_mm": self.rms_error * 1e3,
            "samples_used": self.samples_used,
            "improvement": self.improvement,
            "damping": self.damping,
            "outliers_removed": self.outliers_removed,
            "stage": self.stage,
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


def _row_chunks(J: NDArray[np.float64], r: NDArray[np.float64], rows: NDArray[np.bool_], free: NDArray[np.bool_],
                all_free: bool, weights: NDArray[np.float64] | None,
                ) -> Iterator[tuple[NDArray[np.float64], NDArray[np.float64]]]:
    """The rows in use of `J` (free columns) and `r`, a chunk at a time, times the square root of their weights."""
    for chunk in chunks(len(r)):
        keep = rows[chunk]
        # Boolean indexing copies; a chunk whose rows are all in use is taken as it is.
        Jc, rc = (J[chunk], r[chunk]) if keep.all() else (J[chunk][keep], r[chunk][keep])
        if not all_free:
            Jc = Jc[:, free]
        if weights is not None:
            root = np.sqrt(weights[chunk][keep])
            Jc, rc = Jc * root[:, None], rc * root
        yield Jc, rc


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
            ``RSS / (n_samples - n_free)``; NaN without degrees of freedom,
            so that no standard deviation comes from an exact fit).

        Returns
        -------
        Linearization
        """
        free = np.ones(J.shape[1], dtype=bool) if free is None else free
        if residuals is None:
            if variance is None:
                raise ValueError("a linearization without residuals needs the variance of one reading")
            return cls.of_rows(J, np.zeros(len(J)), np.ones(len(J), dtype=bool), free, variance=variance,
                               with_step=False)
        return cls.of_rows(J, residuals, np.ones(len(J), dtype=bool), free, variance=variance)

    @classmethod
    def of_rows(cls, J: NDArray[np.float64], residuals: NDArray[np.float64], rows: NDArray[np.bool_],
                free: NDArray[np.bool_], weights: NDArray[np.float64] | None = None, variance: float | None = None,
                with_step: bool = True) -> Linearization:
        """Linearization of some rows of a Jacobian, weighted, without copying it.

        The normal matrix ``J^T W J`` and ``J^T W r`` are summed a chunk of
        rows at a time (`model.chunks`), so that millions of samples cost no
        more memory than their Jacobian itself.

        Parameters
        ----------
        J : ndarray, shape (n_samples, n_params)
        residuals : ndarray, shape (n_samples,)
            Measured minus predicted distances, m.
        rows : ndarray, shape (n_samples,), bool
            The samples to linearize.
        free : ndarray, shape (n_params,), bool
            The columns to linearize.
        weights : ndarray, shape (n_samples,), optional
            Of each sample's squared residual (default 1).
        variance : float, optional
            As for `at`, with the weighted residual sum of squares.
        with_step : bool
            False: no step (the residuals are not used).

        Returns
        -------
        Linearization
        """
        all_free = bool(free.all())
        n_free = int(free.sum())
        normal = np.zeros((n_free, n_free))
        jtr = np.zeros(n_free)
        rss, n_rows = 0.0, 0
        for Jc, rc in _row_chunks(J, residuals, rows, free, all_free, weights):
            normal += Jc.T @ Jc
            jtr += rc @ Jc
            rss += float(rc @ rc)
            n_rows += len(rc)
        scale = np.sqrt(np.diag(normal))
        scale[scale == 0] = 1.0
        # The eigen-decomposition of the scaled normal matrix is several times
        # cheaper than an SVD of the tall Jacobian, and exact enough while the
        # problem is clearly full rank.
        w, V = np.linalg.eigh(normal / np.outer(scale, scale))
        w, V = np.maximum(w[::-1], 0.0), V[:, ::-1]
        if not _clearly_full_rank(w):
            # Near a null direction the normal matrix has lost half the digits; the R factor of the
            # scaled Jacobian keeps them (its singular values and vectors are the Jacobian's).
            factor = np.zeros((0, n_free))
            for Jc, _ in _row_chunks(J, residuals, rows, free, all_free, weights):
                factor = np.asarray(np.linalg.qr(np.vstack([factor, Jc / scale]), mode="r"))
            square = np.zeros((n_free, n_free))
            square[: len(factor)] = factor
            _, S, Vt = np.linalg.svd(square)
            w, V = S**2, Vt.T
        if not with_step:
            return cls(free, float("nan") if variance is None else float(variance), scale, w, V, np.zeros(len(w)))
        if variance is None:
            dof = n_rows - n_free
            variance = rss / dof if dof > 0 else float("nan")
        return cls(free, float(variance), scale, w, V, V.T @ (jtr / scale))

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
        """1-sigma of every parameter, shape (n_params,); 0 for frozen parameters, NaN without dof."""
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
    if not len(r):
        return 0.0, 0.0
    return float(np.max(np.abs(r))), float(np.sqrt(np.mean(r**2)))


def robust_scale(r: NDArray[np.float64], n_free: int) -> float:
    """Robust standard deviation of residuals about zero: ``1.4826 median |r|``, corrected for the fit's dof.

    Parameters
    ----------
    r : ndarray, shape (n,)
        Finite residuals, m.
    n_free : int
        Parameters fitted to them: residuals of `n` samples fitted by
        `n_free` parameters are ``sqrt((n - n_free) / n)`` times smaller
        than the readings' noise.

    Returns
    -------
    float
        m, at least `SCALE_FLOOR`.
    """
    if not len(r):
        return SCALE_FLOOR
    s = MAD_TO_SIGMA * float(np.median(np.abs(r)))
    if len(r) > n_free:
        s *= np.sqrt(len(r) / (len(r) - n_free))
    return max(s, SCALE_FLOOR)


def _tukey(r: NDArray[np.float64], valid: NDArray[np.bool_], scale: float) -> tuple[NDArray[np.float64], float]:
    """Tukey biweight weights of residuals (n,) and their loss, rows not `valid` at the loss's ceiling."""
    t = np.where(valid, r, 0.0) / (TUKEY_C * scale)
    inside = valid & (np.abs(t) < 1.0)
    u = np.where(inside, 1.0 - t**2, 0.0)
    # rho(t) = c^2/6 (1 - (1 - (t/c)^2)^3), constant c^2/6 beyond c (and for a beam that misses its plane).
    loss = float(np.sum(1.0 - u**3)) * TUKEY_C**2 / 6.0
    return u**2, loss


class _Problem:
    """One identification: the data, the free parameters and the current point (x, its state and residuals)."""

    def __init__(self, model: SystemModel, x: NDArray[np.float64], actuators: NDArray[np.float64],
                 distances: NDArray[np.float64], planes: NDArray[np.intp], options: SolverOptions) -> None:
        self.model, self.actuators, self.distances, self.planes, self.options = (
            model, actuators, distances, planes, options)
        self.free = np.ones(len(x), dtype=bool)
        self.x = x.copy()
        self.state, self.r = self.evaluate(self.x)
        self._J: NDArray[np.float64] | None = None
        self.iteration = 0
        self.history: list[IterationRecord] = []

    def evaluate(self, x: NDArray[np.float64]) -> tuple[BeamState, NDArray[np.float64]]:
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            state = self.model.state(x, self.actuators, self.planes)
        return state, self.distances - state.distances

    @property
    def J(self) -> NDArray[np.float64]:
        """The Jacobian at the current point, shape (n_samples, n_params): the state's, or computed again."""
        if self._J is None:
            with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
                self._J = self.model.jacobian(self.x, self.state, self.planes)
        return self._J

    def linearize(self, rows: NDArray[np.bool_], weights: NDArray[np.float64] | None = None) -> Linearization:
        """`Linearization.of_rows` at the current point.

        Above one chunk of samples the Jacobian is let go once linearized:
        the trial steps each compute their own, and two Jacobians of millions
        of samples would double the memory. Below, keeping it saves
        computing it again at the start of the next pass.
        """
        lin = Linearization.of_rows(self.J, self.r, rows, self.free, weights)
        if len(self.r) > model_module.CHUNK:
            self._J = None
            self.state = replace(self.state, jacobian=None)
        return lin

    def valid(self, state: BeamState | None = None, r: NDArray[np.float64] | None = None) -> NDArray[np.bool_]:
        """Samples the model predicts (a beam meeting its plane in front of the sensor), shape (n_samples,)."""
        state = self.state if state is None else state
        r = self.r if r is None else r
        return np.isfinite(r) & self.model.reachable(state.distances)

    @property
    def n_free(self) -> int:
        return int(self.free.sum())

    def advance(self, lin: Linearization, damping: float,
                objective: Callable[[BeamState, NDArray[np.float64]], float],
                current: float) -> tuple[float, float, float] | None:
        """Go by the first step of `lin`, from `damping` up, that lowers `objective` below `current`.

        Levenberg-Marquardt: the damping is raised tenfold until a step
        lowers the objective. The problem moves there; a step not taken is
        dropped before the next is tried, and the caller is handed no state,
        so that no Jacobian outlives its use (`linearize`).

        Returns
        -------
        tuple (objective, damping, mean absolute correction) or None
            None when no damping gave a lower objective (the problem stays).
        """
        for _ in range(MAX_DAMPING_TRIES):
            x_new = self.x.copy()
            if self.free.all():
                x_new += lin.step(damping)
            else:
                x_new[self.free] += lin.step(damping)
            state, r = self.evaluate(x_new)
            value = objective(state, r)
            if np.isfinite(value) and value < current:
                improvement = float(np.mean(np.abs((x_new - self.x)[self.free]))) if self.free.any() else 0.0
                self.x, self.state, self.r, self._J = x_new, state, r, None
                return value, damping, improvement
            del state
            damping = max(damping * 10.0, 1e-6 * lin.eigenvalues[0])
        return None

    def record(self, stage: int, used: NDArray[np.bool_], improvement: float = 0.0, damping: float = 0.0) -> None:
        self.history.append(IterationRecord(self.iteration, *_stats(_take(self.r, used)), int(used.sum()),
                                            improvement, damping, stage=stage))

    def robust_start(self) -> NDArray[np.bool_]:
        """Iteratively reweighted least squares with Tukey's biweight on a robust scale (stage 0).

        Gross outliers get no weight from the first iteration on, so they
        cannot pull the fit away; the scale is re-estimated every iteration
        (`robust_scale` of the samples whose beam meets its plane). The
        start ends when a weighted step promises less than `ROBUST_RTOL` of
        the weighted cost with a settled scale, or after `max_iterations`.

        Returns
        -------
        ndarray, shape (n_samples,), bool
            The samples within `TUKEY_C` (or ``outlier_sigma``, if larger)
            robust standard deviations of the model, whose beam meets its
            plane: the samples the least-squares passes start from.
        """
        damping, previous = 0.0, None
        for _ in range(self.options.max_iterations):
            valid = self.valid()
            scale = robust_scale(self.r[valid], self.n_free)
            weights, loss = _tukey(self.r, valid, scale)
            rows = weights > 0
            if rows.sum() < self.n_free:
                break
            lin = self.linearize(rows, weights)
            weighted = float(weights[rows] @ self.r[rows] ** 2)
            settled = previous is not None and abs(scale - previous) <= ROBUST_SCALE_RTOL * previous
            if settled and lin.predicted_decrease() <= max(ROBUST_RTOL * weighted, int(rows.sum()) * ROUNDING**2):
                break

            def robust_loss(state: BeamState, r: NDArray[np.float64], scale: float = scale) -> float:
                return _tukey(r, self.valid(state, r), scale)[1]

            taken = self.advance(lin, damping, robust_loss, loss)
            if taken is None:
                break
            _, step_damping, improvement = taken
            damping = step_damping / 10.0 if step_damping > 1e-12 * lin.eigenvalues[0] else 0.0
            self.iteration += 1
            self.record(0, rows, improvement, step_damping)
            previous = scale
        valid = self.valid()
        r = np.where(valid, self.r, 0.0)
        scale = robust_scale(r[valid], self.n_free)
        centre = float(np.median(r[valid])) if valid.any() else 0.0
        # Only what the biweight rejected outright is left out here; finer outliers are the seed's elimination's.
        return valid & (np.abs(r - centre) <= max(self.options.outlier_sigma, TUKEY_C) * scale)

    def least_squares(self, used: NDArray[np.bool_], stage: int) -> tuple[Linearization, bool, bool, str]:
        """Gauss-Newton with damping on the samples `used` until stationary, at most `max_iterations`.

        Stationary: the mean correction of the last step is below the
        improvement limit and a further full step would lower the cost by
        less than `STATIONARY_RTOL` of it, or no step lowers it at
        floating-point precision. A limit alone never ends a fit whose cost
        can still fall (a huge limit would "converge" on the nominal values).

        Returns
        -------
        lin : Linearization
            At the final point, of the samples `used`.
        converged, success : bool
        reason : str
        """
        options = self.options
        lin = self.linearize(used)
        r_used = _take(self.r, used)
        cost = float(r_used @ r_used)
        floor = int(used.sum()) * ROUNDING**2
        damping = 0.0

        def objective(state: BeamState, r: NDArray[np.float64]) -> float:
            if not np.all(self.model.reachable(_take(state.distances, used))):
                return float("inf")
            r = _take(r, used)
            return float(r @ r)

        for _ in range(options.max_iterations):
            self.iteration += 1
            if lin.predicted_decrease() <= max(COST_RTOL * cost, floor):
                self.record(stage, used)
                return lin, True, True, "converged: no step lowers the cost further"
            taken = self.advance(lin, damping, objective, cost)
            if taken is None:
                self.record(stage, used)
                if lin.predicted_decrease() > max(STALL_RTOL * cost, floor):
                    return lin, False, False, ("diverged: no damped step lowers the cost, though the linear model "
                                               "says one should")
                return lin, True, True, "converged: no step lowers the cost further"
            cost, step_damping, improvement = taken
            damping = step_damping / 10.0 if step_damping > 1e-12 * lin.eigenvalues[0] else 0.0
            lin = self.linearize(used)
            self.record(stage, used, improvement, step_damping)
            if improvement < options.improvement_limit and lin.predicted_decrease() <= max(STATIONARY_RTOL * cost,
                                                                                            floor):
                return lin, True, True, (f"converged: mean correction {improvement:.3g} below the improvement limit "
                                         f"{options.improvement_limit:.3g}")
        return lin, False, True, (f"stopped after the maximum of {options.max_iterations} iterations"
                                  + (f" of pass {stage}" if stage > 1 else ""))


def identify(
    model: SystemModel,
    x0: NDArray[np.float64],
    actuators: NDArray[np.float64],
    distances: NDArray[np.float64],
    planes: NDArray[np.intp],
    options: SolverOptions,
) -> Fit:
    """Fit the parameter vector to measured distances (seed 7.2), robustly.

    With outlier elimination on, a robust start (`_Problem.robust_start`:
    Tukey's biweight on a robust scale) comes first, so that gross outliers
    never steer the fit; the samples it keeps are then fitted by plain least
    squares, and samples outside mean +- k std of a converged fit are
    eliminated and the fit repeated (the seed's elimination), each pass with
    its own `max_iterations`. The final fit and its covariance are plain least
    squares on the samples kept. A sample whose beam misses its plane in the
    initial model is an outlier too, unless that is most of them. Without
    elimination every sample is fitted by plain least squares; with fewer
    samples than twice the free parameters there is no robust start.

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
        When the initial model has the beam of most samples (of any, without
        elimination) pointing away from its plane, or there are fewer samples
        than free parameters (from the start or after outlier elimination).
    """
    problem = _Problem(model, x0, actuators, distances, planes, options)
    initial_residuals = problem.r
    valid = problem.valid()
    away = np.flatnonzero(~valid)
    if len(away) and (not options.eliminate_outliers or len(away) > MAX_AWAY_SHARE * len(distances)):
        raise FitError(
            f"the initial model has the beam of {len(away)} sample(s) pointing away from its plane "
            f"(first: sample {away[0] + 1}); check the profile's plane and sensor against the samples"
        )
    lin = Linearization.of_rows(problem.J, initial_residuals, valid, problem.free)
    unidentifiable: tuple[Unidentifiable, ...] = ()
    if not lin.full_rank():
        problem.free, unidentifiable = find_unidentifiable(_take(problem.J, valid), model.layout.parameters)
    n_free = problem.n_free
    if n_free > len(distances):
        raise FitError(f"{len(distances)} samples cannot determine {n_free} parameters; take more samples")
    problem.record(0, valid)

    def too_few(used: NDArray[np.bool_]) -> FitError:
        return FitError(f"outlier elimination left {int(used.sum())} samples, too few for {n_free} "
                        "parameters; raise the outlier threshold or take more samples")

    used = valid
    # With fewer samples than twice the parameters a sample cannot be told from the fit (one dropped
    # leaves too few degrees of freedom to notice what it did), and the quality gates fail such a fit.
    if options.eliminate_outliers and valid.sum() >= 2 * n_free:
        used = problem.robust_start()
        removed = len(distances) - int(used.sum())
        problem.history[-1] = replace(problem.history[-1], outliers_removed=removed)
        if n_free > used.sum():
            raise too_few(used)
    stage = 0
    while True:
        stage += 1
        lin, converged, success, reason = problem.least_squares(used, stage)
        if not converged:
            break
        removed = _eliminate(problem.r, used, options.outlier_sigma) if options.eliminate_outliers else 0
        if removed == 0:
            break
        problem.history[-1] = replace(problem.history[-1], outliers_removed=removed)
        if n_free > used.sum():
            raise too_few(used)

    return Fit(
        initial=x0, parameters=problem.x, used=used, residuals=problem.r, initial_residuals=initial_residuals,
        iterations=problem.iteration, converged=converged, success=success, reason=reason,
        history=tuple(problem.history), unidentifiable=unidentifiable, linearization=lin,
    )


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
    actuators = actuators_from_samples(samples, profile)
    fit = identify(model, model.initial_parameters(profile), actuators, samples.distances, samples.planes, options)
    return model, fit
