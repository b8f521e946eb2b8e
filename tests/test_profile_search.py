"""Profiles installed with planecal: found by name from any folder; what the package ships."""

import json
import tomllib
from pathlib import Path

import pytest

from planecal_core.cli import main
from planecal_core.errors import InputError
from planecal_core.profile_search import find_profile, packaged_dir, profile_dirs, profile_names
from tests.support.paths import EXAMPLE_SAMPLES, MC70, ROOT, UR5


def test_a_profile_is_found_by_name_from_another_folder(monkeypatch, tmp_path, capsys):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "config"))
    assert find_profile("nachi_mc70") == packaged_dir() / "nachi_mc70.toml"
    assert (packaged_dir() / "nachi_mc70.toml").read_bytes() == MC70.read_bytes()
    assert main(["calibrate", str(EXAMPLE_SAMPLES), "--profile", "nachi_mc70", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["success"] is True


def test_names_are_looked_for_in_the_folders_in_order(monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)
    user = tmp_path / "config" / "planecal" / "profiles"
    user.mkdir(parents=True)
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "config"))
    (user / "lab.toml").write_text(UR5.read_text())
    (user / "nachi_mc70.toml").write_text("not the packaged one")
    assert profile_dirs() == [packaged_dir(), Path("profiles"), user]
    assert find_profile("lab") == user / "lab.toml"
    assert find_profile("nachi_mc70") == packaged_dir() / "nachi_mc70.toml"  # the packaged one comes first
    assert profile_names()[-1] == "lab" and profile_names().count("nachi_mc70") == 1


def test_paths_are_used_as_they_are_and_unknown_names_say_what_there_is(monkeypatch, tmp_path, capsys):
    monkeypatch.chdir(tmp_path)
    assert find_profile("nope.toml") == Path("nope.toml")
    assert find_profile("sub/nachi_mc70") == Path("sub/nachi_mc70")
    with pytest.raises(InputError, match=r"profile 'nachi': no such file, and no profile of that name \(there are: "
                                         r"nachi_mc70, nachi_mc70_3planes, nachi_mc70_probe, ur5"):
        find_profile("nachi")
    assert main(["calibrate", str(EXAMPLE_SAMPLES), "--profile", "nachi"]) == 2
    assert capsys.readouterr().err.startswith("planecal calibrate: profile 'nachi': no such file")


def test_every_package_of_the_tree_is_shipped_with_the_profiles():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())
    setuptools = config["tool"]["setuptools"]
    in_tree = sorted(".".join(init.parent.relative_to(ROOT).parts) for top in ("planecal_core", "planecal_tui")
                     for init in (ROOT / top).rglob("__init__.py"))
    assert sorted(p for p in setuptools["packages"] if p != "planecal_profiles") == in_tree
    assert setuptools["package-dir"] == {"planecal_profiles": "profiles"}
    assert setuptools["package-data"]["planecal_profiles"] == ["*.toml"]
    points = config["project"]["entry-points"]
    assert points["planecal.devices"] == {"sim": "planecal_core.sim.backend:SimBackend"}
    assert points["planecal.commands"] == {"tui": "planecal_tui.command"}
