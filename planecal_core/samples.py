"""Sample files: joint readings and laser distances (seed 7.1.4).

Two formats:

* text (any suffix but ``.csv``): a header ``q1 q2 q3 q4 q5 q6 Dm [plane]``,
  fields separated by tabs or spaces, counts as integers, ``Dm`` in mm with
  ``.`` or ``,`` as decimal mark (the lab's LabVIEW wrote ``92,52``);
* CSV (``.csv``): the same header comma-separated, ``.`` decimals.

The joint columns say what the joints are (`JointUnit`): ``q1`` .. ``q6``
encoder counts (the encoder model of the profile turns them into angles),
``q1_deg`` .. ``q6_deg`` or ``q1_rad`` .. ``q6_rad`` joint angles as a
controller reports them (the encoder model not applied). Column names are
matched without regard to case; one header holds one kind of joint column.

A probe's sample file (``[sensor] kind = "probe"``) has no ``Dm``: its header
is ``q1 q2 q3 q4 q5 q6 plane`` (or the angle columns), each row a touch of that
plate by the tip; its samples' distances are 0 (the tip on the plate).

``plane`` is a 1-based index into the profile's planes (default 1). Lines
starting with ``#`` are comments. ``Dm = 0`` is a bad read (out of range).
Distances are converted to metres, degrees to radians, on loading.

Fields are strict: a count is a plain ASCII integer (``-`` the only sign, no
``_``, no other script's digits) within the encoder's 32-bit signed range, a
distance a finite ASCII decimal (an exponent allowed, ``nan``, ``inf`` and
what overflows to them refused), a joint angle the same with a sign allowed,
a plane a positive ASCII integer. The first
field that is not is an `InputError` naming the file, the line and the
column. A UTF-8 byte-order mark at the start of a file is skipped.

Files are read in blocks of `BLOCK_BYTES`: each block of plain data lines
(the form the sampling run writes) is checked and converted by numpy as a
whole, any other block line by line, with the same result. Memory is that
of the arrays, whatever the size of the file.

Pose files (`load_poses`, `save_poses`) list poses to sample, without
readings: the header ``q1 q2 q3 q4 q5 q6 plane``, the same separators and
comments (``planecal plan --out``, ``planecal sample --poses``). Poses are
encoder counts (the robot is moved in counts): a pose file, or a sample file
read for its poses, with joint angles is refused.
"""

from __future__ import annotations

import contextlib
import csv
import fcntl
import io
import os
import re
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path
from typing import TYPE_CHECKING, Self, SupportsInt, cast

import numpy as np
from numpy.typing import NDArray

from .encoder import COUNT_MAX, COUNT_MIN, joints_from_counts
from .errors import InputError
from .files import atomic_write

if TYPE_CHECKING:
    from types import TracebackType

    from .profile import Profile

COLUMNS = ("q1", "q2", "q3", "q4", "q5", "q6", "Dm")
POSE_COLUMNS = ("q1", "q2", "q3", "q4", "q5", "q6", "plane")


class JointUnit(Enum):
    """What a sample file's joint columns hold, named by their suffix (``q1``, ``q1_deg``, ``q1_rad``).

    Each member carries its `key` (JSON, messages), the column `suffix`,
    the `to_si` factor from the file's unit to radians (None for counts,
    which go through the encoder model) and a `noun` for messages.
    """

    COUNTS = ("counts", "", None, "encoder counts")
    DEGREES = ("deg", "_deg", np.pi / 180.0, "joint angles in degrees")
    RADIANS = ("rad", "_rad", 1.0, "joint angles in radians")

    def __init__(self, key: str, suffix: str, to_si: float | None, noun: str) -> None:
        self.key = key
        self.suffix = suffix
        self.to_si = to_si
        self.noun = noun

    @property
    def is_angle(self) -> bool:
        """Joint angles (the encoder model not applied), not counts."""
        return self.to_si is not None

    def column(self, joint: int) -> str:
        """The column name of 1-based `joint`: ``q2``, ``q2_deg``."""
        return f"q{joint}{self.suffix}"


#: A joint column's name, lowered: ``q1`` .. ``q6`` with an optional unit suffix.
_JOINT_COLUMN = re.compile(r"q([1-6])(_deg|_rad)?")
_UNIT_OF_SUFFIX = {unit.suffix: unit for unit in JointUnit}

#: Readings beyond a joint limit by more than this are typos, not poses (rad).
LIMIT_MARGIN = np.radians(5.0)
#: Bytes read and converted at a time (whole lines; a longer line is read whole).
BLOCK_BYTES = 1 << 22
#: The largest plane number of a file read without a profile.
PLANE_MAX = COUNT_MAX
#: Characters of a field quoted in an error message; a longer field is cut.
SHOWN_CHARS = 40


@dataclass
class SampleSet:
    """Samples loaded from one file.

    The joint readings are the file's: use `actuators_from_samples` or
    `joints_from_samples` for what they are to the model, whatever their unit.

    Attributes
    ----------
    joints : ndarray, shape (n_samples, 6)
        Encoder counts (int64) when `joint_unit` is ``COUNTS``, else joint
        angles in rad (float64; degrees are converted on loading).
    distances : ndarray, shape (n_samples,)
        Measured distances, m.
    planes : ndarray, shape (n_samples,), int
        0-based plane index of each sample.
    rows : ndarray, shape (n_samples,), int
        1-based number of each sample's data row in the file (header and
        comments not counted).
    bad_read_rows : list of int
        Data rows with ``Dm = 0``.
    warnings : list of str
        Rows excluded, each naming its file and line.
    path : Path or None
    lines : ndarray, shape (n_samples,), int
        1-based line of each sample in the file, for messages that name it
        (`where`). Samples made in memory without it get ``rows + 1``: the
        lines of a file with a one-line header and no comments.
    joint_unit : JointUnit
        What the file's joint columns hold (default counts).
    """

    joints: NDArray[np.int64] | NDArray[np.float64]
    distances: NDArray[np.float64]
    planes: NDArray[np.intp]
    rows: NDArray[np.intp]
    bad_read_rows: list[int] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    path: Path | None = None
    lines: NDArray[np.intp] = field(default_factory=lambda: np.zeros(0, dtype=np.intp))
    joint_unit: JointUnit = JointUnit.COUNTS

    def __post_init__(self) -> None:
        if len(self.lines) != len(self.rows):
            if len(self.lines):
                raise ValueError(f"{len(self.lines)} line numbers for {len(self.rows)} samples")
            self.lines = np.asarray(self.rows, dtype=np.intp) + 1

    def __len__(self) -> int:
        return len(self.distances)

    @property
    def counts(self) -> NDArray[np.int64]:
        """The encoder counts, shape (n_samples, 6), int64.

        Raises
        ------
        InputError
            For a file of joint angles, naming it: what needs counts (poses
            to move to) cannot take it.
        """
        if self.joint_unit.is_angle:
            raise InputError(f"{self.path}: holds {self.joint_unit.noun} (q1{self.joint_unit.suffix} ..), "
                             "not encoder counts (q1 ..)")
        return cast("NDArray[np.int64]", self.joints)

    @property
    def bad_reads(self) -> int:
        """Number of bad reads (``Dm = 0``) in the file."""
        return len(self.bad_read_rows)

    def where(self, i: int) -> str:
        """``file:line`` of sample `i` (0-based)."""
        return f"{self.path}:{self.lines[i]}"

    def subset(self, index: NDArray[np.intp] | NDArray[np.bool_]) -> SampleSet:
        """The samples at `index` (an integer array or boolean mask)."""
        return SampleSet(
            self.joints[index], self.distances[index], self.planes[index], self.rows[index],
            list(self.bad_read_rows), list(self.warnings), self.path, self.lines[index], self.joint_unit,
        )


