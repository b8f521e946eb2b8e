"""The sampling screen on the simulated cell: plan, move, stop, faults, hang-up.

The whole workflow runs against the emulated cell (the simulation behind the
real UDP and serial protocols) with a 1 ms cycle, and the profile reads 20
laser values per sample instead of 100, so that a run takes seconds; the
other cases use the in-process simulated cell at the real 10 ms cycle.
Everything else is the operator's path through the screens.
"""

import asyncio
import os
import signal
import subprocess
import sys
import tomllib
from dataclasses import replace

import numpy as np
import pytest
import tomli_w
from textual.widgets import Checkbox, Input, RadioSet

from planecal_core import load_profile, load_samples
from planecal_core.hal import CellSpec, SerialSpec, UdpSpec
from planecal_core.hal.motion import CYCLE
from planecal_core.sim.backend import SimSpec
from planecal_core.truth import load_truth
from planecal_tui import CellChoice, make_app
from planecal_tui.screens import OptimizationScreen, PathDialog, SamplingScreen
from planecal_tui.widgets import CellSettings, CellState, SampleTable
from tests.support.paths import ROOT
from tests.support.tui import message, settle, type_into, wait_until

FAST = 0.001


def fast_profile(tmp_path, name="nachi_mc70.toml"):
    data = tomllib.loads((ROOT / "profiles" / name).read_text())
    data.setdefault("sampling", {})["buffer_size"] = 20
    path = tmp_path / f"fast_{name}"
    path.write_text(tomli_w.dumps(data))
    return path


def sim_app(tmp_path, seed=11, name="nachi_mc70.toml", period=CYCLE):
    return make_app(profile=fast_profile(tmp_path, name), cell=CellChoice(CellSpec(SimSpec(seed)), period=period),
                    sample_dir=tmp_path, save_dir=tmp_path)


async def connected(app, pilot):
    await wait_until(pilot, lambda: app.session.link is not None, "the simulated cell")
    assert isinstance(app.screen, SamplingScreen)
    return app.screen


async def choose_path(pilot, screen, kind):
    await pilot.click(f"#kind-{kind}")
    assert screen.query_one("#kind", RadioSet).pressed_button.id == f"kind-{kind}"


async def generate(app, pilot, screen):
    await pilot.press("ctrl+g")
    await wait_until(pilot, lambda: screen.plan is not None or "No path." in str(
        screen.query_one("#plan-info").render()), "the plan")
    assert screen.plan is not None, message(app)
    return screen.plan


async def start_moving(app, pilot, screen, count=5):
    """Plan `count` samples and Move; returns (cell, run) once the robot is moving."""
    screen.query_one("#count", Input).focus()
    await type_into(pilot, str(count))
    await generate(app, pilot, screen)
    await pilot.press("ctrl+r")
    link, run = app.session.link, screen.last_run
    await asyncio.to_thread(link.motion.wait_cycles, 30, 5)
    assert app.session.moving, message(app)
    return link, run


async def run_to_end(app, pilot, screen):
    before = screen.last_run
    await pilot.press("ctrl+r")
    run = screen.last_run
    assert run is not before, message(app)
    await asyncio.to_thread(run.join, 120)
    await wait_until(pilot, lambda: app.session.run is None, "the screen to see the run end")
    return run


