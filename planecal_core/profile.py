"""Robot and cell profiles: TOML files, validated at load, frozen in memory.

The schema of ``[robot]``, ``[encoder]``, ``[sensor]``, ``[[plane]]`` and
``[calibration]`` is a contract shared with other tools (see
``docs/model.md``); ``[sampling]``, ``[connection]`` and ``[collision]`` are
optional. Each section is a frozen dataclass whose fields carry their key's
schema (`planecal_core.schema`), so the parser and the writer are the same
for every section and a section or key that no field names is an error.
Files hold metres and radians except where a key's name says otherwise
(``joint_limits_deg``, ``range_mm``); the model holds metres and radians
(``profile.robot.joint_limits``, ``profile.sensor.range``).

Every number is finite and within its key's declared range (ports, counts,
positive sizes and sigmas); the coupling is judged by its condition number.
A file with more than `MAX_PLANES` ``[[plane]]`` tables or with values
nested more than `MAX_NESTING` deep is refused, by line and key, before
the TOML parser reads it (`too_large`).
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Generic, TypeVar, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import InputError
from .files import atomic_write
from .measurement import MeasurementKind
from .plane import Plate
from .schema import (
    DEGREES,
    INVALID,
    MILLIMETRES,
    UNIT_VECTOR,
    Kind,
    Problems,
    Range,
    Record,
    key,
    nonnegative,
    nonzero,
    one_line,
    parse_record,
    port,
    positive,
    record_table,
    section,
    sections,
)
from .transforms import transform_from_xyz_rpy

T = TypeVar("T")

#: The most ``[[plane]]`` tables a profile may hold.
MAX_PLANES = 100
#: The largest condition number of a coupling matrix (an exact one is near 1).
MAX_COUPLING_CONDITION = 1e6
#: How deep arrays and tables may nest in a profile (the deepest key, ``coupling``, needs 2).
MAX_NESTING = 100
#: Encoder counts are 32-bit signed numbers.
COUNTS = Range(-2**31, 2**31 - 1)
#: Loop counts and buffer sizes: positive, and small enough that a run ends.
CYCLES = Range(1, 1_000_000)


def _joint_list(v: tuple[int, ...]) -> str | None:
    if len(set(v)) != len(v):
        return "expected each joint once"
    if any(j < 1 or j > 6 for j in v):
        return "expected joint numbers from 1 to 6"
    return None


def _nonzero_entries(v: NDArray[np.float64]) -> str | None:
    return None if np.all(v != 0) else "expected non-zero gains"


def _ordered_pairs(v: NDArray[np.float64]) -> str | None:
    return None if np.all(v[..., 0] < v[..., 1]) else "expected [min, max] with min < max"


def _invertible(v: NDArray[np.float64]) -> str | None:
    # The condition number, not the determinant: 1e-3 times the identity is a fine (scaled) coupling.
    condition = float(np.linalg.cond(v))
    if condition <= MAX_COUPLING_CONDITION:
        return None
    return (f"expected an invertible 6x6 matrix, its condition number is {condition:.3g} "
            f"(at most {MAX_COUPLING_CONDITION:g})")


def _positive_range(v: NDArray[np.float64]) -> str | None:
    return positive(v) or _ordered_pairs(v)


def _boxes(v: NDArray[np.float64]) -> str | None:
    return None if np.all(v[0] < v[1]) else "expected a box [[min x, y, z], [max x, y, z]] with min < max"


@dataclass(frozen=True, kw_only=True)
class PlateTable(Record):
    """A ``[[plane]]`` table of a profile (and a plane of a truth file): the document's side of a `Plate`.

    Its fields are the plate's; the profile holds `Plate` objects built
    from them, so the model's plate knows no file format.

    Attributes
    ----------
    normal : ndarray, shape (3,)
        Any non-zero normal in the document, the unit normal here.
    point : ndarray, shape (3,)
        m.
    name : str
    x_axis : ndarray, shape (3,) or None
    size : ndarray, shape (2,) or None
        m.
    """

    normal: NDArray[np.float64] = key(Kind.ARRAY, (3,), check=nonzero, convert=UNIT_VECTOR)
    point: NDArray[np.float64] = key(Kind.ARRAY, (3,))
    name: str = key(Kind.STRING, default="")
    x_axis: NDArray[np.float64] | None = key(Kind.ARRAY, (3,), default=None, check=nonzero)
    size: NDArray[np.float64] | None = key(Kind.ARRAY, (2,), default=None, check=positive)


@dataclass(frozen=True, kw_only=True)
class BaseTable(Record):
    """``[robot] base = { xyz = [x, y, z], rpy = [rx, ry, rz] }``: the robot's base frame in the world.

    The world is the frame the plates (and measured points) are given in.
    Fixed, not identified.

    Attributes
    ----------
    xyz : ndarray, shape (3,)
        The base origin in the world, m.
    rpy : ndarray, shape (3,)
        (rx, ry, rz), rad: the base's rotation is ``Rz(rz) Ry(ry) Rx(rx)``.
    """

    xyz: NDArray[np.float64] = key(Kind.ARRAY, (3,), default=[0.0, 0.0, 0.0])
    rpy: NDArray[np.float64] = key(Kind.ARRAY, (3,), default=[0.0, 0.0, 0.0])

    @property
    def transform(self) -> NDArray[np.float64]:
        """The base frame in the world, shape (4, 4) (`transforms.transform_from_xyz_rpy`)."""
        return transform_from_xyz_rpy(self.xyz, self.rpy)


@dataclass(frozen=True, kw_only=True)
class RobotSection(Record):
    """``[robot]``.

    Attributes
    ----------
    name : str
    dh : ndarray, shape (6, 4)
        Rows (d, a, alpha, theta), m and rad.
    joint_limits : ndarray, shape (6, 2)
        rad (``joint_limits_deg`` in the file).
    base : BaseTable or None
        The base frame in the world; None (left out): identity.
    """

    name: str = key(Kind.STRING)
    dh: NDArray[np.float64] = key(Kind.DH)
    joint_limits: NDArray[np.float64] = key(Kind.ARRAY, (6, 2), check=_ordered_pairs, name="joint_limits_deg",
                                            convert=DEGREES)
    base: BaseTable | None = section(BaseTable, absent_none=True)


@dataclass(frozen=True, kw_only=True)
class EncoderSection(Record):
    """``[encoder]``.

    Attributes
    ----------
    gain : ndarray, shape (6,)
        Counts per rad.
    zero : ndarray, shape (6,)
        Counts at the zero reference.
    coupling : ndarray, shape (6, 6)
        Identity when the file has none.
    """

    gain: NDArray[np.float64] = key(Kind.ARRAY, (6,), check=_nonzero_entries)
    zero: NDArray[np.float64] = key(Kind.ARRAY, (6,), check=COUNTS)
    coupling: NDArray[np.float64] = key(Kind.ARRAY, (6, 6), default=np.eye(6).tolist(), check=_invertible)


def _sensor_kind(v: str) -> str | None:
    keys = [kind.key for kind in MeasurementKind]
    return None if v in keys else f"expected one of {', '.join(repr(k) for k in keys)}"


@dataclass(frozen=True, kw_only=True)
class SensorSection(Record):
    """``[sensor]``.

    Which of `origin`, `phi` and `tip` a profile holds is its `kind`'s
    (`MeasurementKind.fields`): a laser's origin and angles, a probe's tip.

    Attributes
    ----------
    kind : str or None
        ``laser`` (None: left out) or ``probe`` (`measurement_kind`).
    origin : ndarray, shape (3,) or None
        Beam origin, m, flange frame.
    phi : ndarray, shape (2,) or None
        Beam angles, rad.
    tip : ndarray, shape (3,) or None
        The probe's tip (the centre of its ball), m, flange frame.
    range : ndarray, shape (2,)
        Measuring range, m (``range_mm`` in the file).
    head_box, adapter_box : ndarray, shape (2, 3) or None
        Boxes [[min], [max]] of the sensor head and its flange adapter in the
        flange frame, m, for the collision check.
    """

    # None (left out, and not written back) is a laser: the profiles before the key say nothing.
    kind: str | None = key(Kind.STRING, default=None, check=_sensor_kind)
    origin: NDArray[np.float64] = key(Kind.ARRAY, (3,), default=None)
    phi: NDArray[np.float64] = key(Kind.ARRAY, (2,), default=None)
    tip: NDArray[np.float64] | None = key(Kind.ARRAY, (3,), default=None)
    range: NDArray[np.float64] = key(Kind.ARRAY, (2,), default=[65.0, 95.0], check=_positive_range, name="range_mm",
                                     convert=MILLIMETRES)
    head_box: NDArray[np.float64] | None = key(Kind.ARRAY, (2, 3), default=None, check=_boxes)
    adapter_box: NDArray[np.float64] | None = key(Kind.ARRAY, (2, 3), default=None, check=_boxes)

    @property
    def measurement_kind(self) -> MeasurementKind:
        return MeasurementKind.LASER if self.kind is None else MeasurementKind.of_key(self.kind)

    @property
    def vector(self) -> NDArray[np.float64]:
        """The kind's sensor parameters, as the model's vector holds them, shape (kind.n_sensor,)."""
        return np.concatenate([getattr(self, name) for name, _ in self.measurement_kind.fields])

    def with_vector(self, vector: ArrayLike) -> SensorSection:
        """The section with the kind's sensor parameters set from `vector` (shape (kind.n_sensor,))."""
        vector = np.asarray(vector, dtype=float)
        values: dict[str, Any] = {}
        start = 0
        for name, n in self.measurement_kind.fields:
            values[name], start = vector[start : start + n], start + n
        return replace(self, **values)

    def problems(self) -> list[tuple[str, str]]:
        """The kind's keys left out and other kinds' keys given, as (key, message) pairs."""
        kind = self.measurement_kind
        own = {name for name, _ in kind.fields}
        others = {name for other in MeasurementKind for name, _ in other.fields} - own
        return ([(name, f"missing (a {kind.key} sensor's)") for name in sorted(own) if getattr(self, name) is None]
                + [(name, f"not a key of a {kind.key} sensor") for name in sorted(others)
                   if getattr(self, name) is not None])


