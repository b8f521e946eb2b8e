"""Robot and cell profiles: TOML files, validated at load.

The schema of ``[robot]``, ``[encoder]``, ``[sensor]``, ``[[plane]]`` and
``[calibration]`` is a contract shared with other tools (see
``docs/model.md``). Optional sections are described by `SECTION_SPECS`; a
section or key that no spec names is an error. Files hold metres and radians
except where a key's name says otherwise (``joint_limits_deg``,
``range_mm``).
"""

from __future__ import annotations

import copy
import math
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import tomli_w

from .errors import InputError, ModelError
from .plane import n_tilde_from_point_normal

REQUIRED = object()


@dataclass(frozen=True)
class Field:
    """One key of a profile section.

    ``kind`` is ``"number"``, ``"integer"``, ``"string"``, ``"boolean"`` or
    ``"array"``; an array has a ``shape`` whose ``None`` entries take any length.
    """

    kind: str
    shape: tuple | None = None
    default: object = REQUIRED
    check: object = None  # callable(value) -> message or None


def _finite(v):
    return None if np.all(np.isfinite(v)) else "expected finite numbers"


def _positive(v):
    return None if np.all(np.asarray(v) > 0) else "expected a positive value"


def _nonneg(v):
    return None if np.all(np.asarray(v) >= 0) else "expected a value >= 0"


def _joint_list(v):
    if len(set(v)) != len(v):
        return "expected each joint once"
    if any(j < 1 or j > 6 for j in v):
        return "expected joint numbers from 1 to 6"
    return None


def _nonzero(v):
    return None if np.linalg.norm(v) > 0 else "expected a non-zero vector"


def _nonzero_entries(v):
    return None if np.all(np.asarray(v) != 0) else "expected non-zero gains"


def _ordered_pairs(v):
    return None if np.all(np.asarray(v)[..., 0] < np.asarray(v)[..., 1]) else "expected [min, max] with min < max"


def _invertible(v):
    return None if abs(np.linalg.det(v)) > 1e-9 else "expected an invertible 6x6 matrix"


#: Every section a profile may hold, and every key of each.
SECTION_SPECS = {
    "robot": {
        "name": Field("string"),
        "dh": Field("dh"),
        "joint_limits_deg": Field("array", (6, 2), check=_ordered_pairs),
    },
    "encoder": {
        "gain": Field("array", (6,), check=_nonzero_entries),
        "zero": Field("array", (6,)),
        "coupling": Field("array", (6, 6), default=None, check=_invertible),
    },
    "sensor": {
        "origin": Field("array", (3,)),
        "phi": Field("array", (2,)),
        "range_mm": Field("array", (2,), default=[65.0, 95.0], check=_ordered_pairs),
        # Boxes of the sensor head and its flange adapter, for the collision check.
        "head_box": Field("array", (2, 3), default=None),
        "adapter_box": Field("array", (2, 3), default=None),
    },
    "plane": {
        "name": Field("string", default=""),
        "normal": Field("array", (3,), check=_nonzero),
        "point": Field("array", (3,)),
        # The plate: its length runs along x_axis from `point`, its width along
        # normal x x_axis; size is (length, width) in m.
        "x_axis": Field("array", (3,), default=None, check=_nonzero),
        "size": Field("array", (2,), default=None, check=_positive),
    },
    "calibration": {
        "joints": Field("array-int", (None,), default=[2, 3, 4, 5], check=_joint_list),
        "max_iterations": Field("integer", default=50, check=_positive),
        "improvement_limit": Field("number", default=1e-10, check=_nonneg),
        "outlier_sigma": Field("number", default=4.0, check=_positive),
        "eliminate_outliers": Field("boolean", default=True),
    },
    # The sampling run (seed 7.1.2, 7.1.3); every key optional.
    "sampling": {
        "calibration_position_deg": Field("array", (6,), default=None),
        "cone_deg": Field("number", default=30.0, check=_nonneg),
        "dwell_cycles": Field("integer", default=5, check=_positive),
        "distance_margin_mm": Field("number", default=5.0, check=_nonneg),
        "edge_margin_mm": Field("number", default=20.0, check=_nonneg),
        "stable_spread_mm": Field("number", default=0.005, check=_positive),
        "buffer_size": Field("integer", default=100, check=_positive),
        "max_out_of_range": Field("integer", default=400, check=_positive),
    },
    # Where the real devices are (seed appendix C, 7.1.3).
    "connection": {
        "rt_host": Field("string", default=""),
        "rt_port": Field("integer", default=5555, check=_positive),
        "local_port": Field("integer", default=5556, check=_positive),
        "laser_port": Field("string", default=""),
        "laser_baud": Field("integer", default=115200, check=_positive),
    },
    # The collision check of every sampling path (seed 9.3): boxes in the base frame, m.
    "collision": {
        "enabled": Field("boolean", default=True),
        "floor_z": Field("number", default=0.0),
        "table_box": Field("array", (2, 3), default=None),
        "plate_thickness": Field("number", default=0.01, check=_positive),
        "margin": Field("number", default=0.005, check=_nonneg),
    },
}
REQUIRED_SECTIONS = ("robot", "encoder", "sensor", "plane")
#: Sections that are arrays of tables.
TABLE_ARRAYS = ("plane",)


