"""The hidden truth of a cell: what its profile does not know.

The joints' true zero references, the true sensor mount and the true plates,
on the profile's robot (DH, gains and coupling are taken as exact). The
simulated cell draws one (`planecal_core.sim.make_truth`) and measures with
it; validation on a simulated cell compares a calibration with it.

One JSON form is written (`save_truth`, `CellTruth.to_dict`)::

    {"format": "planecal-truth", "version": 1, "seed": 7,
     "encoder_zero": [6], "sensor_origin": [3], "sensor_phi": [2],
     "planes": [{"point": [3], "normal": [3], "x_axis": [3], "size": [2], "n_tilde": [3]}, ...]}

(``n_tilde`` repeats what point and normal say, for readers that want the
model's plane vector; keys whose value is not known are left out). Two older
forms are read as well: ``examples/mc70_truth.json``'s ::

    {"encoder_zero_counts": [6], "sensor_origin": [3], "sensor_phi": [2], "n_tildes": [[3], ...]}

whose planes are unbounded, their normals pointing away from the base
origin, and the simulator's first one, the written form without
``format`` and ``version`` but with ``offsets`` (the same as
``encoder_zero`` says, and ignored).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .encoder import joints_from_counts
from .errors import InputError
from .files import atomic_write, dumps_json
from .kinematics import flange2base_transforms
from .measurement import MeasurementKind
from .model import ParameterLayout, SystemModel, actuators_from_counts, beams_from_joints
from .plane import Plate, point_normal_from_n_tilde
from .profile import PlateTable
from .schema import (
    INVALID,
    Key,
    Kind,
    Problems,
    Record,
    key,
    nonnegative,
    nonzero,
    parse_record,
    parse_value,
    record_table,
    sections,
)
from .sensor import beam_from_phi

if TYPE_CHECKING:
    from .profile import Profile

FORMAT = "planecal-truth"
VERSION = 1
#: How closely a truth file's n_tilde must agree with its point and normal (relative).
N_TILDE_TOLERANCE = 1e-9


def _nonzero_rows(v: NDArray[np.float64]) -> str | None:
    return None if np.all(np.linalg.norm(v, axis=1) > 0) else "expected non-zero plane vectors"


#: The older example form's planes: plane vectors only.
_N_TILDES = Key(Kind.ARRAY, (None, 3), check=_nonzero_rows)
_N_TILDE = Key(Kind.ARRAY, (3,), check=nonzero)


@dataclass(frozen=True)
class CellTruth(Record):
    """What a cell really is. Arrays are stored read-only.

    Attributes
    ----------
    encoder_zero : ndarray, shape (6,)
        True zero-reference counts.
    sensor_origin : ndarray, shape (3,) or None
        True beam origin, flange frame, m (a laser's).
    sensor_phi : ndarray, shape (2,) or None
        True beam angles, rad (a laser's).
    sensor_tip : ndarray, shape (3,) or None
        True probe tip, flange frame, m (a probe's).
    plates : tuple of Plate
        True plates, base frame, in the profile's order.
    seed : int or None
        What the simulator drew it from.
    """

    encoder_zero: NDArray[np.float64] = key(Kind.ARRAY, (6,), aliases=("encoder_zero_counts",))
    # Positional (code builds a laser's truth by position), but a probe's truth has neither.
    sensor_origin: NDArray[np.float64] = key(Kind.ARRAY, (3,), default=None, positional=True)
    sensor_phi: NDArray[np.float64] = key(Kind.ARRAY, (2,), default=None, positional=True)
    plates: tuple[Plate, ...] = sections(PlateTable, name="planes", model=Plate)
    seed: int | None = key(Kind.INTEGER, default=None, check=nonnegative)
    sensor_tip: NDArray[np.float64] | None = key(Kind.ARRAY, (3,), default=None)

    def sensor_vector(self, kind: MeasurementKind) -> NDArray[np.float64]:
        """The true sensor parameters of a kind (`MeasurementKind.fields`), shape (kind.n_sensor,).

        Raises
        ------
        InputError
            The truth does not hold them (a laser's truth for a probe's profile).
        """
        missing = [f"sensor_{name}" for name, _ in kind.fields if getattr(self, f"sensor_{name}") is None]
        if missing:
            raise InputError(f"truth: {', '.join(missing)}: missing (the {kind.key} sensor's)")
        return np.concatenate([getattr(self, f"sensor_{name}") for name, _ in kind.fields])

    @property
    def n_tildes(self) -> NDArray[np.float64]:
        """True plane vectors, shape (n_planes, 3), 1/m."""
        return np.array([plate.n_tilde for plate in self.plates])

    def offsets(self, profile: Profile) -> NDArray[np.float64]:
        """True actuator offsets against the profile's zero, shape (6,), rad (seed 6.3).

        In the model's convention ``q = C ((counts - zero) / gain + offsets)``.
        """
        return (profile.zero - self.encoder_zero) / profile.gain

    def parameters(self, profile: Profile) -> tuple[NDArray[np.float64], ParameterLayout]:
        """The true parameter vector with all six joints, and its layout.

        Returns
        -------
        x : ndarray, shape (6 + 5 + 3 * n_planes,)
        layout : ParameterLayout
        """
        layout = ParameterLayout((1, 2, 3, 4, 5, 6), len(self.plates), profile.measurement_kind)
        sensor = self.sensor_vector(layout.kind)
        return layout.pack(self.offsets(profile), sensor[:3], sensor[3:], self.n_tildes), layout

    def joints(self, profile: Profile, counts: ArrayLike) -> NDArray[np.float64]:
        """True joint angles of encoder readings.

        Parameters
        ----------
        counts : array-like, shape (n, 6) or (6,)

        Returns
        -------
        ndarray, the shape of `counts`
            rad.
        """
        return joints_from_counts(counts, self.encoder_zero, profile.gain, profile.coupling)

    def flange_positions(self, profile: Profile, counts: ArrayLike) -> NDArray[np.float64]:
        """True flange positions of encoder readings, shape (n, 3), m.

        Parameters
        ----------
        counts : array-like, shape (n, 6)
        """
        return flange2base_transforms(profile.dh, self.joints(profile, np.atleast_2d(counts)))[:, :3, 3]

    def beams(self, profile: Profile, counts: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """True beam origins and directions in the base frame.

        Parameters
        ----------
        counts : array-like, shape (n, 6)

        Returns
        -------
        origins, directions : ndarray, shape (n, 3)
        """
        return beams_from_joints(profile.dh, self.joints(profile, np.atleast_2d(counts)), self.sensor_origin,
                                 beam_from_phi(self.sensor_phi))

    def distances(self, profile: Profile, counts: ArrayLike, planes: ArrayLike,
                  rng: np.random.Generator | None = None, noise: float = 0.0) -> NDArray[np.float64]:
        """True laser readings on the cell's planes (seed eq. 6.14), m.

        The planes are unbounded here: a reading off a plate's edge is still
        its plane's distance.

        Parameters
        ----------
        counts : array-like, shape (n, 6)
        planes : array-like, shape (n,), int
            0-based plane of each reading.
        rng : numpy.random.Generator, optional
            Needed when `noise` > 0.
        noise : float
            Standard deviation of the reading, m.

        Returns
        -------
        ndarray, shape (n,)
        """
        x, layout = self.parameters(profile)
        model = SystemModel.of(profile.dh, profile.coupling, layout, profile.base)
        actuators = actuators_from_counts(counts, profile.zero, profile.gain)
        d = model.distances(x, actuators, np.asarray(planes))
        if noise > 0:
            assert rng is not None, "noisy readings need an rng"
            d = d + rng.normal(0.0, noise, len(d))
        return d

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of the written form (see the module docstring)."""
        data = {"format": FORMAT, "version": VERSION, **record_table(self)}
        for table, plate in zip(data["planes"], self.plates, strict=True):
            table["n_tilde"] = plate.n_tilde.tolist()
        return data


def _upgrade(data: dict[str, Any], problems: Problems) -> dict[str, Any]:
    """The written form's keys of a document in any form (n_tilde checks aside)."""
    data = dict(data)
    if "format" not in data:
        # The older forms: the simulator's repeated the offsets, the example's has plane vectors only.
        data.pop("offsets", None)
        if "n_tildes" in data:
            n_tildes = parse_value(_N_TILDES, "n_tildes", data.pop("n_tildes"), problems)
            if n_tildes is not INVALID:
                data["planes"] = [dict(zip(("point", "normal"), (v.tolist() for v in point_normal_from_n_tilde(n))))
                                  for n in n_tildes]
        return data
    form = data.pop("format")
    if form != FORMAT:
        problems.add("format", f"expected {FORMAT!r}, got {form!r}")
    version = data.pop("version", None)
    if version != VERSION:
        problems.add("version", f"expected {VERSION}, got {version!r}")
    return data


def truth_from_dict(data: object, source: str = "<truth>") -> CellTruth:
    """Validate a truth document in any of its forms (see the module docstring).

    Parameters
    ----------
    data : dict
        As parsed from JSON.
    source : str
        Name used in error messages.

    Returns
    -------
    CellTruth

    Raises
    ------
    InputError
        Naming every key that is missing or malformed.
    """
    if not isinstance(data, dict):
        raise InputError(f"{source}: expected a JSON object, got {type(data).__name__}")
    problems = Problems(source)
    data = _upgrade(data, problems)
    problems.raise_if_any()
    # Each plane may repeat its n_tilde: it is checked, not read.
    given = []
    if isinstance(data.get("planes"), list):
        data["planes"] = [dict(t) if isinstance(t, dict) else t for t in data["planes"]]
        given = [t.pop("n_tilde", None) if isinstance(t, dict) else None for t in data["planes"]]
    truth = parse_record(CellTruth, data, problems)
    whole = [all(data.get(f"sensor_{name}") is not None for name, _ in kind.fields) for kind in MeasurementKind]
    if not any(whole):
        # A laser's (or else a probe's) sensor, whole: say what a laser's lacks.
        for name, _ in MeasurementKind.LASER.fields:
            if data.get(f"sensor_{name}") is None:
                problems.add(f"sensor_{name}", "missing")
    problems.raise_if_any()
    for i, (plate, n_tilde) in enumerate(zip(truth.plates, given)):
        unusable = plate.problems()
        for name, message in unusable:
            problems.add(f"planes[{i}]" + (f".{name}" if name else ""), message)
        if n_tilde is None or unusable:
            continue
        where = f"planes[{i}].n_tilde"
        n_tilde = parse_value(_N_TILDE, where, n_tilde, problems)
        if n_tilde is not INVALID and not np.allclose(n_tilde, plate.n_tilde, rtol=N_TILDE_TOLERANCE, atol=0.0):
            problems.add(where, f"expected the plane of point and normal, {plate.n_tilde.tolist()}, "
                                f"got {n_tilde.tolist()}")
    problems.raise_if_any()
    return truth


def load_truth(path: str | Path) -> CellTruth:
    """Load a cell's truth JSON (``planecal simulate --truth``'s, or ``examples/mc70_truth.json``).

    Raises
    ------
    InputError
        When the file cannot be read, is not JSON or breaks the schema.
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise InputError(f"{path}: cannot read truth file: {exc.strerror or exc}") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"{path}: not a JSON truth file: {exc}") from None
    except RecursionError:
        # The JSON parser recurses once per level.
        raise InputError(f"{path}: not a truth file: arrays or objects nested too deep") from None
    return truth_from_dict(data, str(path))


def save_truth(truth: CellTruth, path: str | Path, overwrite: bool = False) -> None:
    """Write a truth in the current JSON form (`planecal_core.files.atomic_write`).

    Parameters
    ----------
    truth : CellTruth
    path : str or Path
    overwrite : bool
        Replace an existing file; without it an existing file is an error.

    Raises
    ------
    InputError
        When the file exists (and `overwrite` is False) or cannot be written.
    """
    atomic_write(path, dumps_json(truth.to_dict()) + "\n", what="truth", overwrite=overwrite)


def check_truth(truth: CellTruth, profile: Profile, source: str = "truth") -> None:
    """Raise InputError when the truth's planes do not match the profile's.

    Parameters
    ----------
    truth : CellTruth
    profile : Profile
    source : str
        The truth's name, first in the message.
    """
    if len(truth.plates) != len(profile.planes):
        raise InputError(f"{source}: planes: the truth has {len(truth.plates)} plane(s), "
                         f"the profile has {len(profile.planes)}")
