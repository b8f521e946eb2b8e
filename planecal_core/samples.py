"""Sample files: encoder counts and laser distances (seed 7.1.4).

Two formats:

* text (any suffix but ``.csv``): a header ``q1 q2 q3 q4 q5 q6 Dm [plane]``,
  fields separated by tabs or spaces, counts as integers, ``Dm`` in mm with
  ``.`` or ``,`` as decimal mark (the lab's LabVIEW wrote ``92,52``);
* CSV (``.csv``): the same header comma-separated, ``.`` decimals.

``plane`` is a 1-based index into the profile's planes (default 1). Lines
starting with ``#`` are comments. ``Dm = 0`` is a bad read (out of range).
Distances are converted to metres on loading.

Pose files (`load_poses`, `save_poses`) list poses to sample, without
readings: the header ``q1 q2 q3 q4 q5 q6 plane``, the same separators and
comments (``planecal plan --out``, ``planecal sample --poses``).
"""

from __future__ import annotations

import contextlib
import csv
import fcntl
import io
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Self, SupportsInt

import numpy as np
from numpy.typing import NDArray

from .encoder import joints_from_counts
from .errors import InputError

if TYPE_CHECKING:
    from types import TracebackType

    from .profile import Profile

COLUMNS = ("q1", "q2", "q3", "q4", "q5", "q6", "Dm")
POSE_COLUMNS = ("q1", "q2", "q3", "q4", "q5", "q6", "plane")
#: Readings beyond a joint limit by more than this are typos, not poses (rad).
LIMIT_MARGIN = np.radians(5.0)


@dataclass
class SampleSet:
    """Samples loaded from one file.

    Attributes
    ----------
    counts : ndarray, shape (n_samples, 6), int64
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
    """

    counts: NDArray[np.int64]
    distances: NDArray[np.float64]
    planes: NDArray[np.intp]
    rows: NDArray[np.intp]
    bad_read_rows: list[int] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    path: Path | None = None

    def __len__(self) -> int:
        return len(self.distances)

    @property
    def bad_reads(self) -> int:
        """Number of bad reads (``Dm = 0``) in the file."""
        return len(self.bad_read_rows)

    def subset(self, index: NDArray[np.intp] | NDArray[np.bool_]) -> SampleSet:
        """The samples at `index` (an integer array or boolean mask)."""
        return SampleSet(
            self.counts[index], self.distances[index], self.planes[index], self.rows[index],
            list(self.bad_read_rows), list(self.warnings), self.path,
        )


def _split(line: str, is_csv: bool) -> list[str]:
    if is_csv:
        return next(csv.reader([line]))
    return line.split()


def _parse_header(fields: Sequence[str], where: str) -> bool:
    names = [f.strip() for f in fields]
    lowered = [n.lower() for n in names]
    expected = [c.lower() for c in COLUMNS]
    if lowered[:7] != expected or len(names) > 8 or (len(names) == 8 and lowered[7] != "plane"):
        raise InputError(f"{where}: expected the header 'q1 q2 q3 q4 q5 q6 Dm [plane]', got {' '.join(names)!r}")
    return len(names) == 8


def _read_text(path: Path, what: str) -> str:
    try:
        return path.read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError(f"{path}: cannot read {what}: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a text {what}") from None


def _parse_counts(fields: Sequence[str], where: str) -> list[int]:
    counts: list[int] = []
    for col in range(6):
        value = fields[col].strip()
        try:
            counts.append(int(value))
        except ValueError:
            raise InputError(
                f"{where}: column {col + 1} (q{col + 1}): expected an integer encoder count, got {value!r}"
            ) from None
    return counts