@dataclass
class Plane:
    """A calibration plate in the base frame.

    Attributes
    ----------
    normal : ndarray, shape (3,)
        Unit normal.
    point : ndarray, shape (3,)
        A point on the plane (the plate's corner when `size` is given), m.
    x_axis : ndarray, shape (3,) or None
        Direction of the plate's length, in the plane.
    size : ndarray, shape (2,) or None
        (length, width), m.
    """

    normal: np.ndarray
    point: np.ndarray
    name: str = ""
    x_axis: np.ndarray | None = None
    size: np.ndarray | None = None

    @property
    def n_tilde(self):
        """Normalized plane vector, shape (3,), 1/m (seed eq. 6.11)."""
        return n_tilde_from_point_normal(self.point, self.normal)


@dataclass
class Profile:
    """A robot, its encoders, the sensor mount and the plates of one cell.

    Attributes
    ----------
    dh : ndarray, shape (6, 4)
        Rows (d, a, alpha, theta), m and rad.
    joint_limits : ndarray, shape (6, 2)
        rad.
    gain, zero : ndarray, shape (6,)
        Counts per rad; counts at the zero reference.
    coupling : ndarray, shape (6, 6)
    sensor_origin : ndarray, shape (3,)
        m, flange frame.
    sensor_phi : ndarray, shape (2,)
        rad.
    sensor_range : ndarray, shape (2,)
        m.
    planes : list of Plane
    joints : tuple of int
        1-based joints whose zero offsets are calibrated.
    sections : dict
        The validated raw sections, defaults filled, for keys that the typed
        attributes do not carry (solver defaults, boxes, settings).
    """

    name: str
    dh: np.ndarray
    joint_limits: np.ndarray
    gain: np.ndarray
    zero: np.ndarray
    coupling: np.ndarray
    sensor_origin: np.ndarray
    sensor_phi: np.ndarray
    sensor_range: np.ndarray
    planes: list
    joints: tuple = (2, 3, 4, 5)
    sections: dict = field(default_factory=dict)
    path: Path | None = None

    def section(self, name):
        """The validated section `name` with its defaults (a dict)."""
        if name in self.sections:
            return self.sections[name]
        return {k: copy.deepcopy(f.default) for k, f in SECTION_SPECS[name].items() if f.default is not REQUIRED}

    def with_calibration(self, zero, sensor_origin, sensor_phi, n_tildes):
        """A copy with calibrated values; plate points are moved onto the new planes.

        Parameters
        ----------
        zero : ndarray, shape (6,)
        sensor_origin : ndarray, shape (3,)
        sensor_phi : ndarray, shape (2,)
        n_tildes : ndarray, shape (n_planes, 3)
        """
        from .plane import project_onto_plane

        planes = []
        for plane, n_tilde in zip(self.planes, n_tildes):
            normal = n_tilde / np.linalg.norm(n_tilde)
            x_axis = plane.x_axis
            if x_axis is not None:
                x_axis = x_axis - np.dot(x_axis, normal) * normal
            planes.append(replace(plane, normal=normal, point=project_onto_plane(plane.point, n_tilde), x_axis=x_axis))
        return replace(
            self,
            zero=np.array(zero, dtype=float),
            sensor_origin=np.array(sensor_origin, dtype=float),
            sensor_phi=np.array(sensor_phi, dtype=float),
            planes=planes,
            path=None,
        )