@dataclass(frozen=True, kw_only=True)
class CalibrationSection(Record):
    """``[calibration]``: what is calibrated and the solver's defaults.

    Attributes
    ----------
    joints : tuple of int
        1-based joints whose zero offsets are calibrated.
    max_iterations : int
    improvement_limit : float
    outlier_sigma : float
    eliminate_outliers : bool
    max_std_counts : float
        A calibrated joint whose zero reference has a larger standard
        deviation (counts) fails the result (`planecal_core.quality`).
    """

    joints: tuple[int, ...] = key(Kind.INTEGERS, (None,), default=[2, 3, 4, 5], check=_joint_list)
    max_iterations: int = key(Kind.INTEGER, default=50, check=CYCLES)
    improvement_limit: float = key(Kind.NUMBER, default=1e-10, check=nonnegative)
    outlier_sigma: float = key(Kind.NUMBER, default=4.0, check=positive)
    eliminate_outliers: bool = key(Kind.BOOLEAN, default=True)
    max_std_counts: float = key(Kind.NUMBER, default=100.0, check=positive)


@dataclass(frozen=True, kw_only=True)
class SamplingSection(Record):
    """``[sampling]``: the sampling run (seed 7.1.2, 7.1.3).

    Attributes
    ----------
    calibration_position_deg : ndarray, shape (6,) or None
        Joints of "to calibration position", degrees.
    cone_deg : float
    dwell_cycles : int
    distance_margin_mm, edge_margin_mm, stable_spread_mm : float
    buffer_size, max_out_of_range : int
    """

    calibration_position_deg: NDArray[np.float64] | None = key(Kind.ARRAY, (6,), default=None)
    cone_deg: float = key(Kind.NUMBER, default=30.0, check=Range(0, 90, high_open=True))
    dwell_cycles: int = key(Kind.INTEGER, default=5, check=CYCLES)
    distance_margin_mm: float = key(Kind.NUMBER, default=5.0, check=nonnegative)
    edge_margin_mm: float = key(Kind.NUMBER, default=20.0, check=nonnegative)
    stable_spread_mm: float = key(Kind.NUMBER, default=0.005, check=positive)
    buffer_size: int = key(Kind.INTEGER, default=100, check=CYCLES)
    max_out_of_range: int = key(Kind.INTEGER, default=400, check=CYCLES)


