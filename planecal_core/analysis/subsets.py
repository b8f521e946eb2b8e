"""Result analysis: calibrations of random subsets, and a bootstrap (seed 9.3).

The seed's proposal (9.3, "Result analysis"): from one large pool of
samples, calibrate many random subsets of 30, 50, 100, 150 samples, and see
whether the corrections settle as the subsets grow. Next to the spread of
each size stands what the covariance predicts for that size: the RMS of the
standard deviations the subset fits report, ``s^2 (J^T J)^-1`` of each
subset. (For small sets this exceeds ``std_pool * sqrt(n_pool / n)``: the
inverse of a random design's ``J^T J`` is larger on average, by about
``n / (n - n_params - 1)``, than the inverse of its average.) Subsets
drawn from one pool share samples, so their spread is smaller than an
independent set's by the finite-population factor ``sqrt(1 - n / n_pool)``
(the seed's own caution: 10 sets of 200 from 500 "will become similar");
`SubsetRow.expected_spread` applies it, and a warning names sizes that are
too large a share of the pool.

Every subset fit starts from the pool's solution and keeps the pool's
outlier decisions, so it converges in two or three Gauss-Newton iterations
to the same minimum that a start from the nominal profile reaches.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ..calibration import CalibrationResult, calibrate
from ..errors import FitError
from ..model import Parameter, ParameterKind, SystemModel, actuators_from_samples
from ..solver import identify

if TYPE_CHECKING:
    from ..profile import Profile
    from ..samples import SampleSet

DEFAULT_SIZES = (30, 50, 100, 150)
DEFAULT_REPEATS = 10
#: Subsets above this share of the pool are too alike to be independent.
MAX_INDEPENDENT_SHARE = 0.2


@dataclass(frozen=True, eq=False)
class SubsetRow:
    """Statistics of the corrections of all subsets of one size.

    Attributes
    ----------
    size : int
    fits : int
        Subset calibrations that succeeded (of `repeats`).
    repeats : int
    mean, std, min, max : ndarray, shape (n_params,)
        Of the corrections (rad, m, 1/m); ``std`` with ``ddof=1``.
    predicted_std : ndarray, shape (n_params,)
        What the covariance predicts for an independent set of `size`: the
        RMS of the subset fits' own standard deviations.
    expected_spread : ndarray, shape (n_params,)
        `predicted_std` times the finite-population factor of this pool.
    share : float
        ``size / pool_size``.
    """

    size: int
    fits: int
    repeats: int
    mean: NDArray[np.float64]
    std: NDArray[np.float64]
    min: NDArray[np.float64]
    max: NDArray[np.float64]
    predicted_std: NDArray[np.float64]
    expected_spread: NDArray[np.float64]
    share: float

    def ratio(self) -> NDArray[np.float64]:
        """Observed spread over expected spread, shape (n_params,); nan where 0."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(self.expected_spread > 0, self.std / self.expected_spread, np.nan)


@dataclass(frozen=True, eq=False)
class Bootstrap:
    """Percentile bootstrap confidence intervals of the joint offsets.

    Attributes
    ----------
    joints : tuple of int
    resamples : int
    confidence : float
    low, high : ndarray, shape (n_joints,)
        Interval of each actuator offset, rad.
    low_counts, high_counts : ndarray, shape (n_joints,)
        The same interval as new zero-reference counts (ordered low < high).
    std : ndarray, shape (n_joints,)
        Standard deviation of the bootstrap offsets, rad.
    """

    joints: tuple[int, ...]
    resamples: int
    confidence: float
    low: NDArray[np.float64]
    high: NDArray[np.float64]
    low_counts: NDArray[np.float64]
    high_counts: NDArray[np.float64]
    std: NDArray[np.float64]

    def to_dict(self) -> dict[str, Any]:
        return {
            "resamples": self.resamples,
            "confidence": self.confidence,
            "joints": [
                {
                    "joint": j,
                    "low_mrad": self.low[i] * 1e3,
                    "high_mrad": self.high[i] * 1e3,
                    "std_mrad": self.std[i] * 1e3,
                    "zero_counts_low": self.low_counts[i],
                    "zero_counts_high": self.high_counts[i],
                }
                for i, j in enumerate(self.joints)
            ],
        }