class _Problems:
    """Collects every problem of one file, so that one load reports them all."""

    def __init__(self, source):
        self.source = source
        self.items = []

    def add(self, key, message):
        self.items.append(f"{key}: {message}")

    def raise_if_any(self):
        if self.items:
            raise InputError(f"{self.source}: " + "; ".join(self.items))


def _is_number(x):
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _shape_of(value):
    if isinstance(value, list):
        inner = {_shape_of(v) for v in value}
        if len(inner) == 1:
            sub = inner.pop()
            return None if sub is None else (len(value),) + sub
        return None if inner else (0,)
    return () if _is_number(value) else None


def _parse_field(key, f, value, problems):
    if f.kind == "string":
        if not isinstance(value, str):
            return problems.add(key, f"expected a string, got {value!r}")
        return value
    if f.kind == "boolean":
        if not isinstance(value, bool):
            return problems.add(key, f"expected true or false, got {value!r}")
        return value
    if f.kind in ("number", "integer"):
        ok = isinstance(value, int) and not isinstance(value, bool) if f.kind == "integer" else _is_number(value)
        if not ok:
            return problems.add(key, f"expected {'an integer' if f.kind == 'integer' else 'a number'}, got {value!r}")
        parsed = value if f.kind == "integer" else float(value)
    elif f.kind == "dh":
        return _parse_dh(key, value, problems)
    else:
        shape = _shape_of(value)
        want = "x".join("N" if n is None else str(n) for n in f.shape)
        if shape is None or len(shape) != len(f.shape) or any(w is not None and w != s for w, s in zip(f.shape, shape)):
            return problems.add(key, f"expected an array of {want} numbers, got {value!r}")
        if f.kind == "array-int":
            if not all(isinstance(v, int) and not isinstance(v, bool) for v in value):
                return problems.add(key, f"expected integers, got {value!r}")
            parsed = [int(v) for v in value]
        else:
            parsed = np.array(value, dtype=float)
            message = _finite(parsed)
            if message:
                return problems.add(key, message)
    if f.check is not None:
        message = f.check(parsed)
        if message:
            return problems.add(key, f"{message}, got {value!r}")
    return parsed


def _parse_dh(key, rows, problems):
    if not isinstance(rows, list) or len(rows) != 6:
        return problems.add(key, "expected 6 rows of { d, a, alpha, theta }")
    out = np.zeros((6, 4))
    for i, row in enumerate(rows):
        if not isinstance(row, dict):
            problems.add(f"{key}[{i}]", "expected a table { d, a, alpha, theta }")
            continue
        unknown = set(row) - {"d", "a", "alpha", "theta"}
        if unknown:
            problems.add(f"{key}[{i}]", f"unknown keys {sorted(unknown)}")
        for j, name in enumerate(("d", "a", "alpha", "theta")):
            if name not in row:
                problems.add(f"{key}[{i}].{name}", "missing (m or rad)")
            elif not _is_number(row[name]) or not math.isfinite(row[name]):
                problems.add(f"{key}[{i}].{name}", f"expected a number, got {row[name]!r}")
            else:
                out[i, j] = row[name]
    return out


def _parse_section(name, table, problems, prefix):
    spec = SECTION_SPECS[name]
    if not isinstance(table, dict):
        problems.add(prefix, "expected a table")
        return {}
    for key in sorted(set(table) - set(spec)):
        problems.add(f"{prefix}.{key}", f"unknown key (expected one of {', '.join(spec)})")
    out = {}
    for key, f in spec.items():
        if key in table:
            out[key] = _parse_field(f"{prefix}.{key}", f, table[key], problems)
        elif f.default is REQUIRED:
            problems.add(f"{prefix}.{key}", "missing")
        elif f.kind == "array" and f.default is not None:
            out[key] = np.array(f.default, dtype=float)
        else:
            out[key] = copy.deepcopy(f.default)
    return out


