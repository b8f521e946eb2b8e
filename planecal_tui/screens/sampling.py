"""The sampling screen (seed 7.3.1, figure 52).

Choose a path (to home, to the calibration position, or N samples), generate
it, move. The motion loop and the run are the hardware layer's threads; this
screen only calls `plan_for_cell`, `run_plan` and `stop()`, polls the run's
snapshot at 10 Hz and drains its events.
"""

from __future__ import annotations

import queue
import time
from pathlib import Path

from rich.text import Text
from textual import work
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.screen import Screen
from textual.widgets import (
    Button,
    Checkbox,
    Footer,
    Header,
    Input,
    Label,
    RadioButton,
    RadioSet,
    Static,
    TabbedContent,
    TabPane,
)
from textual.worker import WorkerState

from planecal_core import PlanecalError
from planecal_core.sampling import parse_planes, run_plan

from ..css import stylesheet
from ..errors import error_text
from ..fields import FieldError, read_number
from ..widgets import CellSettings, CellState, JointReadout, RunProgress, SafetyBanner, SampleTable

KINDS = (("home", "To home"), ("calibration", "To calibration position"), ("samples", "Sampling"))
POLL_PERIOD = 0.1
TABS = ("live", "samples", "settings")


class SamplingScreen(Screen):
    """Path choice, Generate, Move, Stop; live state, progress and samples."""

    DEFAULT_CSS = stylesheet(__file__)
    BINDINGS = [
        Binding("ctrl+g", "generate", "Generate"),
        Binding("ctrl+r", "move", "Move"),
        # Stop wins over every widget: Escape always, space while something moves.
        Binding("escape", "stop", "Stop", priority=True),
        Binding("space", "stop_if_moving", "Stop", show=False, priority=True),
        Binding("ctrl+t", "next_tab", "Next tab", show=False),
    ]

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.plan = None
        self.plan_count = 0
        self.out = None
        self.last_run = None  # the run this screen shows, kept when it ends
        self._generation = None

    def compose(self):
        yield Header()
        yield SafetyBanner()
        with Horizontal(id="body"):
            with Vertical(id="controls"):
                with RadioSet(id="kind", compact=True):
                    for kind, label in KINDS:
                        yield RadioButton(label, value=kind == "samples", id=f"kind-{kind}")
                with Horizontal(classes="row"):
                    yield Label("Samples/plate", classes="label")
                    yield Input("30", id="count", compact=True)
                with Horizontal(classes="row"):
                    yield Label("Fixed dist. mm", classes="label")
                    yield Input("0", id="fixed", compact=True, tooltip="0 = a random distance for every sample")
                yield Checkbox("Random orientation", value=True, id="random", compact=True)
                with Horizontal(classes="row"):
                    yield Label("Planes", classes="label")
                    yield Input("all", id="planes", compact=True, tooltip="all, or plate numbers such as 1,3")
                with Horizontal(classes="row"):
                    yield Label("Output", classes="label")
                    yield Input(id="out", compact=True, placeholder="samples-DATE-TIME.txt")
                with Horizontal(classes="row buttons"):
                    yield Button("Generate", id="generate", compact=True)
                    yield Button("Move", id="move", variant="success", compact=True, disabled=True)
                    yield Button("Stop", id="stop", variant="error", compact=True)
                yield Static("No path yet: choose one and Generate (ctrl+g).", id="plan-info")
            with TabbedContent(id="tabs"):
                with TabPane("Live", id="live"):
                    yield CellState(id="cell-state")
                    yield JointReadout(id="joints")
                    yield RunProgress(id="progress")
                with TabPane("Samples", id="samples"):
                    yield SampleTable(id="sample-table")
                with TabPane("Settings", id="settings"):
                    yield CellSettings(id="cell-settings")
        yield Static("", id="message")
        yield Footer(compact=True)

    def on_mount(self):
        self.query_one(CellState).show("not connected")
        self.query_one("#count", Input).focus()
        self.set_interval(POLL_PERIOD, self._poll)

    def on_screen_resume(self):
        session = self.app.session
        if self._generation != session.profile_generation:
            self._generation = session.profile_generation
            self._profile_changed()

    def _profile_changed(self):
        profile = self.app.session.profile
        planes = self.query_one("#planes", Input)
        planes.value = "all"
        planes.disabled = profile is None or len(profile.planes) < 2
        self._forget_plan("No path yet: choose one and Generate (ctrl+g).")
        if profile is None:
            self._say("Choose a profile first (F2).", error=True)
            return
        self.query_one(CellSettings).fill(self.app.session.cell, profile.connection)
        self._connect(self.app.session.cell)

    # -- connection -----------------------------------------------------------

    def _connect(self, choice):
        session = self.app.session
        if session.moving:
            self._say("Stop the motion before connecting again.", error=True)
            return
        session.disconnect()
        session.cell = choice
        self.app.update_subtitle()
        self.query_one(CellState).show("connecting")
        self._say(f"Connecting to the {choice.describe()} ...")
        self._open(choice, session.profile)

    @work(thread=True, exclusive=True, group="connect", exit_on_error=False)
    def _open(self, choice, profile):
        return choice.open(profile)

    def on_cell_settings_connect(self, message):
        self._connect(message.choice)

    def on_cell_settings_laser_test(self, message):
        link = self.app.session.link
        if link is None:
            self.query_one(CellSettings).say("Not connected.")
            return
        self._laser_test(link)

    @work(thread=True, exclusive=True, group="laser-test", exit_on_error=False)
    def _laser_test(self, link):
        return link.read_laser()

    # -- plan -----------------------------------------------------------------

    def _kind(self):
        return KINDS[self.query_one("#kind", RadioSet).pressed_index][0]

    def _plan_options(self):
        """The planner's arguments from the controls; `FieldError` names a bad one."""
        profile = self.app.session.profile
        count = read_number(self.query_one("#count", Input), "Samples/plate", "a positive whole number", int,
                            lambda v: v > 0)
        fixed = read_number(self.query_one("#fixed", Input), "Fixed distance", "a distance in mm >= 0 (0 = random)",
                            float, lambda v: v >= 0)
        try:
            planes = parse_planes(self.query_one("#planes", Input).value.strip(), len(profile.planes))
        except PlanecalError as exc:
            raise FieldError(str(exc)) from None
        return {"count": count, "fixed_distance_mm": fixed, "random_orientation": self.query_one("#random").value,
                "planes": planes}

    def action_generate(self):
        session = self.app.session
        if session.moving:
            self._say("A move is under way; stop it first (Esc).", error=True)
            return
        if session.link is None:
            self._say("Not connected to the cell (see the Settings tab).", error=True)
            return
        kind = self._kind()
        try:
            options = self._plan_options() if kind == "samples" else {}
        except FieldError as exc:
            self._say(str(exc), error=True)
            return
        self.plan_count += 1
        # A seeded cell plans reproducibly; the real one at random unless asked.
        seed = None if session.cell.plan_seed is None else [session.cell.plan_seed, self.plan_count]
        self._forget_plan("Generating the path ...")
        self._make_plan(kind, options, seed)

    @work(thread=True, exclusive=True, group="plan", exit_on_error=False)
    def _make_plan(self, kind, options, seed):
        return self.app.session.plan(kind, seed=seed, **options)

    def _forget_plan(self, text):
        self.plan = None
        self.query_one("#move", Button).disabled = True
        self.query_one("#plan-info", Static).update(text)

    def _show_plan(self, plan):
        self.plan = plan
        minutes, seconds = divmod(int(round(plan.duration_s)), 60)
        what = {"home": "to home", "calibration": "to the calibration position"}.get(
            plan.kind, f"{len(plan)} samples")
        text = Text(f"Path {what}: {plan.via_points} via points, about {minutes} min {seconds:02d} s")
        if plan.reads_laser:
            text.append(f"\n{plan.rejected} poses rejected by the collision check, {plan.unreachable} unreachable")
        self.query_one("#plan-info", Static).update(text)
        self.query_one("#move", Button).disabled = False
        self._say("Path ready. Hold the enabling switch on the teach pendant and Move (ctrl+r).")

    # -- move and stop --------------------------------------------------------

    def action_move(self):
        session = self.app.session
        if session.moving:
            return
        if self.plan is None:
            self._say("Generate a path first (ctrl+g).", error=True)
            return
        out = None
        if self.plan.reads_laser:
            field = self.query_one("#out", Input)
            if not field.value.strip():
                field.value = str(_new_sample_file(session.sample_dir))
            out = field.value.strip()
        comments = [f"profile {session.profile.path or session.profile.name}", session.cell.describe()]
        try:
            session.run = run_plan(session.link, self.plan, out=out, comments=comments)
        except PlanecalError as exc:
            self._say(str(exc), error=True)
            return
        self.out = out
        self.last_run = session.run
        if out is not None:
            self.query_one(SampleTable).clear()
        self._set_running(True)
        self._say("Moving: the robot moves while the enabling switch is held. Stop: Esc or space.")

    def action_stop(self):
        session = self.app.session
        was_moving = session.moving
        session.stop()
        if was_moving:
            self._say("Stop: motion frozen.", error=True)

    def action_stop_if_moving(self):
        self.action_stop()

    def check_action(self, action, parameters):
        if action == "stop_if_moving":
            return self.app.session.moving
        return True

    def action_next_tab(self):
        tabs = self.query_one("#tabs", TabbedContent)
        tabs.active = TABS[(TABS.index(tabs.active) + 1) % len(TABS)]

    def _set_running(self, running):
        for widget_id in ("kind", "count", "fixed", "random", "planes", "out", "generate", "cell-settings"):
            self.query_one(f"#{widget_id}").disabled = running
        if running:
            self.query_one("#move", Button).disabled = True

    # -- polling ----------------------------------------------------------------

    def _poll(self):
        """10 Hz: show the run's snapshot (or the idle cell's) and drain its events."""
        session = self.app.session
        run = session.run
        if run is not None:
            snap = run.snapshot()
            self.query_one(JointReadout).show(snap.current, session.link.motion.delta, snap.joints)
            self.query_one(CellState).show(snap.connection, snap.laser_mm, snap.fault, not snap.finished)
            self.query_one(RunProgress).show(snap.done, snap.total, snap.eta_s, snap.samples, snap.bad_reads,
                                             run.plan.reads_laser)
            self._drain(run)
        elif session.link is not None:
            st = session.link.status()
            self.query_one(JointReadout).show(st.current, st.delta, st.joints)
            self.query_one(CellState).show(st.connection, st.laser_mm, st.fault, st.moving)

    def _drain(self, run):
        while True:
            try:
                event = run.events.get_nowait()
            except queue.Empty:
                return
            if event.kind == "sample":
                self.query_one(SampleTable).add_sample(event.row)
            elif event.kind == "fault":
                self._say(f"Fault: {event.message}. Motion stopped; the samples so far are in the file.", error=True)
            elif event.kind == "done":
                self._finished(run)
                return

    def _finished(self, run):
        session = self.app.session
        session.run = None
        self._set_running(False)
        snap = run.snapshot()
        self._forget_plan("No path: the robot has moved; Generate a new one (ctrl+g).")
        if self.out is not None:
            # The next run writes a new file (this one is offered to the optimization).
            self.query_one("#out", Input).value = ""
            if snap.samples + snap.bad_reads:
                session.last_samples = Path(self.out)
        if snap.fault:
            return
        if snap.stopped:
            self._say(f"Stopped after {snap.done} of {snap.total} poses.", error=True)
        elif run.plan.reads_laser:
            self._say(f"Done: {snap.samples} samples, {snap.bad_reads} bad reads, in {self.out}. "
                      "Optimize them with F4.")
        else:
            self._say("Done: position reached.")

    # -- workers --------------------------------------------------------------

    def on_worker_state_changed(self, event):
        worker = event.worker
        if event.state not in (WorkerState.SUCCESS, WorkerState.ERROR):
            return
        error = worker.error if event.state == WorkerState.ERROR else None
        text = None if error is None else error_text(error)
        if worker.group == "connect":
            if error is not None:
                self.query_one(CellState).show("not connected", fault=text)
                self._say(f"Cannot connect: {text}", error=True)
            else:
                session = self.app.session
                if session.link is not None:  # an earlier connect finished last
                    session.link.close()
                session.link = worker.result
                self._say(f"Connected to the {self.app.session.cell.describe()}.")
        elif worker.group == "plan":
            if error is not None:
                self._forget_plan("No path.")
                self._say(text, error=True)
            else:
                self._show_plan(worker.result)
        elif worker.group == "laser-test":
            value = worker.result
            reading = text or ("out of range" if value is None else f"{value:.4f} mm")
            self.query_one(CellSettings).say(f"Laser read test: {reading}")

    def _say(self, message, error=False):
        self.query_one("#message", Static).update(Text(message, style="bold red" if error else ""))


def _new_sample_file(folder):
    """``samples-DATE-TIME.txt`` in `folder`, numbered if that name is taken."""
    stem = time.strftime("samples-%Y%m%d-%H%M%S")
    path, n = folder / f"{stem}.txt", 1
    while path.exists():
        n += 1
        path = folder / f"{stem}-{n}.txt"
    return path
