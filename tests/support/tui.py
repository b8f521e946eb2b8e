"""Helpers of the TUI tests: drive the app with keys, wait on its state."""

import time

import pytest
from textual.geometry import Region
from textual.widgets import Static

#: How often a wait looks at the app, s (the screens poll their runs at 10 Hz).
LOOK_PERIOD = 0.02
#: The in-process simulated cell's cycle for tests of whole runs, s: fast, and slow enough to leave the
#: planner's process a core. Tests of what a stop does within one cycle keep the real 10 ms, and so do tests
#: that go on after a stop: a robot held at 500 Hz starves the app's event loop of the interpreter.
FAST = 0.002


async def settle(pilot):
    """Let running workers finish and their messages arrive."""
    await pilot.app.workers.wait_for_complete()
    await pilot.pause()


async def wait_until(pilot, condition, what, timeout=30.0):
    """Let the app run until `condition()` holds; fail naming `what` after `timeout` s."""
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            pytest.fail(f"gave up waiting for {what}")
        await pilot.pause(LOOK_PERIOD)


async def type_into(pilot, text):
    """Replace the focused input's text as a user would: home, kill to end, type."""
    await pilot.press("home", "ctrl+k", *text)


def message(app, selector="#message"):
    return str(app.screen.query_one(selector, Static).render())


def visible_text(app, selector="#message"):
    """What the widget shows on the screen now, line by line joined: text beyond its height is not in it."""
    widget = app.screen.query_one(selector)
    width, height = widget.outer_size
    return "\n".join(strip.text.rstrip() for strip in widget.render_lines(Region(0, 0, width, height)))