@pytest.fixture
def emulated_cell(tmp_path):
    """The simulated cell behind the real protocols, in a process of its own.

    Yields (profile path, CellChoice, truth path): the app then drives it with
    the real UDP and serial drivers and its motion loop in its own process,
    fast (1 ms) without sharing this process's interpreter lock.
    """
    profile, truth = fast_profile(tmp_path), tmp_path / "truth.json"
    server = subprocess.Popen(
        [sys.executable, "-m", "planecal_core.cli", "emulate", "rt", "laser", "--profile", str(profile),
         "--seed", "11", "--rt-port", "0", "--truth", str(truth)],
        stdout=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        lines = dict(server.stdout.readline().strip().split(": ", 1) for _ in range(2))
        cell = CellSpec(replace(UdpSpec.parse(lines["rt"]), local_port=0), SerialSpec(lines["laser"], timeout=1.0))
        yield profile, CellChoice(cell, period=FAST, timeout=1.0, pose_seed=3), truth
    finally:
        server.terminate()
        server.wait(10)


async def sample_and_optimize(tmp_path, cell, count, via_calibration):
    profile, choice, truth_path = cell
    app = make_app(profile=profile, cell=choice, sample_dir=tmp_path, save_dir=tmp_path)
    async with app.run_test(size=(120, 40)) as pilot:
        screen = await connected(app, pilot)
        if via_calibration:  # seed 7.3.1 step 1
            await choose_path(pilot, screen, "calibration")
            await generate(app, pilot, screen)
            await run_to_end(app, pilot, screen)
            assert "position reached" in message(app)
            await choose_path(pilot, screen, "samples")
        screen.query_one("#count", Input).focus()
        await type_into(pilot, str(count))
        plan = await generate(app, pilot, screen)
        assert len(plan) == count
        assert f"{plan.via_points} via points" in str(screen.query_one("#plan-info").render())
        run = await run_to_end(app, pilot, screen)
        snap = run.snapshot()
        assert snap.fault is None and snap.samples + snap.bad_reads == count, snap
        out = app.session.last_samples
        assert out.parent == tmp_path and out.name.startswith("samples-")
        assert screen.query_one("#out", Input).value == ""  # the next run gets a new file
        table = screen.query_one(SampleTable)
        assert table.row_count == count
        written = load_samples(out)
        assert len(written) == snap.samples
        first_good = next(i for i in range(count) if str(table.get_row_at(i)[1]) != "bad read")
        assert [int(str(c)) for c in table.get_row_at(first_good)[3:9]] == written.counts[0].tolist()
        assert float(str(table.get_row_at(first_good)[1])) == round(written.distances[0] * 1e3, 5)

        await pilot.press("f4")
        opt = app.screen
        assert isinstance(opt, OptimizationScreen)
        assert opt.query_one("#samples", Input).value == str(out)
        await pilot.press("ctrl+r")
        await settle(pilot)
        result = opt.result
        assert result is not None and result.success, message(app)
        await pilot.press("ctrl+s")
        assert isinstance(app.screen, PathDialog)
        await pilot.press("enter")
        await pilot.pause()
        saved_path = tmp_path / "fast_nachi_mc70-calibrated.toml"
        assert f"Written to {saved_path}" in message(app)

    saved = load_profile(saved_path)
    truth = load_truth(truth_path)
    joints = [j - 1 for j in result.joints]
    error = np.abs(saved.zero - truth.encoder_zero)[joints]
    assert np.all(error <= 3 * result.encoder_zero_std[joints]), (error, result.encoder_zero_std[joints])


async def test_sampling_then_optimization_recovers_the_truth(tmp_path, emulated_cell):
    await sample_and_optimize(tmp_path, emulated_cell, 30, via_calibration=False)


@pytest.mark.slow
async def test_sampling_30_then_optimization_recovers_the_truth(tmp_path, emulated_cell):
    await sample_and_optimize(tmp_path, emulated_cell, 30, via_calibration=True)


def deltas_after(motion, t):
    return [tuple(d) for sent_at, _, d in list(motion.sent) if sent_at > t]


async def stop_and_check(pilot, motion, run, key):
    """Press `key`; every message after the one in flight holds the delta (the motion froze)."""
    await wait_until(pilot, lambda: motion.remaining > 20, "a long stretch of path to stop in")
    await pilot.press(key)
    stopped_at = motion.sent[-1][0]
    held = tuple(motion.delta)
    await asyncio.to_thread(motion.wait_cycles, 20, 5)
    assert set(deltas_after(motion, stopped_at)) == {held}
    await asyncio.to_thread(run.join, 10)
    assert run.snapshot().stopped


async def test_stop_with_space_or_escape_freezes_the_motion(tmp_path):
    app = sim_app(tmp_path)
    async with app.run_test(size=(80, 24)) as pilot:
        screen = await connected(app, pilot)
        motion = app.session.link.motion
        for key in ("space", "escape"):
            _, run = await start_moving(app, pilot, screen)
            await stop_and_check(pilot, motion, run, key)
            await wait_until(pilot, lambda: app.session.run is None, "the screen to see the stop")
            assert run.snapshot().stopped and "Stopped after" in message(app)
            assert f"kept in {screen.out}" in message(app)  # the file that holds what was taken
            assert screen.plan is None  # the robot is elsewhere now: plan again


async def test_lost_connection_is_an_error_and_connect_recovers(tmp_path):
    app = sim_app(tmp_path)
    async with app.run_test(size=(100, 30)) as pilot:
        screen = await connected(app, pilot)
        link, run = await start_moving(app, pilot, screen)
        link.sim.rt_silent = True
        await asyncio.to_thread(run.join, 10)
        await wait_until(pilot, lambda: app.session.run is None, "the fault to reach the screen")
        assert "Fault: robot simulated robot: no answer" in message(app)
        state = str(screen.query_one(CellState).render())
        assert "fault" in state and "no answer" in state
        assert not link.motion.moving

        screen.query_one("#tabs").active = "settings"
        await pilot.pause()
        await pilot.click("#connect")
        await wait_until(pilot, lambda: app.session.link not in (None, link), "the new connection")
        assert link.closed
        await pilot.click("#laser-test")
        await wait_until(pilot, lambda: "Laser read test: " in str(screen.query_one("#settings-result").render()),
                         "the laser read test")
        await wait_until(pilot, lambda: "connected" in str(screen.query_one(CellState).render()), "the state")


async def test_a_cell_that_does_not_answer_is_named(tmp_path):
    app = sim_app(tmp_path)
    async with app.run_test(size=(100, 30)) as pilot:
        screen = await connected(app, pilot)
        screen.query_one("#tabs").active = "settings"
        await pilot.pause()
        settings = screen.query_one(CellSettings)
        settings.query_one("#simulated", Checkbox).value = False
        for field, value in (("rt_host", "127.0.0.1"), ("rt_port", "9"), ("local_port", "0"),
                             ("laser_port", "loop://")):
            settings.query_one(f"#{field}", Input).value = value
        await pilot.click("#connect")
        await wait_until(pilot, lambda: "Cannot connect" in message(app), "the connection to fail", timeout=15)
        assert "Cannot connect: robot udp://127.0.0.1:9: no answer" in message(app)
        assert app.session.link is None
        await pilot.press("ctrl+g")
        assert "Not connected" in message(app)


async def test_bad_sampling_values_are_named(tmp_path):
    app = sim_app(tmp_path, name="nachi_mc70_3planes.toml")
    async with app.run_test(size=(100, 30)) as pilot:
        screen = await connected(app, pilot)
        for field, value, expected in [
            ("count", "0", "Samples/plate: expected a positive integer, got '0'"),
            ("fixed", "-3", "Fixed distance: expected a distance in mm >= 0 (0 = random), got '-3'"),
            ("planes", "4", "planes: expected 'all' or distinct plane numbers from 1 to 3, got '4'"),
        ]:
            screen.query_one(f"#{field}", Input).value = value
            await pilot.press("ctrl+g")
            assert message(app) == expected
            screen.query_one(f"#{field}", Input).value = {"count": "3", "fixed": "0", "planes": "all"}[field]
        screen.query_one("#fixed", Input).value = "200"
        await pilot.press("ctrl+g")
        await wait_until(pilot, lambda: "fixed distance" in message(app), "the planner's answer")
        assert message(app) == "fixed distance: expected 0 (random) or 65 to 95 mm, got 200"
        await pilot.press("ctrl+r")
        assert message(app) == "Generate a path first (ctrl+g)."


async def test_hang_up_stops_the_motion_and_quits(tmp_path):
    app = sim_app(tmp_path)
    async with app.run_test(size=(80, 24)) as pilot:
        screen = await connected(app, pilot)
        link, run = await start_moving(app, pilot, screen)
        os.kill(os.getpid(), signal.SIGHUP)
        await wait_until(pilot, lambda: run.stopped, "the hang-up to stop the run")
    assert app.return_code == 129
    assert link.closed and run.join(5)