@dataclass(frozen=True, kw_only=True)
class ConnectionSection(Record):
    """``[connection]``: where the real devices are (seed appendix C, 7.1.3)."""

    rt_host: str = key(Kind.STRING, default="")
    rt_port: int = key(Kind.INTEGER, default=5555, check=port)
    local_port: int = key(Kind.INTEGER, default=5556, check=port)
    laser_port: str = key(Kind.STRING, default="")
    laser_baud: int = key(Kind.INTEGER, default=115200, check=Range(1, 10_000_000))


@dataclass(frozen=True, kw_only=True)
class CollisionSection(Record):
    """``[collision]``: the collision check of every sampling path (seed 9.3).

    Attributes
    ----------
    enabled : bool
    floor_z : float
        m, base frame.
    table_box : ndarray, shape (2, 3) or None
        [[min], [max]], m, base frame.
    plate_thickness, margin : float
        m.
    """

    enabled: bool = key(Kind.BOOLEAN, default=True)
    floor_z: float = key(Kind.NUMBER, default=0.0)
    table_box: NDArray[np.float64] | None = key(Kind.ARRAY, (2, 3), default=None, check=_boxes)
    plate_thickness: float = key(Kind.NUMBER, default=0.01, check=positive)
    margin: float = key(Kind.NUMBER, default=0.005, check=nonnegative)


