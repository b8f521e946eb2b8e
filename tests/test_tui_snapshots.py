"""SVG snapshots of every screen at 80x24 and 120x40 (tests/__snapshots__).

Refresh them after a deliberate change of the look with
``pytest tests/test_tui_snapshots.py --snapshot-update``; the user guide
shows them from there (docs/user-guide.md), so there is no copy to renew.
"""

import shutil

import pytest

from planecal_core.hal import CellSpec
from planecal_core.sim import simulate_samples
from planecal_core.sim.backend import SimSpec
from planecal_tui import CellChoice, make_app
from planecal_tui.screens.sampling import POLL_PERIOD
from tests.support.paths import ROOT
from tests.support.tui import settle, wait_until

SIZES = [(80, 24), (120, 40)]


@pytest.fixture
def home(tmp_path, monkeypatch):
    """A working folder with the shipped profiles and a user folder, at fixed names."""
    monkeypatch.setenv("HOME", str(tmp_path))
    monkeypatch.delenv("XDG_CONFIG_HOME", raising=False)
    monkeypatch.chdir(tmp_path)
    shutil.copytree(ROOT / "profiles", tmp_path / "profiles", ignore=lambda d, names: [
        n for n in names if n not in ("nachi_mc70.toml", "ur5.toml")])
    user = tmp_path / ".config" / "planecal" / "profiles"
    user.mkdir(parents=True)
    shutil.copy(ROOT / "profiles" / "ur5.toml", user / "lab_ur5.toml")
    shutil.copytree(ROOT / "examples", tmp_path / "examples")
    return tmp_path


async def still(pilot):
    """No focused text field and no animation under way: either would make the picture vary."""
    pilot.app.screen.set_focus(None)
    # A tab switched just before slides its underline for a while.
    await pilot.wait_for_scheduled_animations()
    await pilot.pause()


@pytest.mark.parametrize("size", SIZES, ids=lambda s: f"{s[0]}x{s[1]}")
def test_profiles(snap_compare, home, size):
    assert snap_compare(make_app(), terminal_size=size, press=["down"])


# Every screen at both sizes; the other tabs at 80x24 only.
@pytest.mark.parametrize("tab, size", [("results", (80, 24)), ("results", (120, 40)), ("quality", (80, 24)),
                                       ("plots", (80, 24)), ("plots", (120, 40)), ("zeros", (80, 24))],
                         ids=lambda v: f"{v[0]}x{v[1]}" if isinstance(v, tuple) else v)
def test_optimization(snap_compare, home, size, tab):
    app = make_app(profile="profiles/nachi_mc70.toml", samples="examples/mc70_samples.txt", start="optimization")

    async def run(pilot):
        await pilot.press("ctrl+r")
        await settle(pilot)
        pilot.app.screen.query_one("#tabs").active = tab
        await still(pilot)

    assert snap_compare(app, terminal_size=size, run_before=run)


def test_optimization_of_too_few_samples(snap_compare, home):
    """13 samples for 12 parameters: the Quality tab says FAILED, why, and what the data cannot tell."""
    lines = (home / "examples" / "mc70_samples.txt").read_text().splitlines(keepends=True)
    data = [i for i, line in enumerate(lines) if line[:1].isdigit()]
    (home / "thirteen.txt").write_text("".join(lines[:data[12] + 1]))
    app = make_app(profile="profiles/nachi_mc70.toml", samples="thirteen.txt", start="optimization")

    async def run(pilot):
        await pilot.press("ctrl+r")
        await settle(pilot)
        await still(pilot)

    assert snap_compare(app, terminal_size=(80, 24), run_before=run)


@pytest.mark.parametrize("tab, size", [("live", (80, 24)), ("live", (120, 40)), ("settings", (80, 24))],
                         ids=lambda v: f"{v[0]}x{v[1]}" if isinstance(v, tuple) else v)
def test_sampling(snap_compare, home, size, tab):
    app = make_app(profile="profiles/nachi_mc70.toml", cell=CellChoice(CellSpec(SimSpec(3))))

    async def connect(pilot):
        await wait_until(pilot, lambda: pilot.app.session.link is not None, "the simulated cell")
        pilot.app.screen.query_one("#tabs").active = tab
        await pilot.pause(2 * POLL_PERIOD)  # one poll of the cell's state
        await still(pilot)

    assert snap_compare(app, terminal_size=size, run_before=connect)


# The subsets at both sizes; the other tabs at 80x24, the gauge block on a file with the simulated cell's truth.
@pytest.mark.parametrize("tab, size", [("subsets", (80, 24)), ("subsets", (120, 40)), ("bootstrap-tab", (80, 24)),
                                       ("holdout-tab", (80, 24)), ("gauge-tab", (80, 24))],
                         ids=lambda v: f"{v[0]}x{v[1]}" if isinstance(v, tuple) else v)
def test_analysis(snap_compare, home, size, tab, mc70):
    samples = "examples/mc70_samples.txt"
    truth = None
    if tab == "gauge-tab":
        samples = "sim.txt"
        truth = simulate_samples(mc70, 120, home / samples, seed=5).truth
    app = make_app(profile="profiles/nachi_mc70.toml", samples=samples, start="optimization")
    if truth is not None:
        app.session.truths[(home / samples).resolve()] = truth  # as a file sampled on the simulated cell

    async def analyse(pilot):
        await pilot.press("ctrl+r")
        await settle(pilot)
        await pilot.press("f5")
        pilot.app.screen.query_one("#sizes").value = "20,40,60"
        pilot.app.screen.query_one("#repeats").value = "4"
        pilot.app.screen.query_one("#bootstrap").value = "40"
        await pilot.press("ctrl+r")
        await wait_until(pilot, lambda: pilot.app.session.analysis is not None, "the subset analysis")
        pilot.app.screen.query_one("#tabs").active = tab
        await still(pilot)

    assert snap_compare(app, terminal_size=size, run_before=analyse)
