"""Where profiles are: the packaged ones, the working folder's and the user's, and a profile by name.

The profiles of the repository's ``profiles/`` folder are installed with
planecal (as the data package ``planecal_profiles``), so an installed
``planecal`` finds them from any folder::

    find_profile("nachi_mc70")                 # a packaged profile, by name
    find_profile("profiles/nachi_mc70.toml")   # a file, by path
    profile_dirs()                             # packaged, ./profiles, the user's folder

A name is a bare word without a folder or a suffix; it is looked for as
``NAME.toml`` in `profile_dirs`, in that order.
"""

from __future__ import annotations

import os
from importlib.resources import files
from pathlib import Path

from .errors import InputError

PROFILE_SUFFIX = ".toml"
#: The data package the profiles are installed as (pyproject.toml maps it onto ``profiles/``).
PACKAGE = "planecal_profiles"


def packaged_dir() -> Path:
    """The folder of the profiles installed with planecal."""
    return Path(str(files(PACKAGE)))


def config_dir() -> Path:
    """The user's planecal folder: ``$XDG_CONFIG_HOME/planecal`` (``~/.config/planecal``)."""
    base = os.environ.get("XDG_CONFIG_HOME") or Path.home() / ".config"
    return Path(base) / "planecal"


def profile_dirs() -> list[Path]:
    """The packaged profiles, ``profiles/`` of the working folder, then the user's; each folder once.

    In a checkout the working folder's ``profiles/`` is the packaged folder
    itself: it is listed once, as the packaged one.
    """
    dirs: list[Path] = []
    seen: set[Path] = set()
    for folder in (packaged_dir(), Path("profiles"), config_dir() / "profiles"):
        key = folder.resolve()
        if key not in seen:
            seen.add(key)
            dirs.append(folder)
    return dirs


def is_packaged(path: Path) -> bool:
    """`path` is one of the packaged profiles (or their folder)."""
    return Path(path).resolve().is_relative_to(packaged_dir().resolve())


def profile_names(dirs: list[Path] | None = None) -> list[str]:
    """The names of the profiles in `dirs` (default `profile_dirs`), each once, in the order found."""
    names: list[str] = []
    for folder in profile_dirs() if dirs is None else dirs:
        if folder.is_dir():
            names.extend(p.stem for p in sorted(folder.glob(f"*{PROFILE_SUFFIX}")) if p.stem not in names)
    return names


def find_profile(name_or_path: str | Path, dirs: list[Path] | None = None) -> Path:
    """The file of a profile named by its path or by its name.

    Parameters
    ----------
    name_or_path : str or Path
        A path (used as it is, found or not: loading it says what is wrong),
        or a name such as ``nachi_mc70`` (no folder, no suffix).
    dirs : list of Path, optional
        Where names are looked for, in order (default `profile_dirs`).

    Returns
    -------
    Path

    Raises
    ------
    InputError
        A name that no folder holds a profile of.
    """
    path = Path(name_or_path)
    if path.exists() or path.parent != Path(".") or path.suffix:
        return path
    folders = profile_dirs() if dirs is None else dirs
    for folder in folders:
        candidate = folder / f"{path.name}{PROFILE_SUFFIX}"
        if candidate.is_file():
            return candidate
    raise InputError(f"profile {str(name_or_path)!r}: no such file, and no profile of that name (there are: "
                     f"{', '.join(profile_names(folders)) or 'none'})")


__all__ = ["PACKAGE", "PROFILE_SUFFIX", "config_dir", "find_profile", "is_packaged", "packaged_dir",
           "profile_dirs", "profile_names"]
