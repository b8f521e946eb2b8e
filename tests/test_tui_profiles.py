"""The profile picker, the app's start-up and ``planecal tui``'s arguments."""

import shutil

import pytest
from textual.command import CommandList
from textual.widgets import DataTable, Static

from planecal_core.cli import DEFAULT_ARGV, build_parser, main
from planecal_core.errors import InputError
from planecal_core.hal import CellSpec, SerialSpec, UdpSpec
from planecal_core.profile_search import config_dir, find_profile, packaged_dir, profile_dirs
from planecal_core.sim.backend import SimSpec
from planecal_core.workflows import open_profile
from planecal_tui import CellChoice, command, make_app
from planecal_tui.command import cell_spec_from_args
from planecal_tui.screens import OptimizationScreen, ProfileScreen
from tests.support.paths import ROOT
from tests.support.tui import wait_until


@pytest.fixture
def folders(tmp_path):
    shipped, user = tmp_path / "profiles", tmp_path / "user"
    shipped.mkdir()
    user.mkdir()
    shutil.copy(ROOT / "profiles" / "nachi_mc70.toml", shipped)
    (shipped / "broken.toml").write_text("[robot]\nname = 3\n")
    shutil.copy(ROOT / "profiles" / "ur5.toml", user / "lab_ur5.toml")
    return shipped, user


async def test_picker_lists_both_folders_and_uses_the_chosen_profile(folders):
    shipped, user = folders
    app = make_app(profile_dirs=[shipped, user], cell=CellChoice(CellSpec(SimSpec(7))))
    async with app.run_test(size=(100, 30)) as pilot:
        screen = app.screen
        assert isinstance(screen, ProfileScreen)
        assert "simulated cell (seed 7)" in str(screen.query_one("#cell", Static).render())
        table = screen.query_one("#profiles", DataTable)
        files = [str(table.get_row_at(i)[1]) for i in range(table.row_count)]
        assert files == ["broken.toml", "nachi_mc70.toml", "lab_ur5.toml"]
        details = screen.query_one("#details", Static)
        assert "robot.name: expected a string, got 3" in str(details.render())
        await pilot.press("enter")  # a broken profile is refused
        assert app.session.profile is None
        await pilot.press("down", "down")
        assert str(user / "lab_ur5.toml") in str(details.render())
        await pilot.press("enter")
        assert app.session.profile.name == str(table.get_row_at(2)[2]) == "Universal Robots UR5"
        assert str(table.get_row_at(2)[0]) == "*"
        assert app.sub_title.startswith(app.session.profile.name)
        await pilot.press("f4")
        assert isinstance(app.screen, OptimizationScreen)
        await pilot.press("f2")
        assert app.screen is screen


def test_user_folder_follows_xdg(monkeypatch, tmp_path):
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path))
    assert config_dir() == tmp_path / "planecal"
    assert profile_dirs()[-1] == tmp_path / "planecal" / "profiles"


async def test_picker_lists_the_packaged_profiles_from_any_folder(monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "config"))
    (tmp_path / "profiles").mkdir()
    shutil.copy(ROOT / "profiles" / "ur5.toml", tmp_path / "profiles" / "local_ur5.toml")
    app = make_app(profile="nachi_mc70", start="profiles")
    async with app.run_test(size=(100, 30)):
        table = app.screen.query_one("#profiles", DataTable)
        files = [str(table.get_row_at(i)[1]) for i in range(table.row_count)]
        packaged = sorted(p.name for p in packaged_dir().glob("*.toml"))
        assert files == packaged + ["local_ur5.toml"] and "nachi_mc70.toml" in packaged
        assert str(table.get_row_at(packaged.index("nachi_mc70.toml"))[0]) == "*"  # the profile in use
        folders = str(app.screen.query_one("#folders", Static).render())
        assert "installed with planecal" in folders and "profiles" in folders and "(not there yet)" in folders


def parse(*argv):
    return build_parser().parse_args(["tui", *argv])


def test_cell_arguments(mc70):
    assert cell_spec_from_args(parse()) == CellSpec(SimSpec(0))
    assert CellChoice(cell_spec_from_args(parse("--sim", "5"))).describe() == "simulated cell (seed 5)"
    real = CellChoice(cell_spec_from_args(parse("--rt", "10.0.0.2:5000", "--laser", "/dev/ttyUSB0")))
    assert (real.simulated, real.spec.robot, real.spec.laser) == (False, UdpSpec("10.0.0.2", 5000),
                                                                  SerialSpec("/dev/ttyUSB0"))
    assert "RT system udp://10.0.0.2:5000, laser on /dev/ttyUSB0" in real.describe()
    # The profile's [connection] gives what the arguments leave out.
    assert cell_spec_from_args(parse("--rt", "10.0.0.2"), mc70.connection) == CellSpec(
        UdpSpec("10.0.0.2", 5555, 5556), SerialSpec("/dev/ttyUSB0", 115200))
    with pytest.raises(InputError, match="port: expected an integer"):
        cell_spec_from_args(parse("--rt", "host:99999", "--laser", "/dev/ttyUSB0"))
    with pytest.raises(InputError, match="--laser"):
        cell_spec_from_args(parse("--rt", "10.0.0.2"))
    with pytest.raises(InputError, match="only with --rt"):
        cell_spec_from_args(parse("--laser", "/dev/ttyUSB0"))


@pytest.mark.parametrize("argv, expected", [
    (["--sim", "x"], "expected a whole-number seed"),
    (["--sim", "1", "--rt", "h"], "not allowed with argument"),
])
def test_bad_arguments_are_one_line(argv, expected, capsys):
    with pytest.raises(SystemExit) as exit_info:
        parse(*argv)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert expected in err and err.count("\n") == 1


async def test_command_palette_switches_screens():
    app = make_app(profile_dirs=[])
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.press("ctrl+p")
        await pilot.press(*"optimiz")
        commands = app.screen.query_one(CommandList)
        await wait_until(pilot, lambda: commands.option_count, "the palette's search")
        await pilot.press("enter")
        await pilot.pause()
        assert isinstance(app.screen, OptimizationScreen)


def test_planecal_without_arguments_opens_the_tui_on_the_simulated_cell(monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)  # the packaged profile, from any folder
    seen = []
    monkeypatch.setattr(command, "run", lambda args: seen.append(args) or 0)
    assert main([]) == 0
    (args,) = seen
    assert (args.command, DEFAULT_ARGV[:3]) == ("tui", ("tui", "--profile", "nachi_mc70"))
    # The command opens the profile it names: the packaged one.
    assert open_profile(args.profile).path == find_profile("nachi_mc70") == packaged_dir() / "nachi_mc70.toml"
    assert cell_spec_from_args(args) == CellSpec(SimSpec(0))