def profile_from_dict(data, source="<profile>"):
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
    problems = _Problems(source)
    for name in sorted(set(data) - set(SECTION_SPECS)):
        problems.add(name, f"unknown section (expected one of {', '.join(SECTION_SPECS)})")
    for name in REQUIRED_SECTIONS:
        if name not in data:
            problems.add(name, "missing section")
    sections = {}
    for name in SECTION_SPECS:
        if name not in data:
            continue
        if name in TABLE_ARRAYS:
            tables = data[name]
            if not isinstance(tables, list) or not tables:
                problems.add(name, "expected one or more [[plane]] tables")
                continue
            sections[name] = [_parse_section(name, t, problems, f"{name}[{i}]") for i, t in enumerate(tables)]
        else:
            sections[name] = _parse_section(name, data[name], problems, name)
    problems.raise_if_any()

    robot, enc, sen = sections["robot"], sections["encoder"], sections["sensor"]
    calibration = sections.get("calibration") or {k: f.default for k, f in SECTION_SPECS["calibration"].items()}
    planes = []
    for i, p in enumerate(sections["plane"]):
        plane = Plane(
            normal=p["normal"] / np.linalg.norm(p["normal"]),
            point=p["point"],
            name=p["name"],
            x_axis=p["x_axis"],
            size=p["size"],
        )
        try:
            plane.n_tilde
        except ModelError as exc:
            problems.add(f"plane[{i}]", str(exc))
        if plane.x_axis is not None and abs(np.dot(plane.x_axis, plane.normal)) > 0.99 * np.linalg.norm(plane.x_axis):
            problems.add(f"plane[{i}].x_axis", "expected a direction along the plate, got one along its normal")
        planes.append(plane)
    problems.raise_if_any()
    coupling = np.eye(6) if enc["coupling"] is None else enc["coupling"]
    return Profile(
        name=robot["name"],
        dh=robot["dh"],
        joint_limits=np.radians(robot["joint_limits_deg"]),
        gain=enc["gain"],
        zero=enc["zero"],
        coupling=coupling,
        sensor_origin=sen["origin"],
        sensor_phi=sen["phi"],
        sensor_range=sen["range_mm"] * 1e-3,
        planes=planes,
        joints=tuple(calibration["joints"]),
        sections={k: v for k, v in sections.items() if k not in ("robot", "encoder", "plane")},
    )


def load_profile(path):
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
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise InputError(f"{path}: cannot read profile: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a text file") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML: {exc}") from None
    profile = profile_from_dict(data, str(path))
    profile.path = path
    return profile


def _plain(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items() if v is not None}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def dict_from_profile(profile):
    """The TOML document of a profile, in the schema `load_profile` reads.

    Returns
    -------
    dict
    """
    data = {
        "robot": {
            "name": profile.name,
            "dh": [dict(zip(("d", "a", "alpha", "theta"), map(float, row))) for row in profile.dh],
            "joint_limits_deg": np.degrees(profile.joint_limits).tolist(),
        },
        "encoder": {"gain": profile.gain.tolist(), "zero": profile.zero.tolist(), "coupling": profile.coupling.tolist()},
    }
    sensor = dict(profile.section("sensor"))
    sensor.update(origin=profile.sensor_origin, phi=profile.sensor_phi, range_mm=profile.sensor_range * 1e3)
    data["sensor"] = _plain(sensor)
    data["plane"] = [
        _plain({"name": p.name or None, "normal": p.normal, "point": p.point, "x_axis": p.x_axis, "size": p.size})
        for p in profile.planes
    ]
    calibration = dict(profile.section("calibration"))
    calibration["joints"] = list(profile.joints)
    data["calibration"] = _plain(calibration)
    for name, section in profile.sections.items():
        if name not in data:
            data[name] = _plain(section)
    return data


def save_profile(profile, path):
    """Write a profile as TOML (tomli-w), in the schema `load_profile` reads.

    Parameters
    ----------
    profile : Profile
    path : str or Path
    """
    path = Path(path)
    text = f"# planecal profile: {profile.name}\n" + tomli_w.dumps(dict_from_profile(profile))
    try:
        path.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise InputError(f"{path}: cannot write profile: {exc.strerror or exc}") from None
