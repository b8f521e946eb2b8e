"""The sampling screen (seed 7.3.1, figure 52).

Choose a path (to home, to the calibration position, or N samples), generate
it, move: the steps of `planecal_core.workflows`' sampling sequence
(``planecal sample``'s), taken one by one by the operator. A sampling path
generated right after the move to the calibration position allows for the
distance bias read there, as ``planecal sample`` does. The motion loop and the
run are the hardware layer's threads; this screen polls the run's snapshot at
10 Hz and drains its events, and its workers report by typed messages.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any, ClassVar

from rich.text import Text
from textual import on, work
from textual.app import ComposeResult
from textual.binding import Binding, BindingType
from textual.containers import Horizontal, Vertical
from textual.message import Message
from textual.widgets import (
    Button,
    Checkbox,
    Footer,
    Header,
    Input,
    Label,
    RadioSet,
    Static,
    TabbedContent,
    TabPane,
)

from planecal_core import InputError, PlanecalError, Profile, SampleWriter
from planecal_core.hal import Cell
from planecal_core.sampling import (
    Plan,
    PlanKind,
    RunEventKind,
    SampleRow,
    SamplingRun,
    measure_distance_bias,
    run_plan,
)
from planecal_core.workflows import (
    CheckedPoses,
    PoseRequest,
    SamplingCheck,
    SamplingRequest,
    check_poses,
    check_sampling,
    drain,
    options,
    plate_tallies,
    simulated_truth,
)
from planecal_core.workflows.sampling import Seed

from ..base import SessionScreen
from ..css import stylesheet
from ..fields import FieldError, read_field
from ..session import CellChoice, Session
from ..widgets import (
    CellSettings,
    CellState,
    Check,
    Choice,
    JointReadout,
    PlateCounts,
    RunProgress,
    SafetyBanner,
    SampleTable,
)
from ..work import Failed, deliver
from .path_dialog import PathDialog

KINDS = ((PlanKind.HOME, "To home"), (PlanKind.CALIBRATION, "To calibration position"),
         (PlanKind.SAMPLES, "Sampling"))
POLL_PERIOD = 0.1


class SamplingScreen(SessionScreen):
    """Path choice, Generate, Move, Stop; live state, progress and samples.

    Attributes
    ----------
    plan : Plan or None
        The path Move runs.
    last_run : SamplingRun or None
        The run this screen shows, kept when it ends.
    resume : Path or None
        The sample file chosen to continue (ctrl+o): Generate plans the poses
        it still lacks, Move appends to it.
    """

    DEFAULT_CSS = stylesheet(__file__)
    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("ctrl+g", "generate", "Generate"),
        Binding("ctrl+r", "move", "Move"),
        # "Open" as on the optimization screen (a sample file, here to continue it): "Resume" would not fit 80 columns.
        Binding("ctrl+o", "resume", "Open", tooltip="continue a sample file a stop cut short (resume)"),
        # Stop wins over every widget. While something moves the app's own
        # Esc, space and ctrl+c stop it, on every screen; this one also
        # freezes a held delta when no run is under way.
        Binding("escape", "stop", "Stop", priority=True),
        Binding("ctrl+t", "next_tab", "Next tab", show=False),
    ]

    class Connected(Message):
        """The cell is open."""

        def __init__(self, link: Cell) -> None:
            super().__init__()
            self.link = link

    class ConnectFailed(Failed):
        """The cell could not be opened."""

    class Planned(Message):
        """A path is ready; `bias_mm` is the distance bias it allows for, when one was read.

        `check` is the resumed file, checked and held locked for the run (None for a new file).
        """

        def __init__(self, plan: Plan, bias_mm: float | None, check: SamplingCheck | None, settings: int) -> None:
            super().__init__()
            self.plan = plan
            self.bias_mm = bias_mm
            self.check = check
            self.settings = settings

    class PlanFailed(Failed):
        """No path could be made."""

    class LaserRead(Message):
        """The laser read test's reading, mm (None: out of range)."""

        def __init__(self, reading: float | None) -> None:
            super().__init__()
            self.reading = reading

    class LaserFailed(Failed):
        """The laser read test failed."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.plan: Plan | None = None
        self.plan_count = 0
        # Counts the changes of the controls that make the path: a path made
        # from other settings than the ones on screen is never run.
        self._settings = 0
        self.out: Path | None = None
        # Samples the file held before the run (a resumed file).
        self._before = 0
        # The rows of the sampling run shown, for the counts per plate; the plates warned about.
        self._rows: list[SampleRow] = []
        self._warned: set[int] = set()
        self.last_run: SamplingRun | None = None
        self.resume: Path | None = None
        # The resumed file of the path generated, locked until Move hands it to the run.
        self._check: SamplingCheck | None = None
        self._generation: int | None = None
        # The robot stands where a move to the calibration position ended: a
        # sampling path planned now allows for the distance bias read here.
        self._at_calibration = False

    def compose(self) -> ComposeResult:
        yield Header()
        yield SafetyBanner()
        with Horizontal(id="body"):
            with Vertical(id="controls"):
                with RadioSet(id="kind", compact=True):
                    for kind, label in KINDS:
                        yield Choice(label, value=kind == "samples", id=f"kind-{kind}")
                with Horizontal(classes="row"):
                    yield Label("Samples/plate", classes="label")
                    yield Input("30", id="count", compact=True)
                with Horizontal(classes="row"):
                    yield Label("Fixed dist. mm", classes="label")
                    yield Input("0", id="fixed", compact=True, tooltip="0 = a random distance for every sample")
                yield Check("Random orientation", value=True, id="random", compact=True)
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
                    yield PlateCounts(id="plates")
                with TabPane("Samples", id="samples"):
                    yield SampleTable(id="sample-table")
                with TabPane("Settings", id="settings"):
                    yield CellSettings(id="cell-settings")
        yield Static("", id="message")
        yield Footer(compact=True, show_command_palette=False)

    def on_mount(self) -> None:
        self.query_one(CellState).show("not connected")
        self.query_one("#count", Input).focus()
        self.set_interval(POLL_PERIOD, self._poll)

    def on_screen_resume(self) -> None:
        session = self.session
        if self._generation != session.profile_generation:
            self._generation = session.profile_generation
            self._profile_changed()

    def _profile_changed(self) -> None:
        session = self.session
        profile = session.profile
        planes = self.query_one("#planes", Input)
        planes.value = "all"
        planes.disabled = profile is None or len(profile.planes) < 2
        self._forget_plan("No path yet: choose one and Generate (ctrl+g).")
        if profile is None:
            self._say("Choose a profile first (F2).", error=True)
            return
        self.query_one(CellSettings).fill(session.cell, profile.connection)
        self._connect(session.cell)

    # -- connection -----------------------------------------------------------

    def _connect(self, choice: CellChoice) -> None:
        session = self.session
        if session.moving:
            self._say("Stop the motion before connecting again.", error=True)
            return
        profile = session.profile
        if profile is None:
            self._say("Choose a profile first (F2).", error=True)
            return
        session.disconnect()
        session.cell = choice
        self._at_calibration = False
        self.session_app.update_subtitle()
        self.query_one(CellState).show("connecting")
        self._say(f"Connecting to the {choice.describe()} ...")
        self._open(choice, profile)

    @work(thread=True, exclusive=True, group="connect", exit_on_error=False)
    def _open(self, choice: CellChoice, profile: Profile) -> None:
        # A connect that a newer one replaced closes what it opened.
        deliver(self, lambda: choice.open(profile), self.Connected, self.ConnectFailed, discard=Cell.close)

    @on(Connected)
    def _connected(self, message: Connected) -> None:
        session = self.session
        if session.link is not None:  # an earlier connect finished last
            session.link.close()
        session.link = message.link
        self._say(f"Connected to the {session.cell.describe()}.")

    @on(ConnectFailed)
    def _connect_failed(self, message: ConnectFailed) -> None:
        self.query_one(CellState).show("not connected", fault=message.text)
        self._say(f"Cannot connect: {message.text}", error=True)

    def on_cell_settings_connect(self, message: CellSettings.Connect) -> None:
        self._connect(message.choice)

    def on_cell_settings_laser_test(self, message: CellSettings.LaserTest) -> None:
        link = self.session.link
        if link is None:
            self.query_one(CellSettings).say("Not connected.")
            return
        self._laser_test(link)

    @work(thread=True, exclusive=True, group="laser-test", exit_on_error=False)
    def _laser_test(self, link: Cell) -> None:
        deliver(self, link.read_laser, self.LaserRead, self.LaserFailed)

    @on(LaserRead)
    def _laser_read(self, message: LaserRead) -> None:
        value = message.reading
        self._laser_says("out of range" if value is None else f"{value:.4f} mm")

    @on(LaserFailed)
    def _laser_failed(self, message: LaserFailed) -> None:
        self._laser_says(message.text)

    def _laser_says(self, reading: str) -> None:
        self.query_one(CellSettings).say(f"Laser read test: {reading}")

    # -- plan -----------------------------------------------------------------

    def _kind(self) -> PlanKind:
        index = self.query_one("#kind", RadioSet).pressed_index
        return KINDS[index][0]

    def _pose_request(self, seed: Seed) -> PoseRequest:
        """The poses the controls ask for; `FieldError` names a bad control."""
        count = read_field(self.query_one("#count", Input), "Samples/plate", options.samples_per_plane)
        fixed = read_field(self.query_one("#fixed", Input), "Fixed distance", options.fixed_distance_mm)
        return PoseRequest(count, fixed_distance_mm=fixed, random_orientation=self.query_one("#random",
                           Checkbox).value, planes=self.query_one("#planes", Input).value.strip(), seed=seed)

    def _poses(self, profile: Profile, request: PoseRequest) -> CheckedPoses:
        """`request` checked; `FieldError` says what is wrong with it."""
        try:
            return check_poses(profile, request)
        except PlanecalError as exc:
            raise FieldError(str(exc)) from None

    def _out(self) -> Path | None:
        """The Output field's file (None when empty)."""
        text = self.query_one("#out", Input).value.strip()
        return Path(text) if text else None

    def _exists(self, out: Path | None) -> bool:
        """`out` is a file that a new run would refuse; the message offers to resume it."""
        if out is None or self.resume is not None or not out.exists():
            return False
        self._say(f"{out}: file exists. Resume it with ctrl+o (it is continued up to Samples/plate on each "
                  "plate), or change Output.", error=True)
        return True

    def action_generate(self) -> None:
        """Plan the chosen path from where the robot is, in a worker."""
        session = self.session
        if session.moving:
            self._say("A move is under way; stop it first (Esc).", error=True)
            return
        link = session.link
        if link is None:
            self._say("Not connected to the cell (see the Settings tab).", error=True)
            return
        kind = self._kind()
        # A seeded cell plans reproducibly; the real one at random unless asked.
        base = session.cell.plan_seed
        seed = None if base is None else (base, self.plan_count + 1)
        resume = None
        try:
            poses = None
            if kind is PlanKind.SAMPLES:
                request = self._pose_request(seed)
                poses = self._poses(link.profile, request)
                if self.resume is not None:
                    choice = session.cell
                    resume = SamplingRequest(link.profile, choice.spec, self.resume, request, resume=True,
                                             period=choice.period, reply_timeout=choice.reply_timeout)
        except FieldError as exc:
            # The path of earlier settings is not the one asked for now.
            self._forget_plan("No path.")
            self._say(str(exc), error=True)
            return
        if poses is not None and self._exists(self._out()):
            self._forget_plan("No path.")
            return
        self.plan_count += 1
        self._forget_plan("Generating the path ...")
        self._make_plan(session, kind, seed, poses, resume, self._at_calibration, self._settings)

    @on(Input.Changed, "#count, #fixed, #planes")
    @on(RadioSet.Changed, "#kind")
    @on(Checkbox.Changed, "#random")
    def _path_setting_changed(self) -> None:
        """A control of the path changed: the path generated before is stale."""
        self._settings += 1
        if self.plan is not None:
            self._forget_plan("The settings changed: Generate the path again (ctrl+g) before Move.")

    @work(thread=True, exclusive=True, group="plan", exit_on_error=False)
    def _make_plan(self, session: Session, kind: PlanKind, seed: Seed, poses: CheckedPoses | None,
                   resume: SamplingRequest | None, read_bias: bool, settings: int) -> None:
        def plan() -> tuple[Plan, float | None, SamplingCheck | None]:
            if poses is None:
                return session.plan_move(kind, seed), None, None
            # A resumed file is checked as `planecal sample --resume` checks it, and stays locked until the run.
            check = None if resume is None else check_sampling(resume)
            try:
                if check is not None and check.complete:
                    raise InputError(f"{check.request.out}: already holds {check.skip} samples of the "
                                     f"{check.poses.wanted} asked for: nothing to resume")
                link = session.link
                bias = measure_distance_bias(link) if read_bias and link is not None else None
                skip = 0 if check is None else check.skip
                return session.plan_samples(poses if check is None else check.poses, bias or 0.0, skip), bias, check
            except BaseException:
                if check is not None:
                    check.close()
                raise

        def discard(made: tuple[Plan, float | None, SamplingCheck | None]) -> None:
            if made[2] is not None:
                made[2].close()

        deliver(self, plan, lambda made: self.Planned(*made, settings), self.PlanFailed, discard=discard)

    @on(Planned)
    def _planned(self, message: Planned) -> None:
        if message.settings != self._settings:
            if message.check is not None:
                message.check.close()
            self._forget_plan("The settings changed while the path was made: Generate it again (ctrl+g).")
            return
        plan = message.plan
        self.plan = plan
        self._check = message.check
        minutes, seconds = divmod(int(round(plan.duration_s)), 60)
        what = {PlanKind.HOME: "to home", PlanKind.CALIBRATION: "to the calibration position"}.get(
            plan.kind, f"{len(plan)} samples")
        text = Text(f"Path {what}: {plan.via_points} via points, about {minutes} min {seconds:02d} s")
        if message.check is not None:
            text.append(f"\ncontinuing {message.check.request.out.name} ({message.check.skip} samples in it)")
        if plan.reads_laser:
            text.append(f"\n{plan.rejected} poses rejected by the collision check, {plan.unreachable} unreachable")
        if message.bias_mm is not None:
            text.append(f"\nreadings {message.bias_mm:+.1f} mm off nominal")
        self.query_one("#plan-info", Static).update(text)
        self.query_one("#move", Button).disabled = False
        warnings = "" if message.check is None else "".join(f" {w}." for w in message.check.warnings)
        self._say(f"Path ready.{warnings} Hold the enabling switch on the teach pendant and Move (ctrl+r).")

    @on(PlanFailed)
    def _plan_failed(self, message: PlanFailed) -> None:
        self._forget_plan("No path.")
        self._say(message.text, error=True)

    def _forget_plan(self, text: str) -> None:
        self.plan = None
        if self._check is not None:  # the resumed file is free again
            self._check.close()
            self._check = None
        self.query_one("#move", Button).disabled = True
        self.query_one("#plan-info", Static).update(text)

    # -- move and stop --------------------------------------------------------

    def action_move(self) -> None:
        """Run the path generated last."""
        session = self.session
        link, profile = session.link, session.profile
        if session.moving:
            return
        if self.plan is None or link is None or profile is None:
            self._say("Generate a path first (ctrl+g).", error=True)
            return
        out: Path | None = None
        target: str | Path | SampleWriter | None = None
        before = 0
        if self.plan.reads_laser:
            if self._check is not None:
                # The resumed file, checked and locked at Generate: the run appends to it and closes it.
                out, target, before = self._check.request.out, self._check.writer, self._check.skip
                self._check = None
            else:
                field = self.query_one("#out", Input)
                if not field.value.strip():
                    field.value = str(_new_sample_file(session.sample_dir))
                out = target = Path(field.value.strip())
                if self._exists(out):
                    return
        comments = [f"profile {profile.path or profile.name}", session.cell.describe()]
        try:
            session.run = run_plan(link, self.plan, out=target, comments=comments)
        except PlanecalError as exc:
            if isinstance(target, SampleWriter):
                target.close()
                self._forget_plan("No path: Generate it again (ctrl+g).")
            self._say(str(exc), error=True)
            return
        self._at_calibration = False
        self.out, self._before = out, before
        self.last_run = session.run
        if out is not None:
            self.query_one(SampleTable).clear()
            self._rows, self._warned = [], set()
            self.query_one(PlateCounts).show(plate_tallies(self.plan, ()))
        self._set_running(True)
        self._say("Moving: the robot moves while the enabling switch is held. Stop: Esc or space.")

    def action_stop(self) -> None:
        """Stop the motion at once."""
        session = self.session
        was_moving = session.moving
        session.stop()
        if was_moving:
            self._say("Stop: motion frozen.", error=True)

    def _set_running(self, running: bool) -> None:
        for widget_id in ("kind", "count", "fixed", "random", "planes", "out", "generate", "cell-settings"):
            self.query_one(f"#{widget_id}").disabled = running
        if running:
            self.query_one("#move", Button).disabled = True

    # -- polling ----------------------------------------------------------------

    def _poll(self) -> None:
        """10 Hz: show the run's snapshot (or the idle cell's) and drain its events."""
        session = self.session
        run, link = session.run, session.link
        if run is not None:
            snap = run.snapshot()
            self.query_one(JointReadout).show(snap.current, run.cell.motion.delta, snap.joints)
            self.query_one(CellState).show(snap.connection, snap.laser_mm, snap.fault, not snap.finished)
            self.query_one(RunProgress).show(snap.done, snap.total, snap.eta_s, snap.samples, snap.bad_reads,
                                             run.plan.reads_laser)
            self._drain(run)
        elif link is not None:
            st = link.status()
            self.query_one(JointReadout).show(st.current, st.delta, st.joints)
            self.query_one(CellState).show(st.connection, st.laser_mm, st.fault, st.moving)

    def _drain(self, run: SamplingRun) -> None:
        for event in drain(run.events):
            if event.kind is RunEventKind.SAMPLE and event.row is not None:
                self.query_one(SampleTable).add_sample(event.row)
                self._count(run, event.row)
            elif event.kind is RunEventKind.FAULT:
                self._say(f"Fault: {event.message}. Motion stopped; the samples so far are in the file.", error=True)
            elif event.kind is RunEventKind.DONE:
                self._finished(run)
                return

    def _count(self, run: SamplingRun, row: SampleRow) -> None:
        """Count `row` on its plate; a plate that loses too many poses is said at once."""
        self._rows.append(row)
        tallies = plate_tallies(run.plan, self._rows)
        self.query_one(PlateCounts).show(tallies)
        for tally in tallies:
            if tally.lossy and tally.plate not in self._warned:
                self._warned.add(tally.plate)
                self._say(f"Warning: {tally.warning()}.", error=True)

    def _finished(self, run: SamplingRun) -> None:
        session = self.session
        session.run = None
        self._set_running(False)
        snap = run.snapshot()
        self._forget_plan("No path: the robot has moved; Generate a new one (ctrl+g).")
        out, before = self.out, self._before
        self.resume, self._before = None, 0
        if out is not None:
            # The next run writes a new file (this one is offered to the optimization, and to resume).
            self.query_one("#out", Input).value = ""
            if out.exists():
                session.last_samples = out
                truth = simulated_truth(run.cell)
                if truth is not None:
                    session.truths[out.resolve()] = truth
        if snap.fault:
            return
        added = f"{snap.samples} samples, {snap.bad_reads} bad reads"
        if before:
            added += f" added to the {before} before"
        if snap.stopped:
            kept = f"; {added} kept in {out}: ctrl+o resumes it" if out is not None else ""
            self._say(f"Stopped after {snap.done} of {snap.total} poses{kept}.", error=True)
        elif run.plan.reads_laser:
            lossy = [t.warning() for t in plate_tallies(run.plan, self._rows) if t.lossy]
            if lossy:
                self._say(f"Done: {added}, in {out}. Warning: {'; '.join(lossy)}.", error=True)
            else:
                self._say(f"Done: {added}, in {out}. Optimize them with F4.")
        else:
            self._at_calibration = run.plan.kind is PlanKind.CALIBRATION
            self._say("Done: position reached.")

    def action_resume(self) -> None:
        """Choose a sample file to continue: the Output field's, or the one sampled last, by default."""
        session = self.session
        if session.moving:
            self._say("A move is under way; stop it first (Esc).", error=True)
            return
        out = self._out()
        default = out if out is not None and out.is_file() else session.last_samples
        suggestions = [("sampled last", session.last_samples)] if session.last_samples is not None else []
        self.app.push_screen(PathDialog("Continue a sample file (resume)", default=default, suggestions=suggestions,
                                        browse=session.sample_dir), self._resume_chosen)

    def _resume_chosen(self, path: Path | None) -> None:
        if path is None:
            return
        self.resume = path
        self.query_one("#out", Input).value = str(path)
        self.query_one("#kind-samples", Choice).value = True
        self._settings += 1
        self._forget_plan(f"Resume {path.name}: Generate (ctrl+g) the poses it still lacks.")
        self._say(f"Resuming {path}: Generate (ctrl+g) plans the rest, up to Samples/plate on each plate; Move "
                  "appends to the file.")

    @on(Input.Changed, "#out")
    def _output_changed(self, event: Input.Changed) -> None:
        """Another Output than the file being resumed: a new file, and the resumed path is not its path."""
        if self.resume is not None and event.value.strip() != str(self.resume):
            self.resume = None
            self._settings += 1
            if self.plan is not None:
                self._forget_plan("The output changed: Generate the path again (ctrl+g) before Move.")

    def _say(self, message: str, error: bool = False) -> None:
        self.query_one("#message", Static).update(Text(message, style="bold red" if error else ""))


def _new_sample_file(folder: Path) -> Path:
    """``samples-DATE-TIME.txt`` in `folder`, numbered if that name is taken."""
    stem = time.strftime("samples-%Y%m%d-%H%M%S")
    path, n = folder / f"{stem}.txt", 1
    while path.exists():
        n += 1
        path = folder / f"{stem}-{n}.txt"
    return path