@dataclass(frozen=True, kw_only=True)
class ProvenanceSection(Record):
    """``[provenance]``: where a calibrated profile's values come from (written by ``planecal calibrate``).

    Attributes
    ----------
    samples : str
        The sample file calibrated.
    samples_sha256 : str
        Its SHA-256, hex.
    date : str
        When it was calibrated, UTC, ISO 8601.
    planecal_version : str
    rms_mm : float or None
        Residual rms of the fit, mm.
    joints : tuple of int or None
        The calibrated joints with a standard deviation ...
    std_counts : ndarray, shape (n,), or None
        ... and the standard deviation of each one's zero reference, counts.
    quality : str
        ``ok``, ``warnings`` or ``failed`` (saved with ``--force``).
    joint_unit : str
        What the sample file's joints were: ``counts``, ``deg`` or ``rad``
        (`planecal_core.samples.JointUnit`); "" for a profile saved before
        the key was written. From angles, the zero references were moved by
        the offsets through the encoder gain.
    """

    samples: str = key(Kind.STRING, default="")
    samples_sha256: str = key(Kind.STRING, default="")
    date: str = key(Kind.STRING, default="")
    planecal_version: str = key(Kind.STRING, default="")
    rms_mm: float | None = key(Kind.NUMBER, default=None)
    joints: tuple[int, ...] | None = key(Kind.INTEGERS, (None,), default=None, check=_joint_list)
    std_counts: NDArray[np.float64] | None = key(Kind.ARRAY, (None,), default=None)
    quality: str = key(Kind.STRING, default="")
    joint_unit: str = key(Kind.STRING, default="")


class _Forward(Generic[T]):
    """A read-only attribute of the profile that is a section's: ``profile.zero`` is ``profile.encoder.zero``."""

    def __init__(self, section: str, name: str) -> None:
        self.section = section
        self.name = name

    @overload
    def __get__(self, profile: None, owner: type) -> _Forward[T]: ...

    @overload
    def __get__(self, profile: Profile, owner: type) -> T: ...

    def __get__(self, profile: Profile | None, owner: type) -> T | _Forward[T]:
        return self if profile is None else getattr(getattr(profile, self.section), self.name)