def _split(line: str, is_csv: bool) -> list[str]:
    if is_csv:
        return next(csv.reader([line]))
    return line.split()


class _Field(Enum):
    """What a column of a sample or pose file holds."""

    COUNT = "count"
    ANGLE = "angle"
    DISTANCE = "distance"
    PLANE = "plane"


_COUNT_FIELDS = (_Field.COUNT,) * 6
#: Fields read as decimals (the others are integers).
_DECIMAL_FIELDS = (_Field.ANGLE, _Field.DISTANCE)
#: ASCII whitespace: what the text format splits fields on and what is stripped around a line or a CSV field.
_BLANKS = " \t\n\r\f\v"
_BLANK_RUN = re.compile(r"[ \t\n\r\f\v]+")
# [0-9], not \d: \d matches every script's digits, and int() and float() accept them.
_COUNT_TEXT = re.compile(r"-?[0-9]+")
_PLANE_TEXT = re.compile(r"[0-9]+")
_DISTANCE_TEXT = re.compile(r"[-+]?(?:[0-9]+(?:[.,][0-9]*)?|[.,][0-9]+)(?:[eE][-+]?[0-9]+)?")
_DISTANCE_CSV = re.compile(r"[-+]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][-+]?[0-9]+)?")
#: Digits of an integer field beyond which it is out of range, whatever it says (int() of more is slow).
_MAX_DIGITS = 24
_UTF8_BOM = b"\xef\xbb\xbf"


def _shown(text: str) -> str:
    """`text` quoted for a one-line message, cut to `SHOWN_CHARS`."""
    return repr(text) if len(text) <= SHOWN_CHARS else repr(text[:SHOWN_CHARS]) + "..."


def _parse_count(text: str, where: str, col: int) -> int:
    name = f"column {col + 1} (q{col + 1})"
    if not _COUNT_TEXT.fullmatch(text):
        raise InputError(f"{where}: {name}: expected an integer encoder count, got {_shown(text)}")
    value = int(text) if len(text) <= _MAX_DIGITS else None
    if value is None or not COUNT_MIN <= value <= COUNT_MAX:
        raise InputError(f"{where}: {name}: encoder count {_shown(text)} is outside the encoder's 32-bit range "
                         f"{COUNT_MIN} to {COUNT_MAX}")
    return value


def _parse_angle(text: str, where: str, col: int, unit: JointUnit, is_csv: bool) -> float:
    """Joint angle of a field, in the file's unit (degrees or radians)."""
    name = f"column {col + 1} ({unit.column(col + 1)})"
    if not (_DISTANCE_CSV if is_csv else _DISTANCE_TEXT).fullmatch(text):
        raise InputError(f"{where}: {name}: expected a joint angle in {unit.key}, got {_shown(text)}")
    angle = float(text if is_csv else text.replace(",", "."))
    if not np.isfinite(angle):
        raise InputError(f"{where}: {name}: expected a finite joint angle in {unit.key}, got {_shown(text)}")
    return angle


def _parse_plane(text: str, where: str, col: int, n_planes: int | None) -> int:
    """1-based plane number of a field, checked against `n_planes` (None: `PLANE_MAX`)."""
    limit = PLANE_MAX if n_planes is None else n_planes
    plane = int(text) if _PLANE_TEXT.fullmatch(text) and len(text) <= _MAX_DIGITS else 0
    if not 1 <= plane <= limit:
        raise InputError(f"{where}: column {col + 1} (plane): expected a plane number 1 to {limit}, got {_shown(text)}")
    return plane


def _parse_distance(text: str, where: str, col: int, is_csv: bool) -> float:
    """Distance of a field, mm."""
    name = f"column {col + 1} (Dm)"
    if not (_DISTANCE_CSV if is_csv else _DISTANCE_TEXT).fullmatch(text):
        raise InputError(f"{where}: {name}: expected a distance in mm >= 0, got {_shown(text)}")
    dm = float(text if is_csv else text.replace(",", "."))
    if not np.isfinite(dm):
        raise InputError(f"{where}: {name}: expected a finite distance in mm, got {_shown(text)}")
    if dm < 0:
        raise InputError(f"{where}: {name}: expected a distance in mm >= 0, got {_shown(text)}")
    return dm


@dataclass
class _Rows:
    """Data rows of one block: joints (counts, or angles in the file's unit), distances (mm, NaN in a pose file),
    1-based planes, rows, lines."""

    joints: NDArray[np.int64] | NDArray[np.float64]
    distances: NDArray[np.float64]
    planes: NDArray[np.intp]
    rows: NDArray[np.intp]
    lines: NDArray[np.intp]

    @classmethod
    def concatenate(cls, parts: list[_Rows], unit: JointUnit) -> _Rows:
        if not parts:
            return cls(np.zeros((0, 6), dtype=float if unit.is_angle else np.int64), np.zeros(0),
                       *(np.zeros(0, dtype=np.intp),) * 3)
        return cls(*(np.concatenate([getattr(p, name) for p in parts]) for name in
                     ("joints", "distances", "planes", "rows", "lines")))


