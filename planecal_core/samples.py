"""Sample files: encoder counts and laser distances (seed 7.1.4).

Two formats:

* text (any suffix but ``.csv``): a header ``q1 q2 q3 q4 q5 q6 Dm [plane]``,
  fields separated by tabs or spaces, counts as integers, ``Dm`` in mm with
  ``.`` or ``,`` as decimal mark (the lab's LabVIEW wrote ``92,52``);
* CSV (``.csv``): the same header comma-separated, ``.`` decimals.

``plane`` is a 1-based index into the profile's planes (default 1). Lines
starting with ``#`` are comments. ``Dm = 0`` is a bad read (out of range).
Distances are converted to metres on loading.
"""

from __future__ import annotations

import csv
import io
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .encoder import joints_from_counts
from .errors import InputError

COLUMNS = ("q1", "q2", "q3", "q4", "q5", "q6", "Dm")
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

    counts: np.ndarray
    distances: np.ndarray
    planes: np.ndarray
    rows: np.ndarray
    bad_read_rows: list = field(default_factory=list)
    warnings: list = field(default_factory=list)
    path: Path | None = None

    def __len__(self):
        return len(self.distances)

    @property
    def bad_reads(self):
        """Number of bad reads (``Dm = 0``) in the file."""
        return len(self.bad_read_rows)

    def subset(self, index):
        """The samples at `index` (an integer array or boolean mask)."""
        return SampleSet(
            self.counts[index], self.distances[index], self.planes[index], self.rows[index],
            list(self.bad_read_rows), list(self.warnings), self.path,
        )


def _split(line, is_csv):
    if is_csv:
        return next(csv.reader([line]))
    return line.split()


def _parse_header(fields, where):
    names = [f.strip() for f in fields]
    lowered = [n.lower() for n in names]
    expected = [c.lower() for c in COLUMNS]
    if lowered[:7] != expected or len(names) > 8 or (len(names) == 8 and lowered[7] != "plane"):
        raise InputError(f"{where}: expected the header 'q1 q2 q3 q4 q5 q6 Dm [plane]', got {' '.join(names)!r}")
    return len(names) == 8


def load_samples(path, profile=None):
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
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError(f"{path}: cannot read sample file: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a text sample file") from None
    return samples_from_text(text, path, profile)


def samples_from_text(text, path, profile=None):
    """Parse the text of a sample file; see `load_samples`."""
    is_csv = Path(path).suffix.lower() == ".csv"
    has_plane = None
    counts, distances, planes, rows, bad, warnings = [], [], [], [], [], []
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
        row_counts = []
        for col in range(6):
            value = fields[col].strip()
            try:
                row_counts.append(int(value))
            except ValueError:
                raise InputError(
                    f"{where}: column {col + 1} (q{col + 1}): expected an integer encoder count, got {value!r}"
                ) from None
        dm_text = fields[6].strip()
        try:
            dm = float(dm_text if is_csv else dm_text.replace(",", "."))
        except ValueError:
            dm = float("nan")
        if not np.isfinite(dm) or dm < 0 or "_" in dm_text:
            raise InputError(f"{where}: column 7 (Dm): expected a distance in mm >= 0, got {dm_text!r}")
        plane = 1
        if has_plane:
            value = fields[7].strip()
            try:
                plane = int(value)
            except ValueError:
                plane = 0
            n_planes = len(profile.planes) if profile is not None else None
            if plane < 1 or (n_planes is not None and plane > n_planes):
                limit = f"1 to {n_planes}" if n_planes else "1 or more"
                raise InputError(f"{where}: column 8 (plane): expected a plane number {limit}, got {value!r}")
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


def _exclude_beyond_limits(samples, profile, text):
    qs = joints_from_counts(samples.counts, profile.zero, profile.gain, profile.coupling)
    lo = profile.joint_limits[:, 0] - LIMIT_MARGIN
    hi = profile.joint_limits[:, 1] + LIMIT_MARGIN
    outside = (qs < lo) | (qs > hi)
    bad_rows = np.flatnonzero(outside.any(axis=1))
    if not len(bad_rows):
        return samples
    line_of_row = _line_numbers(text)
    warnings = list(samples.warnings)
    for i in bad_rows:
        j = int(np.flatnonzero(outside[i])[0])
        lo_deg, hi_deg = np.degrees(profile.joint_limits[j])
        warnings.append(
            f"{samples.path}:{line_of_row[samples.rows[i]]}: q{j + 1} = {samples.counts[i, j]} counts is "
            f"{np.degrees(qs[i, j]):.1f} deg, far outside joint {j + 1}'s limits "
            f"[{lo_deg:g}, {hi_deg:g}] deg (a typo?); row excluded"
        )
    keep = np.ones(len(samples), dtype=bool)
    keep[bad_rows] = False
    kept = samples.subset(keep)
    kept.warnings = warnings
    return kept


def _line_numbers(text):
    """Map 1-based data rows to 1-based line numbers."""
    out, seen_header, row = {}, False, 0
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


def format_row(counts, distance_mm, plane=None, is_csv=False):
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


def header_line(is_csv=False):
    return ("," if is_csv else "\t").join(COLUMNS + ("plane",)) + "\n"


class SampleWriter:
    """Appends samples to a file, each one on disk before `append` returns.

    A run that dies leaves every completed row; ``resume=True`` continues an
    existing file (a torn last line, if any, is cut off).

    Parameters
    ----------
    path : str or Path
    resume : bool
        Append to an existing file instead of refusing to overwrite it.
    comments : list of str
        Lines written as ``# ...`` after the header of a new file.
    """

    def __init__(self, path, resume=False, comments=()):
        self.path = Path(path)
        self.is_csv = self.path.suffix.lower() == ".csv"
        self.rows_before = 0
        self.with_plane = True
        exists = self.path.exists() and self.path.stat().st_size > 0
        if exists and not resume:
            raise InputError(f"{self.path}: file exists (use resume to continue it, or choose another name)")
        if exists:
            self._mend_last_line()
            existing = load_samples(self.path)
            self.rows_before = len(existing) + existing.bad_reads
            self.with_plane = self._has_plane_column()
        try:
            self._fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        except OSError as exc:
            raise InputError(f"{self.path}: cannot write sample file: {exc.strerror}") from None
        if not exists:
            self._write(header_line(self.is_csv) + "".join(f"# {c}\n" for c in comments))

    def _mend_last_line(self):
        """End the file with a newline, cutting a last row torn by a killed writer."""
        data = self.path.read_bytes()
        if data.endswith(b"\n"):
            return
        try:
            samples_from_text(data.decode("utf-8") + "\n", self.path)
        except (InputError, UnicodeDecodeError):
            with open(self.path, "r+b") as f:
                f.truncate(data.rfind(b"\n") + 1)
        else:
            with open(self.path, "ab") as f:
                f.write(b"\n")

    def _has_plane_column(self):
        with open(self.path, encoding="utf-8") as f:
            for line in f:
                if line.strip() and not line.lstrip().startswith("#"):
                    return len(_split(line.strip(), self.is_csv)) == 8
        return True

    def _write(self, text):
        os.write(self._fd, text.encode("utf-8"))
        os.fsync(self._fd)

    def append(self, counts, distance_mm, plane=1):
        """Write one sample (``distance_mm`` None or 0 for a bad read) and flush it."""
        if not self.with_plane and plane != 1:
            raise InputError(f"{self.path}: has no plane column, cannot record a sample of plane {plane}")
        self._write(format_row(counts, distance_mm, plane if self.with_plane else None, self.is_csv))

    def close(self):
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