@dataclass(frozen=True, kw_only=True)
class Profile(Record):
    """A robot, its encoders, the sensor mount and the plates of one cell.

    One attribute per section of the file (`planes` for its ``[[plane]]``
    tables). The model's values are also read-only attributes of the
    profile itself: `name`, `dh` (6, 4), `joint_limits` (6, 2) rad, `gain`,
    `zero` (6,), `coupling` (6, 6), `sensor_origin` (3,) m, `sensor_phi`
    (2,) rad, `sensor_range` (2,) m, `joints` (the calibration's) and
    `base` (4, 4), the robot's base frame in the world of the plates.
    Frozen: a changed profile is a new one (`with_calibration`,
    ``dataclasses.replace``).

    Attributes
    ----------
    robot : RobotSection
    encoder : EncoderSection
    sensor : SensorSection
    planes : tuple of Plate
    calibration : CalibrationSection
    sampling : SamplingSection
    connection : ConnectionSection
    collision : CollisionSection
    provenance : ProvenanceSection
        Empty but for a calibrated profile saved by ``planecal calibrate``.
    path : Path or None
        The file it was loaded from.
    """

    robot: RobotSection = section(RobotSection)
    encoder: EncoderSection = section(EncoderSection)
    sensor: SensorSection = section(SensorSection)
    planes: tuple[Plate, ...] = sections(PlateTable, name="plane", limit=MAX_PLANES, model=Plate)
    calibration: CalibrationSection = section(CalibrationSection, required=False)
    sampling: SamplingSection = section(SamplingSection, required=False)
    connection: ConnectionSection = section(ConnectionSection, required=False)
    collision: CollisionSection = section(CollisionSection, required=False)
    provenance: ProvenanceSection = section(ProvenanceSection, required=False)
    path: Path | None = None

    name = _Forward[str]("robot", "name")
    dh = _Forward[NDArray[np.float64]]("robot", "dh")
    joint_limits = _Forward[NDArray[np.float64]]("robot", "joint_limits")
    gain = _Forward[NDArray[np.float64]]("encoder", "gain")
    zero = _Forward[NDArray[np.float64]]("encoder", "zero")
    coupling = _Forward[NDArray[np.float64]]("encoder", "coupling")
    sensor_origin = _Forward[NDArray[np.float64]]("sensor", "origin")
    sensor_phi = _Forward[NDArray[np.float64]]("sensor", "phi")
    sensor_range = _Forward[NDArray[np.float64]]("sensor", "range")
    joints = _Forward[tuple[int, ...]]("calibration", "joints")

    @property
    def measurement_kind(self) -> MeasurementKind:
        """What the sensor measures (``[sensor] kind``)."""
        return self.sensor.measurement_kind

    @property
    def base(self) -> NDArray[np.float64]:
        """The robot's base frame in the world, shape (4, 4): identity unless ``[robot] base`` says otherwise."""
        return np.eye(4) if self.robot.base is None else self.robot.base.transform

    def in_robot_base(self) -> Profile:
        """The same cell with the world moved onto the robot's base: plates in the base frame, the base identity.

        For what plans in joint space from the plates (poses, inverse
        kinematics, the collision check): they work in the robot's own frame.
        """
        if self.robot.base is None:
            return self
        world2base = np.linalg.inv(self.base).astype(np.float64)
        return replace(self, robot=replace(self.robot, base=None),
                       planes=tuple(plate.transformed(world2base) for plate in self.planes))

    def with_calibration(self, zero: ArrayLike, sensor_origin: ArrayLike, sensor_phi: ArrayLike,
                         n_tildes: ArrayLike, joints: tuple[int, ...] | None = None) -> Profile:
        """A new profile holding calibrated values in every section; plates move onto the new planes.

        Parameters
        ----------
        zero : array-like, shape (6,)
            Zero-reference counts.
        sensor_origin : array-like, shape (3,)
            m: the beam origin, or a probe's tip.
        sensor_phi : array-like, shape (2,) or (0,)
            rad; empty for a probe.
        n_tildes : array-like, shape (n_planes, 3)
            1/m.
        joints : sequence of int, optional
            The calibrated joints (default: the profile's).

        Returns
        -------
        Profile
            With no `path` and an empty `provenance`: it is not the file's any more.
        """
        calibration = self.calibration if joints is None else replace(self.calibration, joints=tuple(joints))
        return replace(
            self,
            encoder=replace(self.encoder, zero=np.asarray(zero, dtype=float)),
            sensor=self.sensor.with_vector(np.concatenate([np.ravel(sensor_origin), np.ravel(sensor_phi)])),
            planes=tuple(plate.on_plane(n) for plate, n in zip(self.planes, np.asarray(n_tildes), strict=True)),
            calibration=calibration,
            provenance=ProvenanceSection(),
            path=None,
        )