def _line_blocks(read: Callable[[int], bytes]) -> Iterator[bytes]:
    """Blocks of whole lines of a byte stream (the last may lack its newline), a leading BOM dropped."""
    buffer = read(BLOCK_BYTES)
    while 0 < len(buffer) < len(_UTF8_BOM) and (more := read(BLOCK_BYTES)):
        buffer += more
    if buffer.startswith(_UTF8_BOM):
        buffer = buffer[len(_UTF8_BOM) :]
    while True:
        more = read(BLOCK_BYTES)
        if not more:
            if buffer:
                yield buffer
            return
        cut = buffer.rfind(b"\n") + 1
        if cut == 0:
            buffer += more
            continue
        yield buffer[:cut]
        buffer = buffer[cut:] + more


class _TableReader:
    """Reads the header and the data rows of a sample file or, with `poses`, of a pose file too.

    Parameters
    ----------
    path : Path
        Named in messages; ``.csv`` selects the CSV format.
    what : str
        ``"sample file"`` or ``"pose file"``, for messages.
    n_planes : int or None
        Plane numbers above it are refused (None: `PLANE_MAX`).
    poses : bool
        Accept a pose file's header as well as a sample file's.
    touches : bool
        A probe's sample file: ``q1 .. q6 plane`` (counts or angles), each
        row a touch of that plate, without a reading.
    """

    def __init__(self, path: Path, what: str, n_planes: int | None, poses: bool, touches: bool = False) -> None:
        self.path = path
        self.what = what
        self.is_csv = path.suffix.lower() == ".csv"
        self.n_planes = n_planes
        self.accept_poses = poses
        self.touches = touches
        #: The columns, once the header is read.
        self.fields: tuple[_Field, ...] | None = None
        self.joint_unit = JointUnit.COUNTS
        self.is_pose_file = False
        self.has_plane = False
        self.bad_read_rows: list[int] = []
        self._data_row = 0
        self._ready = False
        self._parts: list[_Rows] = []
        # Bytes a plain data block may hold, and their classes.
        self._allowed = b"0123456789-.\r\n" + (b"," if self.is_csv else b", \t")
        self._classes = _byte_classes(self.is_csv)

    def read(self, blocks: Iterable[bytes]) -> _Rows:
        """Parse every block; the data rows, bad reads left out (in `bad_read_rows`)."""
        line = 1
        for block in blocks:
            self._block(block, line)
            line += block.count(b"\n")
        if self.fields is None:
            expected = ("'q1 q2 q3 q4 q5 q6 plane'" if self.accept_poses or self.touches
                        else "'q1 q2 q3 q4 q5 q6 Dm [plane]'")
            raise InputError(f"{self.path}: no header line {expected} found")
        return _Rows.concatenate(self._parts, self.joint_unit)

    # -- blocks --------------------------------------------------------------------------------------------

    def _block(self, block: bytes, first_line: int) -> None:
        start = 0
        line = first_line
        # Line by line up to the header and the first data row after it.
        while not self._ready and start < len(block):
            end = block.find(b"\n", start) + 1 or len(block)
            self._slow(block[start:end], line)
            start, line = end, line + 1
        if start == len(block):
            return
        rest = block[start:] if start else block
        if not self._fast(rest, line):
            self._slow(rest, line)

    def _slow(self, block: bytes, first_line: int) -> None:
        """Parse a block line by line: every field checked on its own, the first bad one raised."""
        try:
            text = block.decode("utf-8")
        except UnicodeDecodeError as exc:
            line = first_line + block.count(b"\n", 0, exc.start)
            raise InputError(f"{self.path}:{line}: not a text {self.what} (invalid UTF-8)") from None
        joints: list[list[int] | list[float]] = []
        distances: list[float] = []
        planes: list[int] = []
        rows: list[int] = []
        lines: list[int] = []
        for lineno, line_text in enumerate(text.split("\n"), start=first_line):
            stripped = line_text.strip(_BLANKS)
            if not stripped or stripped.startswith("#"):
                continue
            where = f"{self.path}:{lineno}"
            fields = self._fields_of(stripped, where)
            if self.fields is None:
                self._header(fields, where)
                continue
            self._ready = True
            self._data_row += 1
            row_joints, dm, plane = self._row(fields, where)
            if dm == 0.0:
                self.bad_read_rows.append(self._data_row)
                continue
            joints.append(row_joints)
            distances.append(dm)
            planes.append(plane)
            rows.append(self._data_row)
            lines.append(lineno)
        if rows:
            dtype = float if self.joint_unit.is_angle else np.int64
            self._parts.append(_Rows(np.array(joints, dtype=dtype).reshape(-1, 6), np.array(distances, dtype=float),
                                     np.array(planes, dtype=np.intp), np.array(rows, dtype=np.intp),
                                     np.array(lines, dtype=np.intp)))

    def _fields_of(self, stripped: str, where: str) -> list[str]:
        if not self.is_csv:
            return _BLANK_RUN.split(stripped)
        try:
            return [f.strip(_BLANKS) for f in next(csv.reader([stripped]))]
        except csv.Error as exc:
            raise InputError(f"{where}: not a CSV row: {exc}") from None

    def _header(self, fields: list[str], where: str) -> None:
        lowered = [f.lower() for f in fields]
        unit = self._joint_unit_of(fields, lowered, where)
        joint_columns = [unit.column(j) for j in range(1, 7)]
        joint_fields = (_Field.ANGLE if unit.is_angle else _Field.COUNT,) * 6
        if self.touches:
            if lowered != joint_columns + ["plane"]:
                raise InputError(f"{where}: expected the header '{' '.join(joint_columns)} plane' of a probe's "
                                 f"sample file (each row a touch of that plate; q1 .. encoder counts, q1_deg .. or "
                                 f"q1_rad .. joint angles), got {_shown(' '.join(fields))}")
            # Rows without a reading, read as a pose file's.
            self.is_pose_file = self.has_plane = True
            self.joint_unit = unit
            self.fields = joint_fields + (_Field.PLANE,)
            return
        if lowered[:7] == joint_columns + ["dm"] and (len(fields) == 7 or (len(fields) == 8 and lowered[7] == "plane")):
            self.has_plane = len(fields) == 8
            self.joint_unit = unit
            self.fields = joint_fields + (_Field.DISTANCE,) + ((_Field.PLANE,) if self.has_plane else ())
            return
        if self.accept_poses and lowered == joint_columns + ["plane"]:
            if unit.is_angle:
                raise InputError(f"{where}: a pose file lists encoder counts 'q1 q2 q3 q4 q5 q6 plane', not "
                                 f"{unit.noun} ({fields[0]} ..)")
            self.is_pose_file = self.has_plane = True
            self.fields = _COUNT_FIELDS + (_Field.PLANE,)
            return
        got = _shown(" ".join(fields))
        q = " ".join(joint_columns)
        if self.accept_poses:
            raise InputError(f"{where}: expected the header 'q1 q2 q3 q4 q5 q6 plane' (a pose file) or "
                             f"'{q} Dm [plane]' (a sample file), got {got}")
        raise InputError(f"{where}: expected the header '{q} Dm [plane]' (q1 .. encoder counts, q1_deg .. or "
                         f"q1_rad .. joint angles), got {got}")

    def _joint_unit_of(self, fields: list[str], lowered: list[str], where: str) -> JointUnit:
        """The unit of a header's joint columns (counts when it has none).

        Raises
        ------
        InputError
            A header (a line with a known column name) with a column of no
            known name, or joint columns of two units: naming the column.
        """
        known = [name == "dm" or name == "plane" or _JOINT_COLUMN.fullmatch(name) is not None for name in lowered]
        if any(known) and not all(known):
            col = known.index(False)
            raise InputError(f"{where}: column {col + 1}: unknown column {_shown(fields[col])} (known: q1 .. q6 "
                             "encoder counts, q1_deg .. q6_deg or q1_rad .. q6_rad joint angles, Dm, plane)")
        unit: JointUnit | None = None
        first = 0
        for col, name in enumerate(lowered):
            match = _JOINT_COLUMN.fullmatch(name)
            if match is None:
                continue
            this = _UNIT_OF_SUFFIX[match.group(2) or ""]
            if unit is None:
                unit, first = this, col
            elif this is not unit:
                raise InputError(f"{where}: column {col + 1} ({fields[col]}): {this.noun} in a header whose column "
                                 f"{first + 1} ({fields[first]}) holds {unit.noun}; one file holds one kind")
        return JointUnit.COUNTS if unit is None else unit

    def _row(self, fields: list[str], where: str) -> tuple[list[int] | list[float], float, int]:
        """Joints (counts, or angles in the file's unit), distance (mm; NaN in a pose file) and 1-based plane of
        one data row."""
        assert self.fields is not None
        if len(fields) != len(self.fields):
            detail = " (q1 .. q6 plane)" if self.is_pose_file else ""
            raise InputError(f"{where}: expected {len(self.fields)} fields{detail}, got {len(fields)}")
        joints: list[int] | list[float]
        if self.joint_unit.is_angle:
            joints = [_parse_angle(fields[col], where, col, self.joint_unit, self.is_csv) for col in range(6)]
        else:
            joints = [_parse_count(fields[col], where, col) for col in range(6)]
        if self.is_pose_file:
            return joints, float("nan"), _parse_plane(fields[6], where, 6, self.n_planes)
        dm = _parse_distance(fields[6], where, 6, self.is_csv)
        plane = _parse_plane(fields[7], where, 7, self.n_planes) if self.has_plane else 1
        return joints, dm, plane

    def _fast(self, block: bytes, first_line: int) -> bool:
        """Parse a block of plain data lines with numpy; False (nothing kept) for any other block.

        Plain: ASCII digits, ``-`` and the decimal mark in fields separated as
        the format says, every line with the header's number of fields. What
        it accepts `_slow` accepts with the same values: integers of up to 10
        digits and mantissas of up to 15 are exact in int64 and float64, and a
        distance ``M / 10**k`` of two exact doubles is the correctly rounded
        value `float` gives; so is a joint angle, its sign applied to the
        double (``-0`` is ``-0.0``, as `float` reads it).
        """
        assert self.fields is not None
        if not block.endswith(b"\n"):
            block += b"\n"
        if block.translate(None, self._allowed):
            return False
        a = np.frombuffer(block, dtype=np.uint8)
        newlines = np.flatnonzero(a == 10)
        returns = np.flatnonzero(a == 13)
        if len(returns) and not np.all(a[returns + 1] == 10):
            return False
        width = int(newlines[0]) + 1
        if len(a) == width * len(newlines) and np.all(np.diff(newlines) == width):
            # Every line as long as the first: the usual machine-written file. When each byte is of the same
            # class (digit, sign, mark, separator) as the first line's, checking that line checks them all.
            table = a.reshape(len(newlines), width)
            classes = self._classes[table]
            if np.array_equal(classes, np.broadcast_to(classes[0], classes.shape)):
                fields = self._fields_in(a[:width], newlines[:1])
                if fields is None:
                    return False
                return self._keep(*_values_of_layout(table, *fields, self._decimal_cols), first_line)
        fields = self._fields_in(a, newlines)
        if fields is None:
            return False
        starts, ends, signed, frac_digits = fields
        n_lines, n_cols = len(newlines), len(self.fields)
        integer_cols = [c for c in range(n_cols) if c not in self._decimal_cols]
        at = (np.arange(n_lines)[:, None] * n_cols + integer_cols).ravel()
        integers = _digit_values(a, starts[at], ends[at], 11)
        integers[signed[at]] *= -1
        at = (np.arange(n_lines)[:, None] * n_cols + self._decimal_cols).ravel()
        k = frac_digits[at]
        # Up to 15 digits, a mark and a sign.
        decimals = _digit_values(a, starts[at], ends[at], 17, k) / 10.0**k
        decimals[signed[at]] *= -1.0
        return self._keep(integers.reshape(n_lines, len(integer_cols)),
                          decimals.reshape(n_lines, len(self._decimal_cols)), first_line)

    @property
    def _decimal_cols(self) -> list[int]:
        """The columns read as decimals: the joint angles, if any, and the distance."""
        assert self.fields is not None
        return [c for c, f in enumerate(self.fields) if f in _DECIMAL_FIELDS]

    def _fields_in(self, a: NDArray[np.uint8], newlines: NDArray[np.intp]) -> tuple[
            NDArray[np.intp], NDArray[np.intp], NDArray[np.bool_], NDArray[np.intp]] | None:
        """The fields of whole plain data lines: first and last byte, signed, digits after the mark; or None.

        Parameters
        ----------
        a : ndarray, shape (n_bytes,), uint8
            Lines of bytes of `_allowed` only, ``\\r`` only before ``\\n``.
        newlines : ndarray, shape (n_lines,), int
            Where each line ends.

        Returns
        -------
        tuple of ndarray, each shape (n_lines * n_cols,), or None
            None unless every line has the header's fields, each of at most
            10 digits (15 for a decimal: a joint angle or the distance), a sign
            only before a joint's digits and a decimal mark only between a
            decimal's.
        """
        assert self.fields is not None
        n_lines, n_cols = len(newlines), len(self.fields)
        token = self._classes[a] > _SEPARATOR
        padded = np.zeros(len(a) + 2, dtype=bool)
        padded[1:-1] = token
        starts = np.flatnonzero(token & ~padded[:-2])
        ends = np.flatnonzero(token & ~padded[2:])
        if len(starts) != n_lines * n_cols:
            return None
        # Line k's fields are tokens k * n_cols to (k + 1) * n_cols - 1: none before the previous newline, none
        # after its own.
        previous = np.concatenate(([-1], newlines[:-1]))
        if not (np.all(starts[::n_cols] > previous) and np.all(ends[n_cols - 1 :: n_cols] < newlines)):
            return None
        if self.is_csv:
            commas = np.flatnonzero(a == 44)
            if not np.all(np.bincount(np.searchsorted(newlines, commas), minlength=n_lines) == n_cols - 1):
                return None
        digit = (a >= 48) & (a <= 57)
        # A minus sign starts a count and has a digit after it.
        minus = np.flatnonzero(a == 45)
        minus_token = np.minimum(np.searchsorted(starts, minus), len(starts) - 1)
        if not (np.all(starts[minus_token] == minus) and np.all(digit[minus + 1]) and np.all(minus_token % n_cols < 6)):
            return None
        signed = np.zeros(len(starts), dtype=bool)
        signed[minus_token] = True
        # A decimal mark sits between digits, in a decimal column, once in a field.
        marks = np.flatnonzero(self._classes[a] == _MARK)
        mark_token = np.searchsorted(starts, marks, side="right") - 1
        if not (np.all(digit[marks - 1]) and np.all(digit[marks + 1])
                and np.all(np.isin(mark_token % n_cols, self._decimal_cols)) and np.all(np.diff(mark_token) > 0)):
            return None
        frac_digits = np.zeros(len(starts), dtype=np.intp)
        frac_digits[mark_token] = ends[mark_token] - marks
        digits = (ends - starts + 1 - signed - (frac_digits > 0)).reshape(n_lines, n_cols)
        if not np.all(digits <= np.array([15 if f in _DECIMAL_FIELDS else 10 for f in self.fields])):
            return None
        return starts, ends, signed, frac_digits

    def _keep(self, integers: NDArray[np.int64], decimals: NDArray[np.float64], first_line: int) -> bool:
        """Keep a block's rows if in range; False (nothing kept) if not.

        Parameters
        ----------
        integers : ndarray, shape (n_lines, n_integer_cols), int64
            Counts (if any), then the plane (if any).
        decimals : ndarray, shape (n_lines, n_decimal_cols)
            Joint angles in the file's unit (if any), then the distance in mm (but in a pose file).
        """
        n_lines = len(integers)
        joints: NDArray[np.int64] | NDArray[np.float64]
        if self.joint_unit.is_angle:
            joints = decimals[:, :6]
        else:
            joints, integers = integers[:, :6], integers[:, 6:]
            if np.any(joints < COUNT_MIN) or np.any(joints > COUNT_MAX):
                return False
        if self.has_plane:
            planes = integers[:, 0].astype(np.intp)
            if np.any(planes < 1) or np.any(planes > (PLANE_MAX if self.n_planes is None else self.n_planes)):
                return False
        else:
            planes = np.ones(n_lines, dtype=np.intp)
        distances = np.full(n_lines, np.nan) if self.is_pose_file else decimals[:, -1]
        rows = self._data_row + 1 + np.arange(n_lines, dtype=np.intp)
        lines = first_line + np.arange(n_lines, dtype=np.intp)
        self._data_row += n_lines
        bad = distances == 0.0
        if bad.any():
            self.bad_read_rows.extend(rows[bad].tolist())
            keep = ~bad
            joints, distances, planes = joints[keep], distances[keep], planes[keep]
            rows, lines = rows[keep], lines[keep]
        # Contiguous: a column slice of the block's table otherwise.
        self._parts.append(_Rows(joints.copy(), distances, planes, rows, lines))
        return True