def _parse_plane(text: str, where: str, column: int, n_planes: int | None) -> int:
    """1-based plane number of a field, checked against `n_planes` (None: unchecked)."""
    value = text.strip()
    try:
        plane = int(value)
    except ValueError:
        plane = 0
    if plane < 1 or (n_planes is not None and plane > n_planes):
        limit = f"1 to {n_planes}" if n_planes else "1 or more"
        raise InputError(f"{where}: column {column} (plane): expected a plane number {limit}, got {value!r}")
    return plane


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
    return samples_from_text(_read_text(path, "sample file"), path, profile)


def samples_from_text(text: str, path: str | Path, profile: Profile | None = None) -> SampleSet:
    """Parse the text of a sample file; see `load_samples`."""
    is_csv = Path(path).suffix.lower() == ".csv"
    n_planes = len(profile.planes) if profile is not None else None
    has_plane: bool | None = None
    counts: list[list[int]] = []
    distances: list[float] = []
    planes: list[int] = []
    rows: list[int] = []
    bad: list[int] = []
    warnings: list[str] = []
    data_row = 0
    for lineno, line in enumerate(io.StringIO(text), start=1):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        where = f"{path}:{lineno}"
        fields = _split(stripped, is_csv)
        if has_plane is None:
            has_plane = _parse_header(fields, where)
            continue
        data_row += 1
        width = 8 if has_plane else 7
        if len(fields) != width:
            raise InputError(f"{where}: expected {width} fields, got {len(fields)}")
        row_counts = _parse_counts(fields, where)
        dm_text = fields[6].strip()
        try:
            dm = float(dm_text if is_csv else dm_text.replace(",", "."))
        except ValueError:
            dm = float("nan")
        if not np.isfinite(dm) or dm < 0 or "_" in dm_text:
            raise InputError(f"{where}: column 7 (Dm): expected a distance in mm >= 0, got {dm_text!r}")
        plane = _parse_plane(fields[7], where, 8, n_planes) if has_plane else 1
        if dm == 0.0:
            bad.append(data_row)
            continue
        counts.append(row_counts)
        distances.append(dm * 1e-3)
        planes.append(plane - 1)
        rows.append(data_row)
    if has_plane is None:
        raise InputError(f"{path}: no header line 'q1 q2 q3 q4 q5 q6 Dm [plane]' found")
    samples = SampleSet(
        np.array(counts, dtype=np.int64).reshape(-1, 6),
        np.array(distances, dtype=float),
        np.array(planes, dtype=int),
        np.array(rows, dtype=int),
        bad,
        warnings,
        Path(path),
    )
    if profile is not None and len(samples):
        samples = _exclude_beyond_limits(samples, profile, text)
    return samples


def _beyond_limits(counts: NDArray[np.int64], profile: Profile) -> list[tuple[int, str]]:
    """Rows of `counts` (shape (n, 6)) far outside the joint limits, each with a message of its first such joint.

    Returns
    -------
    list of (int, str)
        Row index and ``"q2 = ... counts is ... deg, far outside ..."``.
    """
    qs = joints_from_counts(counts, profile.zero, profile.gain, profile.coupling)
    outside = (qs < profile.joint_limits[:, 0] - LIMIT_MARGIN) | (qs > profile.joint_limits[:, 1] + LIMIT_MARGIN)
    found: list[tuple[int, str]] = []
    for i in np.flatnonzero(outside.any(axis=1)):
        j = int(np.flatnonzero(outside[i])[0])
        lo_deg, hi_deg = np.degrees(profile.joint_limits[j])
        found.append((int(i), f"q{j + 1} = {counts[i, j]} counts is {np.degrees(qs[i, j]):.1f} deg, far outside "
                              f"joint {j + 1}'s limits [{lo_deg:g}, {hi_deg:g}] deg (a typo?)"))
    return found


def _exclude_beyond_limits(samples: SampleSet, profile: Profile, text: str) -> SampleSet:
    beyond = _beyond_limits(samples.counts, profile)
    if not beyond:
        return samples
    line_of_row = _line_numbers(text)
    warnings = list(samples.warnings)
    for i, message in beyond:
        warnings.append(f"{samples.path}:{line_of_row[samples.rows[i]]}: {message}; row excluded")
    keep = np.ones(len(samples), dtype=bool)
    keep[[i for i, _ in beyond]] = False
    kept = samples.subset(keep)
    kept.warnings = warnings
    return kept


