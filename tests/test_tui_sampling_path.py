"""The path on screen is the path Move runs: an edit after Generate, or a Generate that failed, leaves none."""

from textual.widgets import Input

from tests.support.tui import message, type_into
from tests.test_tui_sampling import connected, generate, sim_app


async def test_editing_a_setting_after_generate_makes_the_path_stale(tmp_path):
    app = sim_app(tmp_path)
    async with app.run_test(size=(80, 24)) as pilot:
        screen = await connected(app, pilot)
        screen.query_one("#count", Input).focus()
        await type_into(pilot, "5")
        await generate(app, pilot, screen)
        await type_into(pilot, "6")
        await pilot.pause()
        assert screen.plan is None
        assert "settings changed" in str(screen.query_one("#plan-info").render())
        await pilot.press("ctrl+r")
        await pilot.pause()
        assert not app.session.moving and "Generate a path first" in message(app)

        await generate(app, pilot, screen)
        screen.query_one("#random").toggle()
        await pilot.pause()
        assert screen.plan is None


async def test_a_generate_that_fails_validation_leaves_no_path_to_move(tmp_path):
    app = sim_app(tmp_path)
    async with app.run_test(size=(80, 24)) as pilot:
        screen = await connected(app, pilot)
        screen.query_one("#count", Input).focus()
        await type_into(pilot, "5")
        await generate(app, pilot, screen)
        screen.query_one("#planes", Input).value = "7"
        await pilot.press("ctrl+g")
        await pilot.pause()
        assert screen.plan is None
        await pilot.press("ctrl+r")
        await pilot.pause()
        assert not app.session.moving