#: Byte classes of the fast path: other bytes, then separators, then the bytes of a field.
_OTHER, _SEPARATOR, _DIGIT, _SIGN, _MARK = range(5)


def _byte_classes(is_csv: bool) -> NDArray[np.uint8]:
    """Class of each byte value, shape (256,): the decimal mark is ``.`` or, in text, ``,`` too."""
    classes = np.full(256, _OTHER, dtype=np.uint8)
    classes[list(b"\r\n" + (b"," if is_csv else b" \t"))] = _SEPARATOR
    classes[list(b"0123456789")] = _DIGIT
    classes[ord("-")] = _SIGN
    classes[list(b"." if is_csv else b".,")] = _MARK
    return classes


def _values_of_layout(table: NDArray[np.uint8], starts: NDArray[np.intp], ends: NDArray[np.intp],
                      signed: NDArray[np.bool_], frac_digits: NDArray[np.intp], decimal_cols: list[int]) -> tuple[
                          NDArray[np.int64], NDArray[np.float64]]:
    """Integers and decimals of lines that share one layout, from that of the first.

    Parameters
    ----------
    table : ndarray, shape (n_lines, width), uint8
        One line a row, every byte of the class of the first line's.
    starts, ends, signed, frac_digits : ndarray, shape (n_cols,)
        The first line's fields (`_TableReader._fields_in`).
    decimal_cols : list of int
        The columns read as decimals (joint angles, the distance).

    Returns
    -------
    integers : ndarray, shape (n_lines, n_cols - len(decimal_cols)), int64
        Every other column.
    decimals : ndarray, shape (n_lines, len(decimal_cols))
    """
    n_lines = len(table)
    integers = [np.zeros((n_lines, 0), dtype=np.int64)]
    decimals = [np.zeros((n_lines, 0))]
    for col in range(len(starts)):
        span = table[:, starts[col] : ends[col] + 1]
        digit = (span[0] >= 48) & (span[0] <= 57)
        places = (np.cumsum(digit[::-1])[::-1] - 1)[digit]
        value = (span[:, digit].astype(np.int64) - 48) @ _POWERS_OF_TEN[places]
        if col in decimal_cols:
            decimal = value / 10.0 ** frac_digits[col]
            decimals.append((-decimal if signed[col] else decimal)[:, None])
        else:
            integers.append((-value if signed[col] else value)[:, None])
    return np.concatenate(integers, axis=1), np.concatenate(decimals, axis=1)