def _line_numbers(text: str) -> dict[int, int]:
    """Map 1-based data rows to 1-based line numbers."""
    out: dict[int, int] = {}
    seen_header, row = False, 0
    for lineno, line in enumerate(io.StringIO(text), start=1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        if not seen_header:
            seen_header = True
            continue
        row += 1
        out[row] = lineno
    return out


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
    text = _read_text(path, "pose file")
    is_csv = path.suffix.lower() == ".csv"
    header: list[str] | None = None
    counts: list[list[int]] = []
    planes: list[int] = []
    lines: list[int] = []
    for lineno, line in enumerate(io.StringIO(text), start=1):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        where = f"{path}:{lineno}"
        fields = [f.strip() for f in _split(stripped, is_csv)]
        if header is None:
            header = [f.lower() for f in fields]
            if header[:7] == [c.lower() for c in COLUMNS]:
                return _poses_of_samples(text, path, profile)
            if header != list(POSE_COLUMNS):
                raise InputError(f"{where}: expected the header 'q1 q2 q3 q4 q5 q6 plane' (a pose file) or "
                                 f"'q1 q2 q3 q4 q5 q6 Dm [plane]' (a sample file), got {' '.join(fields)!r}")
            continue
        if len(fields) != 7:
            raise InputError(f"{where}: expected 7 fields (q1 .. q6 plane), got {len(fields)}")
        counts.append(_parse_counts(fields, where))
        planes.append(_parse_plane(fields[6], where, 7, len(profile.planes)) - 1)
        lines.append(lineno)
    if header is None:
        raise InputError(f"{path}: no header line 'q1 q2 q3 q4 q5 q6 plane' found")
    poses = PoseSet(np.array(counts, dtype=np.int64).reshape(-1, 6), np.array(planes, dtype=int),
                    np.array(lines, dtype=int), [], path)
    beyond = _beyond_limits(poses.counts, profile)
    if beyond:
        i, message = beyond[0]
        raise InputError(f"{poses.where(i)}: {message}")
    if not len(poses):
        raise InputError(f"{path}: no poses in the file")
    return poses


def _poses_of_samples(text: str, path: Path, profile: Profile) -> PoseSet:
    samples = samples_from_text(text, path, profile)
    if not len(samples):
        raise InputError(f"{path}: no poses in the file (no sample with a reading)")
    line_of_row = _line_numbers(text)
    return PoseSet(samples.counts, samples.planes, np.array([line_of_row[r] for r in samples.rows], dtype=int),
                   list(samples.warnings), path)


def save_poses(path: str | Path, counts: Iterable[Iterable[SupportsInt]], planes: Iterable[SupportsInt],
               comments: Iterable[str] = ()) -> None:
    """Write a pose file (text, or CSV for a ``.csv`` path).

    Parameters
    ----------
    path : str or Path
    counts : ndarray, shape (n_poses, 6), int
    planes : ndarray, shape (n_poses,), int
        0-based; written 1-based.
    comments : list of str
        Lines written as ``# ...`` after the header.

    Raises
    ------
    InputError
        When the file cannot be written.
    """
    sep = "," if Path(path).suffix.lower() == ".csv" else "\t"
    text = sep.join(POSE_COLUMNS) + "\n" + "".join(f"# {c}\n" for c in comments)
    text += "".join(sep.join([str(int(c)) for c in row] + [str(int(k) + 1)]) + "\n" for row, k in zip(counts, planes))
    try:
        Path(path).write_text(text, encoding="utf-8")
    except OSError as exc:
        raise InputError(f"{path}: cannot write pose file: {exc.strerror or exc}") from None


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