@dataclass(frozen=True, eq=False)
class SubsetAnalysis:
    """The subset analysis of one pool.

    Attributes
    ----------
    parameters : tuple of Parameter
        The calibration's parameters, shape (n_params,).
    joints : tuple of int
    pool_size : int
        Samples of the pool in use (outliers of the pool's fit excluded).
    pool_corrections, pool_std : ndarray, shape (n_params,)
        The pool's own calibration.
    rows : list of SubsetRow
    bootstrap : Bootstrap or None
    warnings : list of str
    """

    parameters: tuple[Parameter, ...]
    joints: tuple[int, ...]
    pool_size: int
    pool_corrections: NDArray[np.float64]
    pool_std: NDArray[np.float64]
    rows: list[SubsetRow]
    bootstrap: Bootstrap | None = None
    warnings: list[str] = field(default_factory=list)

    @property
    def names(self) -> tuple[str, ...]:
        """Parameter names, shape (n_params,)."""
        return tuple(p.name for p in self.parameters)

    def row(self, size: int) -> SubsetRow:
        """The row of subsets of `size` samples."""
        return next(r for r in self.rows if r.size == size)

    def _joint_index(self) -> list[int]:
        return [p.index for p in self.parameters if p.kind is ParameterKind.JOINT_OFFSET]

    def joint_spread_by_size(self) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
        """What a plot of spread against subset size needs.

        Returns
        -------
        sizes : ndarray, shape (n_sizes,)
        std, predicted_std : ndarray, shape (n_sizes, n_joints)
            Of the joint offsets, rad.
        """
        index = self._joint_index()
        k = len(index)
        return (np.array([r.size for r in self.rows]), np.array([r.std[index] for r in self.rows]).reshape(-1, k),
                np.array([r.predicted_std[index] for r in self.rows]).reshape(-1, k))

    def to_dict(self) -> dict[str, Any]:
        def per_param(row: SubsetRow) -> list[dict[str, Any]]:
            return [
                {
                    "name": p.name,
                    "kind": p.kind.key,
                    "mean": float(row.mean[p.index]),
                    "std": float(row.std[p.index]),
                    "min": float(row.min[p.index]),
                    "max": float(row.max[p.index]),
                    "predicted_std": float(row.predicted_std[p.index]),
                    "expected_spread": float(row.expected_spread[p.index]),
                }
                for p in self.parameters
            ]

        return {
            "pool_size": self.pool_size,
            "joints": list(self.joints),
            "units": "corrections in rad (joints, phi), m (sensor origin), 1/m (planes)",
            "pool": [
                {"name": p.name, "correction": float(self.pool_corrections[p.index]),
                 "std": float(self.pool_std[p.index])}
                for p in self.parameters
            ],
            "sizes": [
                {"size": r.size, "repeats": r.repeats, "fits": r.fits, "share": r.share, "parameters": per_param(r)}
                for r in self.rows
            ],
            "bootstrap": None if self.bootstrap is None else self.bootstrap.to_dict(),
            "warnings": list(self.warnings),
        }

    def joint_table_lines(self) -> list[str]:
        """The joint offsets' table: one line per size and joint, mrad."""
        lines = [f"{'size':>5}{'joint':>7}{'mean':>10}{'std':>9}{'min':>10}{'max':>10}"
                 f"{'pred. std':>11}{'exp. spread':>13}"]
        for r in self.rows:
            for i, j in zip(self._joint_index(), self.joints):
                lines.append(f"{r.size:>5}{'q' + str(j):>7}{r.mean[i] * 1e3:>10.4f}{r.std[i] * 1e3:>9.4f}"
                             f"{r.min[i] * 1e3:>10.4f}{r.max[i] * 1e3:>10.4f}{r.predicted_std[i] * 1e3:>11.4f}"
                             f"{r.expected_spread[i] * 1e3:>13.4f}")
        return lines


class _Pool:
    """The pool's samples in the solver's form, fitted once."""

    def __init__(self, profile: Profile, samples: SampleSet, joints: Sequence[int] | None,
                 result: CalibrationResult | None) -> None:
        self.result = result if result is not None else calibrate(profile, samples, joints)
        if not self.result.success:
            raise FitError(f"{samples.path or 'samples'}: the pool's calibration failed ({self.result.reason})")
        used = self.result.used
        self.model = SystemModel.from_profile(profile, self.result.joints)
        self.actuators = actuators_from_samples(samples, profile)[used]
        self.distances = samples.distances[used]
        self.planes = samples.planes[used]
        self.size = int(used.sum())
        # The subsets keep the pool's outlier decisions.
        self.options = replace(self.result.options, eliminate_outliers=False)

    def fit(self, index: NDArray[np.intp]) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
        """Calibration on the pool samples at `index` (n,).

        Returns
        -------
        corrections, std : ndarray, shape (n_params,)
            Or None when the fit failed.
        """
        r = self.result
        fit = identify(self.model, r.parameters, self.actuators[index], self.distances[index],
                       self.planes[index], self.options)
        return (fit.parameters - r.initial, fit.std) if fit.success else None


