"""Whole-file writes through a synced temporary file and a rename; JSON without NaN."""

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from planecal_core.errors import InputError
from planecal_core.files import atomic_write, backup_path, dumps_json


def test_a_new_file_is_written_and_an_existing_one_only_when_asked(tmp_path):
    target = tmp_path / "p.toml"
    assert atomic_write(target, "one\n", what="profile") is None
    assert target.read_text() == "one\n"
    with pytest.raises(InputError, match=r"p\.toml: file exists"):
        atomic_write(target, "two\n", what="profile")
    assert target.read_text() == "one\n"
    assert atomic_write(target, "two\n", what="profile", overwrite=True) is None
    assert target.read_text() == "two\n"
    saved = atomic_write(target, "three\n", what="profile", overwrite=True, backup=True)
    assert saved == backup_path(target) and saved.read_text() == "two\n" and target.read_text() == "three\n"
    # Nothing of the temporary files is left beside it.
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.toml", "p.toml.bak"]


def test_a_missing_folder_is_named(tmp_path):
    with pytest.raises(InputError, match=r"cannot write report: folder .*nowhere does not exist"):
        atomic_write(tmp_path / "nowhere" / "r.md", "x", what="report")


def test_a_write_that_fails_part_way_leaves_the_old_file(tmp_path):
    # A file-size limit of 1 KiB (ulimit -f 1) stops the write of 4 KiB part way.
    target = tmp_path / "p.toml"
    target.write_text("old\n")
    script = (
        "import resource, signal, sys\n"
        "signal.signal(signal.SIGXFSZ, signal.SIG_IGN)\n"
        "resource.setrlimit(resource.RLIMIT_FSIZE, (1024, 1024))\n"
        "from planecal_core.files import atomic_write\n"
        "from planecal_core.errors import InputError\n"
        "try:\n"
        f"    atomic_write({str(target)!r}, 'x' * 4096, what='profile', overwrite=True, backup=True)\n"
        "except InputError as exc:\n"
        "    print(exc)\n"
        "    sys.exit(2)\n"
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60)
    assert done.returncode == 2, done.stderr
    assert "cannot write profile" in done.stdout
    assert target.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.toml"]


def test_json_has_null_for_every_number_that_is_not_finite():
    data = {"a": math.nan, "b": [1.0, math.inf, -math.inf], "c": np.array([1.5, np.nan]), "d": np.float64(2.0),
            "e": (np.int64(3), None, "s")}
    text = dumps_json(data)
    assert "NaN" not in text and "Infinity" not in text
    assert json.loads(text) == {"a": None, "b": [1.0, None, None], "c": [1.5, None], "d": 2.0, "e": [3, None, "s"]}


def test_the_old_file_keeps_its_name_until_the_new_one_replaces_it(tmp_path, monkeypatch):
    # The backup was made by renaming the old file away: a failure (or a crash) before the new file's
    # rename left no file under the target's name.
    from planecal_core import files

    target = tmp_path / "p.toml"
    target.write_text("old\n")
    replace = os.replace

    def replace_then_fail(src, dst):
        if Path(dst) == target:
            raise OSError(5, "Input/output error")
        replace(src, dst)

    monkeypatch.setattr(files.os, "replace", replace_then_fail)
    with pytest.raises(InputError, match=r"p\.toml: cannot write profile: Input/output error"):
        atomic_write(target, "new\n", what="profile", overwrite=True, backup=True)
    assert target.read_text() == "old\n"
    assert backup_path(target).read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.toml", "p.toml.bak"]


def test_every_json_planecal_writes_goes_through_dumps_json():
    # analyze --json used json.dump and printed NaN for figures without degrees of freedom.
    root = Path(__file__).resolve().parents[1]
    found = [f"{path.relative_to(root)}:{n}" for package in ("planecal_core", "planecal_tui")
             for path in sorted((root / package).rglob("*.py")) if path.name != "files.py"
             for n, line in enumerate(path.read_text().splitlines(), 1) if "json.dump" in line]
    assert found == []
