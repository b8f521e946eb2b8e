"""The app's own keys: stop from every screen, MOVING in every header, quit asks first, F1, the palette's actions."""

import asyncio
import re

import pytest
from textual.widgets import RadioSet

from planecal_tui.app import ACTIONS
from planecal_tui.screens import ConfirmDialog, HelpDialog, OptimizationScreen
from planecal_tui.widgets import Choice
from tests.support.tui import wait_until
from tests.test_tui_sampling import connected, sim_app, start_moving, stop_and_check


@pytest.mark.parametrize(("screen_key", "stop_key"), [("f2", "escape"), ("f4", "space"), ("f5", "ctrl+c")])
async def test_every_screen_shows_moving_and_stops_the_robot(tmp_path, screen_key, stop_key):
    app = sim_app(tmp_path)
    async with app.run_test(size=(80, 24)) as pilot:
        screen = await connected(app, pilot)
        link, run = await start_moving(app, pilot, screen, count=8)
        await pilot.press(screen_key)
        await wait_until(pilot, lambda: app.screen is not screen, "the other screen")
        await wait_until(pilot, lambda: app.sub_title.startswith("MOVING "), "MOVING in the header")
        assert re.match(r"MOVING \d+/8 ", app.sub_title), app.sub_title
        await stop_and_check(pilot, link.motion, run, stop_key)
        await wait_until(pilot, lambda: not app.sub_title.startswith("MOVING"), "the header to drop MOVING")


async def test_space_types_a_space_when_nothing_moves(tmp_path):
    app = sim_app(tmp_path)
    async with app.run_test(size=(80, 24)) as pilot:
        screen = await connected(app, pilot)
        out = screen.query_one("#out")
        out.focus()
        await pilot.press("home", "ctrl+k", "a", "space", "b")
        assert out.value == "a b"


async def test_quit_while_moving_asks_and_stops_first(tmp_path):
    app = sim_app(tmp_path)
    async with app.run_test(size=(80, 24)) as pilot:
        screen = await connected(app, pilot)
        link, run = await start_moving(app, pilot, screen, count=8)
        await pilot.press("ctrl+q")
        await wait_until(pilot, lambda: isinstance(app.screen, ConfirmDialog), "the question")
        assert "robot is moving" in app.screen.question
        await pilot.press("n")
        await pilot.pause()
        assert app.is_running and app.session.moving
        await pilot.press("ctrl+q")
        await wait_until(pilot, lambda: isinstance(app.screen, ConfirmDialog), "the question again")
        await pilot.press("y")
        await asyncio.to_thread(run.join, 10)
        assert run.snapshot().stopped
    assert app.return_code == 0


async def test_quit_when_still_needs_no_question(tmp_path):
    app = sim_app(tmp_path)
    async with app.run_test(size=(80, 24)) as pilot:
        await connected(app, pilot)
        await pilot.press("ctrl+q")
        await pilot.pause()
        assert not isinstance(app.screen, ConfirmDialog)
    assert app.return_code == 0


async def test_f1_lists_the_screen_keys_and_escape_closes_it(tmp_path):
    app = sim_app(tmp_path)
    async with app.run_test(size=(80, 24)) as pilot:
        await connected(app, pilot)
        await pilot.press("f4")
        await wait_until(pilot, lambda: isinstance(app.screen, OptimizationScreen), "the Optimize screen")
        await pilot.press("f1")
        await wait_until(pilot, lambda: isinstance(app.screen, HelpDialog), "the help")
        keys = dict(app.screen.keys)
        assert keys["ctrl+s"] == "Save" and keys["ctrl+r"] == "Run"
        assert "stop the robot" in keys["Esc, space, ctrl+c"]
        await pilot.press("escape")
        await pilot.pause()
        assert isinstance(app.screen, OptimizationScreen)


async def test_the_palette_offers_every_action_and_runs_it_on_its_screen(tmp_path):
    app = sim_app(tmp_path)
    async with app.run_test(size=(80, 24)) as pilot:
        screen = await connected(app, pilot)
        titles = {command.title for command in app.get_system_commands(app.screen)}
        assert {title for title, *_ in ACTIONS} | {"Stop"} <= titles
        generate = next(c for c in app.get_system_commands(app.screen) if c.title == "Generate path")
        await pilot.press("f4")
        await pilot.pause()
        await generate.callback()
        await wait_until(pilot, lambda: screen.plan is not None, "the plan the palette asked for")
        assert app.screen is screen


async def test_path_choice_and_checkboxes_show_their_state_without_colour(tmp_path):
    app = sim_app(tmp_path)
    async with app.run_test(size=(80, 24)) as pilot:
        screen = await connected(app, pilot)
        chosen = [str(button.render()) for button in screen.query_one("#kind").query(Choice)]
        assert len(chosen) == 3
        # One path is chosen: one filled dot, the others hollow.
        assert sum("\u25cf" in text for text in chosen) == 1
        assert sum("\u25cb" in text for text in chosen) == len(chosen) - 1
        # Choosing another path unchooses the last, on screen and in what Generate plans.
        await pilot.click("#kind-calibration")
        await pilot.click("#kind-samples")
        assert [button.value for button in screen.query_one("#kind").query(Choice)] == [False, False, True]
        assert screen.query_one("#kind", RadioSet).pressed_button is screen.query_one("#kind-samples")
        random = screen.query_one("#random")
        assert "X" in str(random.render())
        random.toggle()
        await pilot.pause()
        assert "X" not in str(random.render())


async def test_ctrl_t_cycles_the_tabs_whatever_has_the_focus(tmp_path):
    app = sim_app(tmp_path)
    async with app.run_test(size=(80, 24)) as pilot:
        screen = await connected(app, pilot)
        tabs = screen.query_one("#tabs")
        tabs.active = "settings"
        await pilot.pause()
        screen.query_one("#connect").focus()
        await pilot.press("ctrl+t")
        await pilot.pause()
        assert tabs.active == "live"
        await pilot.press("ctrl+t", "ctrl+t")
        await pilot.pause()
        assert tabs.active == "settings"