def subset_analysis(profile: Profile, samples: SampleSet, sizes: Iterable[int] = DEFAULT_SIZES,
                    repeats: int = DEFAULT_REPEATS, rng: np.random.Generator | None = None,
                    joints: Sequence[int] | None = None, bootstrap: int = 0, confidence: float = 0.95,
                    result: CalibrationResult | None = None,
                    progress: Callable[[int, int], None] | None = None) -> SubsetAnalysis:
    """Calibrate random subsets of a pool of samples (seed 9.3).

    Parameters
    ----------
    profile : Profile
    samples : SampleSet
        The pool.
    sizes : iterable of int
        Subset sizes.
    repeats : int
        Subsets per size.
    rng : numpy.random.Generator, optional
        Default: seeded with 0, so that a report can be reproduced.
    joints : sequence of int, optional
    bootstrap : int
        Bootstrap resamples of the whole pool (0 for none).
    confidence : float
        Of the bootstrap intervals.
    result : CalibrationResult, optional
        The pool's calibration, when already done; the subsets are fitted
        with its solver options (outlier elimination off).
    progress : callable(done, total), optional
        Called after each calibration (for a progress bar in a worker).

    Returns
    -------
    SubsetAnalysis

    Raises
    ------
    FitError
        When the pool's calibration failed, or every bootstrap calibration did.
    """
    rng = np.random.default_rng(0) if rng is None else rng
    pool = _Pool(profile, samples, joints, result)
    r = pool.result
    n_free = int(r.free.sum())
    warnings, rows = [], []
    usable = []
    for size in sorted({int(s) for s in sizes}):
        if size > pool.size:
            warnings.append(f"subset size {size} is larger than the pool of {pool.size} samples; skipped")
        elif size <= n_free:
            warnings.append(f"subset size {size} cannot determine {n_free} parameters; skipped")
        else:
            usable.append(size)
    total = len(usable) * repeats + bootstrap
    done = 0

    def tick() -> None:
        nonlocal done
        done += 1
        if progress is not None:
            progress(done, total)

    for size in usable:
        share = size / pool.size
        if share > MAX_INDEPENDENT_SHARE:
            warnings.append(
                f"subsets of {size} are {share:.0%} of the pool of {pool.size} samples: they overlap, so their "
                f"spread understates an independent set's by a factor {np.sqrt(1 - share):.2f} (seed 9.3); "
                f"a pool of {int(np.ceil(size / MAX_INDEPENDENT_SHARE))} samples or more avoids it"
            )
        fits = []
        for _ in range(repeats):
            fits.append(pool.fit(rng.choice(pool.size, size, replace=False)))
            tick()
        good_fits = [f for f in fits if f is not None]
        good = np.array([f[0] for f in good_fits]).reshape(-1, len(r.names))
        if len(good) < 2:
            warnings.append(f"subset size {size}: fewer than two calibrations succeeded; skipped")
            continue
        if len(good) < repeats:
            warnings.append(f"subset size {size}: {repeats - len(good)} of {repeats} calibrations failed")
        predicted = np.sqrt(np.mean(np.array([f[1] for f in good_fits]) ** 2, axis=0))
        rows.append(SubsetRow(
            size=size, fits=len(good), repeats=repeats, mean=good.mean(axis=0), std=good.std(axis=0, ddof=1),
            min=good.min(axis=0), max=good.max(axis=0), predicted_std=predicted,
            expected_spread=predicted * np.sqrt(1 - share), share=share,
        ))
    return SubsetAnalysis(
        parameters=r.layout.parameters, joints=tuple(r.joints), pool_size=pool.size, pool_corrections=r.corrections,
        pool_std=r.std, rows=rows, warnings=warnings,
        bootstrap=_bootstrap(profile, pool, bootstrap, confidence, rng, tick) if bootstrap else None,
    )


def _bootstrap(profile: Profile, pool: _Pool, resamples: int, confidence: float, rng: np.random.Generator,
               tick: Callable[[], None]) -> Bootstrap:
    """Percentile intervals from fits of the pool resampled with replacement."""
    layout = pool.model.layout
    offsets_of = layout.mask(ParameterKind.JOINT_OFFSET)
    fits = []
    for _ in range(resamples):
        fits.append(pool.fit(rng.integers(0, pool.size, pool.size)))
        tick()
    offsets = np.array([f[0][offsets_of] for f in fits if f is not None]).reshape(-1, layout.n_joints)
    if len(offsets) < 2:
        raise FitError("the bootstrap calibrations failed; check the pool's calibration")
    tail = (1 - confidence) / 2 * 100
    low, high = np.percentile(offsets, [tail, 100 - tail], axis=0)
    joints = layout.joints
    gains = profile.gain[[j - 1 for j in joints]]
    zero = profile.zero[[j - 1 for j in joints]]
    counts = np.sort(np.stack([zero - gains * low, zero - gains * high]), axis=0)
    return Bootstrap(tuple(joints), len(offsets), confidence, low, high, counts[0], counts[1],
                     offsets.std(axis=0, ddof=1))