def profile_from_dict(data: dict[str, Any], source: str = "<profile>") -> Profile:
    """Validate a parsed TOML document and build a `Profile`.

    Parameters
    ----------
    data : dict
    source : str
        Name used in error messages.

    Raises
    ------
    InputError
        Naming every problem with its key path.
    """
    problems = Problems(source)
    profile = parse_record(Profile, data, problems)
    problems.raise_if_any()
    for name, message in profile.sensor.problems():
        problems.add(f"sensor.{name}", message)
    for i, plate in enumerate(profile.planes):
        for name, message in plate.problems():
            problems.add(f"plane[{i}]" + (f".{name}" if name else ""), message)
    problems.raise_if_any()
    assert profile is not INVALID
    return profile


def load_profile(path: str | Path) -> Profile:
    """Load and validate a profile.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    Profile

    Raises
    ------
    InputError
        If the file cannot be read, is not TOML, or breaks the schema.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError(f"{path}: cannot read profile: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a text file") from None
    # tomllib recurses once per level (arrays nested a thousand deep exhaust the stack) and
    # reads every table before the schema can refuse twenty thousand of them: both are found first.
    shape = too_large(text)
    if shape is not None:
        line, name, problem = shape
        raise InputError(one_line(f"{path}:{line}: {name}: {problem}"))
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML: {exc}") from None
    return replace(profile_from_dict(data, str(path)), path=path)


def too_large(text: str, depth_limit: int = MAX_NESTING, table_limit: int = MAX_PLANES) -> tuple[int, str, str] | None:
    """Where a TOML text first nests arrays or inline tables more than `depth_limit` deep, or
    repeats an array of tables (``[[plane]]``) more than `table_limit` times.

    A scan of the brackets outside strings and comments, cheap and without
    recursion, so that such a document is named before the parser is given it.

    Returns
    -------
    (int, str, str) or None
        The line (1-based), the key and the problem.
    """
    tables: dict[str, int] = {}
    depth, line, name, table = 0, 1, "", ""
    i, n = 0, len(text)
    line_start = 0
    while i < n:
        c = text[i]
        if c == "\n":
            line, line_start = line + 1, i + 1
        elif c == "[" and depth == 0 and not text[line_start:i].strip():
            # A table header, [name] or [[name]]: the keys below it are its.
            end = text.find("\n", i)
            end = n if end < 0 else end
            header = text[i:end].split("#")[0].strip()
            table = header.strip("[]").strip()
            if header.startswith("[["):
                tables[table] = tables.get(table, 0) + 1
                if tables[table] > table_limit:
                    return line, table, f"expected at most {table_limit} [[{table}]] tables"
            i = end
            continue
        elif c == "#":
            end = text.find("\n", i)
            i = n if end < 0 else end
            continue
        elif c in "\"'":
            quote = c * 3 if text.startswith(c * 3, i) else c
            j = i + len(quote)
            while j < n and not text.startswith(quote, j):
                j += 2 if c == '"' and text[j] == "\\" else 1
            line += text.count("\n", i, j)
            if "\n" in text[i:j]:
                line_start = text.rfind("\n", i, j) + 1
            i = j + len(quote)
            continue
        elif c in "[{":
            if depth == 0:
                key_name = text[line_start:i].split("=")[0].strip()
                name = f"{table}.{key_name}" if table else key_name
            depth += 1
            if depth > depth_limit:
                return line, name, f"arrays or tables nested more than {depth_limit} deep"
        elif c in "]}" and depth:
            depth -= 1
        i += 1
    return None


def dict_from_profile(profile: Profile) -> dict[str, Any]:
    """The TOML document of a profile, in the schema `load_profile` reads.

    Returns
    -------
    dict
    """
    return record_table(profile)


#: A float within this share of a decimal of at most `SHORT_DIGITS` significant digits is written
#: as that decimal: float noise goes (``-125.00000000000001`` is ``-125.0``, ``0.30000000000000004``
#: is ``0.3``); any other float is written exactly (Python's shortest repr).
FLOAT_RTOL = 1e-12
SHORT_DIGITS = 10
_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


def format_float(value: float) -> str:
    """A finite `value` as a TOML float without float noise (``1.0``, ``2.5e-05``), within `FLOAT_RTOL` of it."""
    if not math.isfinite(value):
        raise ValueError(f"{value!r} is not a finite number")
    for digits in range(1, SHORT_DIGITS + 1):
        text = f"{value:.{digits}g}"
        if abs(float(text) - value) <= FLOAT_RTOL * abs(value):
            # repr of the rounded value: Python's shortest form, which TOML reads ("1e-05", "125.0").
            return repr(float(text))
    return repr(value)


def _string(text: str) -> str:
    """A TOML basic string."""
    escapes = {"\\": "\\\\", '"': '\\"', "\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f", "\r": "\\r"}
    out = []
    for ch in text:
        if ch in escapes:
            out.append(escapes[ch])
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04X}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _key(name: str) -> str:
    return name if _BARE_KEY.fullmatch(name) else _string(name)


def _value(value: Any, where: str) -> str:
    """One TOML value: a matrix (list of lists) or a list of tables gets one row per line."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        try:
            return format_float(value)
        except ValueError:
            raise InputError(f"{where}: cannot write {value!r} (not a finite number)") from None
    if isinstance(value, str):
        return _string(value)
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_value(v, f'{where}.{k}')}" for k, v in value.items()) + " }"
    if isinstance(value, list):
        items = [_value(v, f"{where}[{i}]") for i, v in enumerate(value)]
        if value and all(isinstance(v, (list, dict)) for v in value):
            return "[\n" + "".join(f"    {item},\n" for item in items) + "]"
        return "[" + ", ".join(items) + "]"
    raise TypeError(f"{where}: no TOML for {type(value).__name__}")


