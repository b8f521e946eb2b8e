"""Resume in the TUI: a stopped sample file continued from the Sampling screen, as ``planecal sample --resume``."""

import asyncio

import pytest
from textual.widgets import Input

from planecal_core import load_samples
from planecal_tui.screens import HelpDialog, PathDialog
from tests.support.tui import message, type_into, wait_until
from tests.test_tui_sampling import connected, generate, run_to_end, sim_app


def rows_in(path):
    samples = load_samples(path)
    return len(samples) + samples.bad_reads


async def stopped_after_one_sample(app, pilot, screen, count):
    screen.query_one("#count", Input).focus()
    await type_into(pilot, str(count))
    await generate(app, pilot, screen)
    await pilot.press("ctrl+r")
    run = screen.last_run
    await wait_until(pilot, lambda: run.samples + run.bad_reads >= 1, "the first sample")
    await pilot.press("escape")
    await asyncio.to_thread(run.join, 10)
    await wait_until(pilot, lambda: app.session.run is None, "the screen to see the stop")
    return screen.out


async def resume(app, pilot, expected_default):
    await pilot.press("ctrl+o")
    await pilot.pause()
    dialog = app.screen
    assert isinstance(dialog, PathDialog)
    assert dialog.query_one("#path", Input).value == str(expected_default)
    await pilot.press("enter")
    await pilot.pause()


async def test_a_stopped_file_is_resumed_up_to_the_count(tmp_path):
    app = sim_app(tmp_path)
    async with app.run_test(size=(80, 24)) as pilot:
        screen = await connected(app, pilot)
        out = await stopped_after_one_sample(app, pilot, screen, 3)
        taken = rows_in(out)
        assert 1 <= taken < 3
        assert f"kept in {out}: ctrl+o resumes it" in message(app)
        # The file just stopped is what ctrl+o offers.
        await resume(app, pilot, out)
        assert screen.query_one("#out", Input).value == str(out) and screen.resume == out
        plan = await generate(app, pilot, screen)
        assert len(plan) == 3 - taken
        assert f"continuing {out.name} ({taken} samples in it)" in str(screen.query_one("#plan-info").render())
        run = await run_to_end(app, pilot, screen)
        assert run.snapshot().fault is None and not run.snapshot().stopped
        assert rows_in(out) == 3
        assert f"added to the {taken} before, in {out}" in message(app)
        assert app.session.last_samples == out and screen.resume is None


# About 110 s: after the refused Generate and the resume, each key takes seconds to be handled on the
# in-process simulated cell (left to find: see the closing note of issue 11); in `make test-all`.
@pytest.mark.slow
async def test_the_file_exists_message_offers_to_resume_it(tmp_path):
    app = sim_app(tmp_path)
    async with app.run_test(size=(80, 24)) as pilot:
        screen = await connected(app, pilot)
        out = await stopped_after_one_sample(app, pilot, screen, 2)
        taken = rows_in(out)
        screen.query_one("#out", Input).focus()
        await type_into(pilot, str(out))
        await pilot.press("ctrl+g")
        await pilot.pause()
        assert screen.plan is None
        assert message(app) == (f"{out}: file exists. Resume it with ctrl+o (it is continued up to Samples/plate "
                                "on each plate), or change Output.")
        # ctrl+o takes the Output field's file.
        app.session.last_samples = None
        await resume(app, pilot, out)
        plan = await generate(app, pilot, screen)
        assert len(plan) == 2 - taken
        # Another Output after that is a new file: the resumed path is not its path.
        screen.query_one("#out", Input).focus()
        await type_into(pilot, str(tmp_path / "other.txt"))
        await pilot.pause()
        assert screen.plan is None and screen.resume is None


async def test_a_complete_file_has_nothing_to_resume(tmp_path):
    app = sim_app(tmp_path)
    async with app.run_test(size=(80, 24)) as pilot:
        screen = await connected(app, pilot)
        out = await stopped_after_one_sample(app, pilot, screen, 2)
        taken = rows_in(out)
        await resume(app, pilot, out)
        screen.query_one("#count", Input).focus()
        await type_into(pilot, str(taken))
        await pilot.press("ctrl+g")
        await wait_until(pilot, lambda: "No path." in str(screen.query_one("#plan-info").render()), "the refusal")
        assert f"{out}: already holds {taken} samples of the {taken} asked for: nothing to resume" in message(app)


async def test_the_help_says_what_open_does_on_the_sampling_screen(tmp_path):
    app = sim_app(tmp_path)
    async with app.run_test(size=(80, 24)) as pilot:
        await connected(app, pilot)
        await pilot.press("f1")
        await wait_until(pilot, lambda: isinstance(app.screen, HelpDialog), "the help")
        assert dict(app.screen.keys)["ctrl+o"] == "Open: continue a sample file a stop cut short (resume)"