def _digit_values(a: NDArray[np.uint8], starts: NDArray[np.intp], ends: NDArray[np.intp], width: int,
                  frac_digits: NDArray[np.intp] | None = None) -> NDArray[np.int64]:
    """The unsigned integer the digits of each field spell, a decimal mark skipped, shape (n,).

    Parameters
    ----------
    a : ndarray, shape (n_bytes,), uint8
    starts, ends : ndarray, shape (n,), int
        First and last byte of each field; its bytes other than digits (a
        sign, a decimal mark) count nothing.
    width : int
        At least the longest field.
    frac_digits : ndarray, shape (n,), int, optional
        Digits after the decimal mark (0: none).
    """
    from_end = np.arange(width - 1, -1, -1)
    index = ends[:, None] - from_end
    digits = a[np.maximum(index, 0)].astype(np.int64) - 48
    digits[(index < starts[:, None]) | (digits < 0) | (digits > 9)] = 0
    powers = _POWERS_OF_TEN[from_end]
    if frac_digits is None:
        return digits @ powers
    fraction = from_end < frac_digits[:, None]
    whole = np.where(fraction, 0, digits) @ powers
    # A whole part's digits sit one byte further from the end than their place, past the mark.
    return np.where(fraction, digits, 0) @ powers + np.where(frac_digits > 0, whole // 10, whole)


_POWERS_OF_TEN = 10 ** np.arange(17, dtype=np.int64)


def _read_table(path: Path, what: str, n_planes: int | None, poses: bool,
                touches: bool = False) -> tuple[_TableReader, _Rows]:
    reader = _TableReader(path, what, n_planes, poses, touches)
    try:
        with open(path, "rb") as f:
            rows = reader.read(_line_blocks(f.read))
    except OSError as exc:
        raise InputError(f"{path}: cannot read {what}: {exc.strerror or exc}") from None
    return reader, rows


def _touches(profile: Profile | None) -> bool:
    """Whether the profile's sample files are a probe's, rows of touches without a reading."""
    return profile is not None and not profile.measurement_kind.reads_distance


def _sample_set(reader: _TableReader, rows: _Rows, path: Path, profile: Profile | None) -> SampleSet:
    unit = reader.joint_unit
    joints = rows.joints if unit.to_si is None else np.asarray(rows.joints, dtype=float) * unit.to_si
    # A touch measures the tip's distance to its plate as 0.
    distances = np.zeros(len(rows.rows)) if reader.touches else rows.distances * 1e-3
    samples = SampleSet(joints, distances, rows.planes - 1, rows.rows, reader.bad_read_rows, [],
                        path, rows.lines, unit)
    if profile is not None and len(samples):
        samples = _exclude_beyond_limits(samples, profile)
    return samples


def load_samples(path: str | Path, profile: Profile | None = None) -> SampleSet:
    """Load a sample file.

    Parameters
    ----------
    path : str or Path
    profile : Profile, optional
        When given, rows whose counts lie far outside the joint limits are
        excluded with a warning, and plane numbers are checked against the
        profile's planes.

    Returns
    -------
    SampleSet

    Raises
    ------
    InputError
        Naming the file, line and column of the first malformed field.
    """
    path = Path(path)
    reader, rows = _read_table(path, "sample file", len(profile.planes) if profile is not None else None, False,
                               _touches(profile))
    return _sample_set(reader, rows, path, profile)


def samples_from_text(text: str, path: str | Path, profile: Profile | None = None) -> SampleSet:
    """Parse the text of a sample file; see `load_samples`."""
    path = Path(path)
    reader = _TableReader(path, "sample file", len(profile.planes) if profile is not None else None, False,
                          _touches(profile))
    rows = reader.read(_line_blocks(io.BytesIO(text.encode("utf-8", "surrogatepass")).read))
    return _sample_set(reader, rows, path, profile)


def _beyond_limits(joints: NDArray[np.int64] | NDArray[np.float64], unit: JointUnit,
                   profile: Profile) -> list[tuple[int, str]]:
    """Rows of `joints` (shape (n, 6), `SampleSet.joints`) far outside the joint limits, each with a message of
    its first such joint.

    Returns
    -------
    list of (int, str)
        Row index and ``"q2 = ... counts is ... deg, far outside ..."``.
    """
    found: list[tuple[int, str]] = []
    # In blocks of rows: the joint angles of millions of rows are never held at once.
    for start in range(0, len(joints), _LIMIT_ROWS):
        block = joints[start : start + _LIMIT_ROWS]
        qs = (np.asarray(block, dtype=float) if unit.is_angle else
              joints_from_counts(block, profile.zero, profile.gain, profile.coupling))
        outside = (qs < profile.joint_limits[:, 0] - LIMIT_MARGIN) | (qs > profile.joint_limits[:, 1] + LIMIT_MARGIN)
        for i in np.flatnonzero(outside.any(axis=1)):
            j = int(np.flatnonzero(outside[i])[0])
            lo_deg, hi_deg = np.degrees(profile.joint_limits[j])
            with np.errstate(over="ignore"):  # 1e308 rad is a finite reading, and a typo
                deg = f"{np.degrees(qs[i, j]):.1f} deg"
            reading = (f"{block[i, j]} counts is {deg}" if unit.to_si is None else
                       deg if unit is JointUnit.DEGREES else f"{block[i, j]:g} rad is {deg}")
            found.append((start + int(i), f"{unit.column(j + 1)} = {reading}, far outside joint {j + 1}'s limits "
                                          f"[{lo_deg:g}, {hi_deg:g}] deg (a typo?)"))
    return found


_LIMIT_ROWS = 1 << 16


def _exclude_beyond_limits(samples: SampleSet, profile: Profile) -> SampleSet:
    beyond = _beyond_limits(samples.joints, samples.joint_unit, profile)
    if not beyond:
        return samples
    warnings = list(samples.warnings)
    for i, message in beyond:
        warnings.append(f"{samples.where(i)}: {message}; row excluded")
    keep = np.ones(len(samples), dtype=bool)
    keep[[i for i, _ in beyond]] = False
    kept = samples.subset(keep)
    kept.warnings = warnings
    return kept


@dataclass
class PoseSet:
    """Poses to sample, from a pose file or a sample file.

    Attributes
    ----------
    counts : ndarray, shape (n_poses, 6), int64
    planes : ndarray, shape (n_poses,), int
        0-based plane each pose measures.
    lines : ndarray, shape (n_poses,), int
        1-based line of each pose in the file.
    warnings : list of str
        Rows of a sample file excluded, each naming its file and line.
    path : Path or None
    """

    counts: NDArray[np.int64]
    planes: NDArray[np.intp]
    lines: NDArray[np.intp]
    warnings: list[str] = field(default_factory=list)
    path: Path | None = None

    def __len__(self) -> int:
        return len(self.planes)

    def where(self, i: int) -> str:
        """``file:line`` of pose `i` (0-based)."""
        return f"{self.path}:{self.lines[i]}"


def load_poses(path: str | Path, profile: Profile) -> PoseSet:
    """Load the poses of a pose file, or of a sample file with its readings ignored.

    A pose file has the header ``q1 q2 q3 q4 q5 q6 plane`` (see `save_poses`).
    From a sample file, bad reads are left out (their poses did not reach the
    plate) and rows far outside the joint limits are excluded with a
    warning, as `load_samples` does.

    Parameters
    ----------
    path : str or Path
    profile : Profile
        Plane numbers and joint limits are checked against it.

    Returns
    -------
    PoseSet

    Raises
    ------
    InputError
        Naming the file and line of the first malformed row, or of counts far
        outside the joint limits in a pose file; or a file without poses.
    """
    path = Path(path)
    reader, rows = _read_table(path, "pose file", len(profile.planes), True)
    if not reader.is_pose_file:
        return _poses_of_samples(_sample_set(reader, rows, path, profile), path)
    poses = PoseSet(cast("NDArray[np.int64]", rows.joints), rows.planes - 1, rows.lines, [], path)
    beyond = _beyond_limits(poses.counts, JointUnit.COUNTS, profile)
    if beyond:
        i, message = beyond[0]
        raise InputError(f"{poses.where(i)}: {message}")
    if not len(poses):
        raise InputError(f"{path}: no poses in the file")
    return poses


def _poses_of_samples(samples: SampleSet, path: Path) -> PoseSet:
    unit = samples.joint_unit
    if unit.is_angle:
        raise InputError(f"{path}: holds {unit.noun} ({unit.column(1)} ..); poses are encoder counts (q1 ..), "
                         "the robot moves in counts")
    if not len(samples):
        raise InputError(f"{path}: no poses in the file (no sample with a reading)")
    return PoseSet(samples.counts, samples.planes, samples.lines, list(samples.warnings), path)


def save_poses(path: str | Path, counts: Iterable[Iterable[SupportsInt]], planes: Iterable[SupportsInt],
               comments: Iterable[str] = (), overwrite: bool = False) -> None:
    """Write a pose file (text, or CSV for a ``.csv`` path) whole (`planecal_core.files.atomic_write`).

    Parameters
    ----------
    path : str or Path
    counts : ndarray, shape (n_poses, 6), int
    planes : ndarray, shape (n_poses,), int
        0-based; written 1-based.
    comments : list of str
        Lines written as ``# ...`` after the header.
    overwrite : bool
        Replace an existing file; without it an existing file is an error.

    Raises
    ------
    InputError
        When the file exists (and `overwrite` is False) or cannot be written.
    """
    text = pose_file_text(counts, planes, Path(path).suffix.lower() == ".csv", comments)
    atomic_write(path, text, what="pose file", overwrite=overwrite)


def pose_file_text(counts: Iterable[Iterable[SupportsInt]], planes: Iterable[SupportsInt], is_csv: bool = False,
                   comments: Iterable[str] = (), row_comments: Iterable[str] | None = None) -> str:
    """The text of a pose file (`save_poses`).

    Parameters
    ----------
    counts : ndarray, shape (n_poses, 6), int
    planes : ndarray, shape (n_poses,), int
        0-based; written 1-based.
    is_csv : bool
        Comma-separated (else tab-separated).
    comments : list of str
        Lines written as ``# ...`` after the header.
    row_comments : list of str, optional
        One per pose, written as ``# ...`` before its row.

    Returns
    -------
    str
    """
    sep = "," if is_csv else "\t"
    rows = [sep.join([str(int(c)) for c in row] + [str(int(k) + 1)]) + "\n" for row, k in zip(counts, planes)]
    if row_comments is not None:
        rows = [f"# {c}\n{row}" for c, row in zip(row_comments, rows, strict=True)]
    return sep.join(POSE_COLUMNS) + "\n" + "".join(f"# {c}\n" for c in comments) + "".join(rows)


def format_row(counts: Iterable[SupportsInt], distance_mm: float | None, plane: int | None = None,
               is_csv: bool = False) -> str:
    """One data line of a sample file.

    Parameters
    ----------
    counts : array-like, shape (6,), int
    distance_mm : float or None
        None (or 0) writes a bad read.
    plane : int or None
        1-based; None for a file without the plane column.
    """
    dm = "0" if not distance_mm else f"{distance_mm:.5f}"
    fields = [str(int(c)) for c in counts] + [dm] + ([] if plane is None else [str(int(plane))])
    return ("," if is_csv else "\t").join(fields) + "\n"


def header_line(is_csv: bool = False) -> str:
    return ("," if is_csv else "\t").join(COLUMNS + ("plane",)) + "\n"


def touch_header_line(unit: JointUnit = JointUnit.DEGREES, is_csv: bool = False) -> str:
    """The header of a probe's sample file: ``q1_deg .. q6_deg plane`` (or the unit's columns)."""
    return ("," if is_csv else "\t").join([unit.column(j) for j in range(1, 7)] + ["plane"]) + "\n"


def format_touch_row(joints: Iterable[float], plane: int, decimals: int, is_csv: bool = False) -> str:
    """One data line of a probe's sample file: joint angles in the header's unit and the 1-based plate."""
    fields = [f"{float(q):.{decimals}f}" for q in joints] + [str(int(plane))]
    return ("," if is_csv else "\t").join(fields) + "\n"


class SampleWriter:
    """Appends samples to a file, each one on disk before `append` returns.

    The file is opened, and locked (``flock``, exclusive) for as long as the
    writer is open, when the writer is made: a second writer on the same file,
    in this process or another, is refused at once, so a run checks its file
    before anything moves and two runs never write into one file. A run that
    dies leaves every completed row; ``resume=True`` continues an existing
    file: a torn last line (a killed writer's), if any, is cut off first, and
    `rows_before` counts the rows after the cut. A new file gets its header
    with the first sample; a writer closed before any sample removes the
    file it created.

    Parameters
    ----------
    path : str or Path
    resume : bool
        Append to an existing file instead of refusing to overwrite it.
    comments : list of str
        Lines written as ``# ...`` after the header of a new file.

    Attributes
    ----------
    rows_before : int
        Data rows (bad reads included) already in a resumed file.
    warnings : list of str
        What the writer did to a resumed file (a torn line cut), naming it.

    Raises
    ------
    InputError
        A folder that does not exist, a file that cannot be written, an
        existing file without `resume`, a resumed file that is not a sample
        file, or a file another writer holds.
    """

    def __init__(self, path: str | Path, resume: bool = False, comments: Iterable[str] = ()) -> None:
        self.path = Path(path)
        self.is_csv = self.path.suffix.lower() == ".csv"
        self.rows_before = 0
        self.with_plane = True
        self.warnings: list[str] = []
        self._header: str | None = None
        self._created = False
        self._wrote = False
        self._fd: int | None = self._open_locked()
        try:
            exists = os.fstat(self._fd).st_size > 0
            if exists and not resume:
                raise InputError(f"{self.path}: file exists (continue it with --resume, or choose another name)")
            if exists:
                self._mend_last_line(self._fd)
                existing = load_samples(self.path)
                if existing.joint_unit.is_angle:
                    raise InputError(f"{self.path}: holds {existing.joint_unit.noun}; a sampling run writes encoder "
                                     "counts and cannot continue it")
                self.rows_before = len(existing) + existing.bad_reads
                self.with_plane = self._has_plane_column()
        except BaseException:
            self.close()
            raise
        # Written with the first sample: a run that never samples leaves no file behind.
        self._header = None if exists else header_line(self.is_csv) + "".join(
            f"# {c}\n" for c in comments)

    def _open_locked(self) -> int:
        """The file's descriptor, opened for appending and locked; created when missing."""
        folder = self.path.parent
        if not folder.is_dir():
            raise InputError(f"{self.path}: cannot write sample file: folder {folder} does not exist")
        flags = os.O_RDWR | os.O_APPEND | os.O_CLOEXEC
        for _ in range(3):
            try:
                try:
                    fd = os.open(self.path, flags | os.O_CREAT | os.O_EXCL, 0o644)
                    created = True
                except FileExistsError:
                    fd = os.open(self.path, flags)
                    created = False
            except FileNotFoundError:
                continue  # removed between the two opens: try again
            except OSError as exc:
                raise InputError(f"{self.path}: cannot write sample file: {exc.strerror or exc}") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                raise InputError(f"{self.path}: in use by another sampling run (the file is locked); wait for it "
                                 "to end, or choose another file") from None
            except OSError as exc:
                os.close(fd)
                raise InputError(f"{self.path}: cannot lock sample file: {exc.strerror or exc}") from None
            # The writer that held the lock may have removed the file (it wrote nothing into it):
            # a lock on a removed file guards nothing.
            try:
                same = os.path.samestat(os.fstat(fd), os.stat(self.path))
            except FileNotFoundError:
                same = False
            if same:
                self._created = created
                return fd
            os.close(fd)
        raise InputError(f"{self.path}: cannot lock sample file: it keeps being replaced")

    def _mend_last_line(self, fd: int) -> None:
        """End the file with a newline, cutting a last row torn by a killed writer."""
        data = self.path.read_bytes()
        if data.endswith(b"\n"):
            return
        try:
            samples_from_text(data.decode("utf-8") + "\n", self.path)
        except (InputError, UnicodeDecodeError):
            keep = data.rfind(b"\n") + 1
            os.ftruncate(fd, keep)
            os.fsync(fd)
            line = data.count(b"\n") + 1
            self.warnings.append(f"{self.path}:{line}: torn last line {data[keep:]!r} cut off")
        else:
            os.write(fd, b"\n")

    def _has_plane_column(self) -> bool:
        with open(self.path, encoding="utf-8") as f:
            for line in f:
                if line.strip() and not line.lstrip().startswith("#"):
                    return len(_split(line.strip(), self.is_csv)) == 8
        return True

    def _write(self, text: str) -> None:
        assert self._fd is not None, "write after close"
        if self._header is not None:
            text, self._header = self._header + text, None
        os.write(self._fd, text.encode("utf-8"))
        os.fsync(self._fd)
        self._wrote = True

    def append(self, counts: Iterable[SupportsInt], distance_mm: float | None, plane: int = 1) -> None:
        """Write one sample (``distance_mm`` None or 0 for a bad read) and flush it."""
        if not self.with_plane and plane != 1:
            raise InputError(f"{self.path}: has no plane column, cannot record a sample of plane {plane}")
        self._write(format_row(counts, distance_mm, plane if self.with_plane else None, self.is_csv))

    def close(self) -> None:
        """Close and unlock the file (removed when this writer created it and wrote nothing). Safe twice."""
        if self._fd is None:
            return
        if self._created and not self._wrote:
            # Still locked: a writer waiting on this file sees it gone and starts afresh.
            with contextlib.suppress(FileNotFoundError):
                os.unlink(self.path)
        os.close(self._fd)
        self._fd = None

    def __enter__(self) -> Self:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 traceback: TracebackType | None) -> None:
        self.close()
