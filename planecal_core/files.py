"""Writing files so that nothing is lost: a temporary file, fsync, rename.

Every file planecal writes whole (profiles, pose files, truths, reports,
their JSON) goes through `atomic_write`: the text goes to a temporary file in
the target's folder, is synced to the disk and renamed over the target, and
the folder is synced, so a crash, a full disk or a write limit leaves either
the old file or the new one, never a torn one. An existing file is replaced
only when the caller says so; it can keep the old file as a backup.

JSON goes through `dumps_json`, which writes ``null`` for a number that is
not finite: JSON has no NaN or Infinity.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InputError

#: The suffix added to a file's name for the copy kept when it is overwritten.
BACKUP_SUFFIX = ".bak"


def backup_path(path: Path) -> Path:
    """Where `atomic_write` keeps the previous content of `path` (``name.bak``)."""
    return path.with_name(path.name + BACKUP_SUFFIX)


def atomic_write(path: str | Path, data: str | bytes, *, what: str, overwrite: bool = False,
                 backup: bool = False) -> Path | None:
    """Write a whole file through a synced temporary file and a rename.

    Parameters
    ----------
    path : str or Path
        The target.
    data : str or bytes
        Text is written as UTF-8.
    what : str
        What the file is, for error messages (``"profile"``, ``"report"``).
    overwrite : bool
        Replace an existing file; without it an existing file is an error.
    backup : bool
        When replacing, keep the previous file as ``path.bak`` (replacing an
        older backup).

    Returns
    -------
    Path or None
        The backup written, if any.

    Raises
    ------
    InputError
        The file exists and `overwrite` is False, its folder does not exist,
        or the disk refuses the write; the target is then unchanged.
    """
    path = Path(path)
    payload = data.encode("utf-8") if isinstance(data, str) else data
    folder = path.parent
    if not folder.is_dir():
        raise InputError(f"{path}: cannot write {what}: folder {folder} does not exist")
    exists = path.exists()
    if exists and not overwrite:
        raise InputError(f"{path}: file exists (overwrite it explicitly, or choose another name)")
    if exists and path.is_dir():
        raise InputError(f"{path}: cannot write {what}: it is a folder")
    fd, temporary = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    try:
        with os.fdopen(fd, "wb") as stream:
            stream.write(payload)
            stream.flush()
            os.fsync(stream.fileno())
        if exists:
            # Keep the permissions of the file being replaced.
            os.chmod(temporary, path.stat().st_mode & 0o7777)
        else:
            os.chmod(temporary, 0o644)
        saved = None
        if exists and backup:
            saved = backup_path(path)
            _keep_backup(path, saved)
        os.replace(temporary, path)
    except OSError as exc:
        Path(temporary).unlink(missing_ok=True)
        raise InputError(f"{path}: cannot write {what}: {exc.strerror or exc}") from None
    _sync_folder(folder)
    return saved


def _keep_backup(path: Path, saved: Path) -> None:
    """Keep `path`'s file as `saved` while it stays at `path` until the rename over it (a hard link).

    Renaming it away first left no file at `path` until the new one was renamed there: a crash in
    between lost the name. Where there are no hard links, it is renamed as before.
    """
    link = saved.with_name(f".{saved.name}.{os.getpid()}.link")
    try:
        link.unlink(missing_ok=True)
        os.link(path, link)
    except OSError:
        os.replace(path, saved)
        return
    os.replace(link, saved)


def _sync_folder(folder: Path) -> None:
    """Sync a folder so that a rename in it is on the disk (not every system allows it)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def json_ready(value: Any) -> Any:
    """`value` with numpy types made plain and every non-finite number made None.

    Parameters
    ----------
    value : dict, list, tuple, number, str, bool, None or numpy array/scalar

    Returns
    -------
    The same structure of plain Python values.
    """
    if isinstance(value, Mapping):
        return {str(k): json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    if isinstance(value, np.ndarray):
        return json_ready(value.tolist())
    if isinstance(value, np.generic):
        return json_ready(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def dumps_json(value: Any, indent: int | None = 2) -> str:
    """JSON text of `value`, with ``null`` for every NaN or infinity (see `json_ready`)."""
    return json.dumps(json_ready(value), indent=indent, allow_nan=False)
