"""Per-plate counts on the Sampling screen: samples and bad reads of each plate, and a plate that loses too many."""

import asyncio

from textual.widgets import Input

from planecal_core import load_samples
from planecal_core.sampling import RunPhase
from tests.support.tui import FAST, message, type_into, wait_until
from tests.test_tui_sampling import connected, generate, sim_app


async def test_a_plate_losing_more_than_a_fifth_of_its_poses_is_warned_about(tmp_path):
    app = sim_app(tmp_path, name="nachi_mc70_3planes.toml", period=FAST)
    async with app.run_test(size=(80, 24)) as pilot:
        screen = await connected(app, pilot)
        link = app.session.link
        read = link.read_laser

        def out_of_range_on_plate_2():
            # The laser sees nothing while it reads at the poses on plate 2 (a plate moved away, say).
            run = screen.last_run
            if run is not None and run.phase is RunPhase.READING and run.plan.targets[run.done].plane == 1:
                return None
            return read()

        link.read_laser = out_of_range_on_plate_2
        screen.query_one("#count", Input).focus()
        await type_into(pilot, "1")
        plan = await generate(app, pilot, screen)
        assert sorted(t.plane for t in plan.targets) == [0, 1, 2]
        await pilot.press("ctrl+r")
        run = screen.last_run
        await wait_until(pilot, lambda: "Warning: plate 2" in message(app) or run.finished, "the warning", 120)
        assert "Warning: plate 2" in message(app), (message(app), run.snapshot())
        assert app.session.moving
        await asyncio.to_thread(run.join, 120)
        await wait_until(pilot, lambda: app.session.run is None, "the end of the run")
        written = load_samples(screen.out)
        assert written.bad_reads == 1 and len(written) == 2
        counts = str(screen.query_one("#plates").render()).splitlines()
        assert counts == ["plate 1    1 samples    0 bad / 1", "plate 2    0 samples    1 bad / 1 !",
                          "plate 3    1 samples    0 bad / 1", "! more than 20% of the plate's poses bad"]
        assert ("Warning: plate 2: 1 of its 1 poses bad reads (more than 20%): check the laser's range there."
                in message(app))