def toml_text(document: dict[str, Any], header: str = "") -> str:
    """A profile document as TOML: top-level keys, then one ``[section]`` or ``[[section]]`` per table.

    Matrices keep one row per line; floats have no noise (`format_float`);
    an empty section is left out (reading gives back its defaults).

    Parameters
    ----------
    document : dict
        As `dict_from_profile` gives it.
    header : str
        Comment lines (without ``#``) at the top.
    """
    lines = [f"# {line}".rstrip() for line in header.splitlines()]
    tables = {k: v for k, v in document.items() if isinstance(v, dict)}
    arrays = {k: v for k, v in document.items() if isinstance(v, list) and v and all(isinstance(t, dict) for t in v)}
    for name, value in document.items():
        if name not in tables and name not in arrays:
            lines.append(f"{_key(name)} = {_value(value, name)}")
    for name, value in document.items():
        if name in tables and tables[name]:
            lines += ["", f"[{_key(name)}]"] + [f"{_key(k)} = {_value(v, f'{name}.{k}')}" for k, v in value.items()]
        elif name in arrays:
            for i, table in enumerate(arrays[name]):
                lines += ["", f"[[{_key(name)}]]"] + [f"{_key(k)} = {_value(v, f'{name}[{i}].{k}')}"
                                                      for k, v in table.items()]
    return "\n".join(lines).lstrip("\n") + "\n"


def save_profile(profile: Profile, path: str | Path, *, overwrite: bool = False, backup: bool = True) -> Path | None:
    """Write a profile as TOML, in the schema `load_profile` reads (`toml_text`, `files.atomic_write`).

    Parameters
    ----------
    profile : Profile
    path : str or Path
    overwrite : bool
        Replace an existing file (otherwise that is an error).
    backup : bool
        Keep the file replaced as ``path.bak`` (`files.backup_path`).

    Returns
    -------
    Path or None
        The backup written, if any.

    Raises
    ------
    InputError
        The file exists and `overwrite` is not given, or it cannot be written
        (the target is then unchanged).
    """
    header = f"planecal profile: {profile.name}"
    if profile.provenance.samples:
        header += f"\ncalibrated from {profile.provenance.samples} on {profile.provenance.date} (see [provenance])"
    text = toml_text(dict_from_profile(profile), header)
    return atomic_write(path, text, what="profile", overwrite=overwrite, backup=backup)
