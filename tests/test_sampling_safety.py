"""`planecal sample` checks all before the robot moves: the file, its lock, the seed; resume mends a torn line."""

import dataclasses
import threading

import numpy as np
import pytest

from planecal_core import SampleWriter, load_samples
from planecal_core.cli import main
from planecal_core.errors import InputError
from planecal_core.hal import CellSpec
from planecal_core.sampling import MAX_RANDOM_POSES, RobotPosition, plan_path
from planecal_core.workflows import PoseRequest, SamplingRequest, SessionEventKind, check_sampling, start_sampling
from planecal_core.workflows import sampling as sampling_workflow
from tests.support.paths import MC70, MC70_3PLANES

HOME = "8388608\t8388608\t8388608\t8388608\t8388608\t8388608"
FAST = 0.001


@pytest.fixture
def no_motion(monkeypatch):
    """The cell must not even open: every check comes first."""

    def refuse(*args, **kwargs):
        raise AssertionError("the cell was opened")

    monkeypatch.setattr(sampling_workflow, "open_cell", refuse)


def sample(out, *more):
    return main(["sample", "--profile", str(MC70), "--count", "3", "--sim", "5", "--seed", "5", "--cycle-ms", "1",
                 "--out", str(out), *more])


def one_line(capsys):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


def request(profile, out, count=3, resume=False, seed=5):
    return SamplingRequest(profile, CellSpec.parse("sim:5"), out, PoseRequest(count, seed=seed), resume,
                           period=FAST, reply_timeout=1.0)


def test_an_output_in_a_missing_folder_is_refused_before_the_cell_opens(no_motion, tmp_path, capsys):
    out = tmp_path / "no" / "such" / "run.txt"
    assert sample(out) == 2
    line = one_line(capsys)
    assert str(out) in line and f"folder {out.parent} does not exist" in line


def test_an_unwritable_output_is_refused_before_the_cell_opens(no_motion, tmp_path, capsys):
    out = tmp_path / "run.txt"
    out.write_text(f"q1 q2 q3 q4 q5 q6 Dm plane\n{HOME}\t80.0\t1\n")
    out.chmod(0o444)
    try:
        with open(out, "a"):
            pytest.skip("running as root: a read-only file is writable")
    except PermissionError:
        pass
    assert sample(out, "--resume") == 2
    assert "cannot write sample file" in one_line(capsys)


def test_a_negative_seed_is_refused_before_the_cell_opens(no_motion, mc70, tmp_path):
    with pytest.raises(InputError, match="seed: expected a whole number >= 0, got -1"):
        check_sampling(request(mc70, tmp_path / "run.txt", seed=-1))
    with pytest.raises(InputError, match="seed"):
        check_sampling(request(mc70, tmp_path / "run.txt", seed=(3, -2)))
    assert not (tmp_path / "run.txt").exists()


def test_a_fixed_distance_out_of_the_sensors_range_is_refused_before_the_cell_opens(no_motion, tmp_path, capsys):
    assert sample(tmp_path / "run.txt", "--fixed-distance", "200") == 2
    assert "fixed distance: expected 0 (random) or 65 to 95 mm, got 200" in one_line(capsys)


def test_more_random_poses_than_one_run_plans_are_refused_before_the_cell_opens(no_motion, tmp_path, capsys):
    # --count 10**12 was planned after the move to the calibration position, until the memory ran out (24 GB).
    assert sample(tmp_path / "run.txt", "--count", str(10**12)) == 2
    assert one_line(capsys) == (f"planecal sample: count: {10**12} samples are more than the 10000 random poses one "
                                "run plans; sample fewer")
    # Within the bound per plate, beyond it over three.
    assert main(["sample", "--profile", str(MC70_3PLANES), "--count", "4000", "--sim", "5", "--out",
                 str(tmp_path / "run.txt")]) == 2
    assert one_line(capsys) == ("planecal sample: count: 4000 samples on each of 3 plates are more than the 10000 "
                                "random poses one run plans; sample fewer, or the plates in turn (--planes)")
    assert not (tmp_path / "run.txt").exists()


def test_the_planner_refuses_more_random_poses_than_it_plans(mc70):
    position = RobotPosition(np.rint(mc70.zero).astype(np.int64), np.zeros(6, dtype=np.int64))
    assert MAX_RANDOM_POSES == 10_000
    with pytest.raises(InputError, match=r"^count: 10001 samples are more than the 10000 random poses one run plans"):
        plan_path(mc70, position, "samples", count=10_001)


def test_a_resumed_file_that_is_not_a_sample_file_is_refused_before_the_cell_opens(no_motion, tmp_path, capsys):
    out = tmp_path / "notes.txt"
    out.write_text("shopping list\n")
    assert sample(out, "--resume") == 2
    assert str(out) in one_line(capsys)


def test_a_file_another_run_writes_is_refused_before_the_cell_opens(no_motion, tmp_path, capsys):
    out = tmp_path / "run.txt"
    out.write_text(f"q1 q2 q3 q4 q5 q6 Dm plane\n{HOME}\t80.0\t1\n")
    with SampleWriter(out, resume=True):  # another run holds it
        for more in (("--resume",), ()):
            assert sample(out, *more) == 2
            assert one_line(capsys) == (f"planecal sample: {out}: in use by another sampling run (the file is "
                                        "locked); wait for it to end, or choose another file")
    assert len(load_samples(out)) == 1  # nothing written by the refused runs
    new = tmp_path / "new.txt"
    with SampleWriter(new):  # a new file, its first sample not yet taken
        assert sample(new) == 2
        assert f"{new}: in use by another sampling run" in one_line(capsys)
    assert not new.exists()  # the other run wrote nothing: it leaves nothing


def test_two_resumed_runs_on_one_file_never_both_write(mc70, tmp_path, capsys):
    out = tmp_path / "run.txt"
    fast = dataclasses.replace(mc70, sampling=dataclasses.replace(mc70.sampling, buffer_size=20))
    first = start_sampling(request(fast, out, count=7))
    sampled = threading.Event()
    try:
        while not first.join(0.02):
            if any(e.kind is SessionEventKind.SAMPLE for e in sampling_workflow.drain(first.events)):
                sampled.set()
                break
        assert sampled.is_set(), first.outcome().error
        # The second run: the same file, resumed, while the first one writes.
        assert sample(out, "--resume", "--count", "7") == 2
        assert f"{out}: in use by another sampling run" in one_line(capsys)
    finally:
        assert first.join(120)
    assert first.outcome().error is None
    final = load_samples(out)
    assert len(final) + final.bad_reads == 7


def test_resume_cuts_a_torn_last_line_and_counts_after_the_cut(no_motion, mc70, tmp_path):
    out = tmp_path / "run.txt"
    out.write_text(f"q1 q2 q3 q4 q5 q6 Dm plane\n{HOME}\t80.00000\t1\n{HOME}\t0\t1\n8388608\t83886")
    with check_sampling(request(mc70, out, count=5, resume=True)) as check:
        assert check.skip == 2 and not check.complete
        assert check.warnings == (f"{out}:4: torn last line b'8388608\\t83886' cut off",)
    assert out.read_text().endswith(f"{HOME}\t0\t1\n")


def test_resume_after_a_torn_line_completes_the_file(tmp_path, capsys):
    out = tmp_path / "run.txt"
    assert sample(out, "--count", "2") == 0
    kept = load_samples(out)
    with open(out, "a") as f:
        f.write("8388608\t8388")  # a writer killed mid-row
    capsys.readouterr()
    assert sample(out, "--resume", "--count", "3") == 0
    err = capsys.readouterr().err
    assert "torn last line" in err
    final = load_samples(out)
    assert len(final) + final.bad_reads == 3  # the torn row taken again
    assert np.array_equal(final.counts[: len(kept)], kept.counts)


def test_a_run_that_never_samples_leaves_no_file(mc70, tmp_path):
    out = tmp_path / "run.txt"
    session = start_sampling(request(mc70, out))
    session.stop()
    assert session.join(30)
    assert session.outcome().stopped and not out.exists()


def test_ctrl_c_before_the_first_sample_says_no_file_was_written(tmp_path, capsys, monkeypatch):
    from planecal_core.cli import sample as sample_cli

    def interrupted(session):
        raise KeyboardInterrupt  # Ctrl-C during the move to the calibration position

    monkeypatch.setattr(sample_cli, "follow", interrupted)
    out = tmp_path / "run.txt"
    assert sample(out) == 130
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1] == f"interrupted: motion stopped; no sample taken, {out} not written"
    assert not out.exists()


# -- against the emulators: Ctrl-C then --resume; a laser lost mid-run --------------------------------------------


@pytest.fixture
def emulators(mc70):
    from planecal_core.encoder import counts_from_joints
    from planecal_core.sampling import calibration_joints
    from planecal_core.sim import LaserEmulator, RtEmulator, SimCell

    # At the calibration position already: the runs' first moves are short.
    start = np.rint(counts_from_joints(calibration_joints(mc70), mc70.zero, mc70.gain, mc70.coupling))
    cell = SimCell(mc70, seed=6, start_counts=start)
    rt, laser = RtEmulator(cell).start(), LaserEmulator(cell).start()
    yield cell, rt, laser
    rt.close()
    laser.close()


def emulated_request(profile, rt, laser, out, count, resume=False, local_port=0):
    cell = CellSpec.parse(f"udp://127.0.0.1:{rt.port}?local_port={local_port}", f"serial://{laser.path}?baud=115200")
    fast = dataclasses.replace(profile, sampling=dataclasses.replace(profile.sampling, buffer_size=20))
    # 2 ms cycles: half the datagrams of 1 ms, for an emulator that shares its process with the test.
    return SamplingRequest(fast, cell, out, PoseRequest(count, seed=4), resume, period=0.002, reply_timeout=1.0)


def run_until(session, samples):
    """The rows `session` wrote, once it has written `samples` (then stopped, as Ctrl-C does) or ended."""
    rows = []
    while not session.join(0.02):
        rows += [e.row for e in sampling_workflow.drain(session.events) if e.kind is SessionEventKind.SAMPLE]
        if len(rows) >= samples:
            session.stop()  # what `planecal sample` does on Ctrl-C (SIGINT) or SIGTERM
    rows += [e.row for e in sampling_workflow.drain(session.events) if e.kind is SessionEventKind.SAMPLE]
    return rows


def test_stopped_then_resumed_against_one_emulator_completes_the_file_in_order(mc70, emulators, tmp_path):
    cell, rt, laser = emulators
    out = tmp_path / "run.txt"
    first = start_sampling(emulated_request(mc70, rt, laser, out, 5))
    taken = run_until(first, 2)
    assert first.outcome().stopped and first.outcome().error is None
    kept = load_samples(out)
    assert 2 <= len(kept) + kept.bad_reads < 5
    # The same emulator, a new session: it starts where the first left the robot.
    with check_sampling(emulated_request(mc70, rt, laser, out, 5, resume=True)) as check:
        assert check.skip == len(taken)
    second = start_sampling(emulated_request(mc70, rt, laser, out, 5, resume=True))
    more = run_until(second, 99)
    outcome = second.outcome()
    assert outcome.error is None and not outcome.stopped, outcome.error
    assert not cell.braked and rt.sessions == 2
    final = load_samples(out)
    assert len(final) + final.bad_reads == 5 == len(taken) + len(more)
    # Rows in order: the first run's, then the second's, as they were taken.
    assert np.array_equal(final.counts[: len(kept)], kept.counts)
    good = [r.counts for r in taken + more if r.distance_mm is not None]
    assert np.array_equal(final.counts, good)


def test_a_laser_lost_mid_run_is_one_line_exit_1_and_keeps_the_rows(mc70, emulators, tmp_path):
    cell, rt, laser = emulators
    out = tmp_path / "run.txt"
    session = start_sampling(emulated_request(mc70, rt, laser, out, 6))
    rows, lost = [], False
    while not session.join(0.02):
        rows += [e.row for e in sampling_workflow.drain(session.events) if e.kind is SessionEventKind.SAMPLE]
        if rows and not lost:
            lost = True
            laser.unplug()
    error = session.outcome().error
    assert error is not None and error.exit_code == 1
    assert str(error).startswith(f"laser {laser.path}: connection lost (") and "\n" not in str(error)
    assert session.cell.closed and not session.cell.motion.moving
    kept = load_samples(out)
    assert len(kept) + kept.bad_reads == session.outcome().samples + session.outcome().bad_reads >= 1


def test_sample_cli_laser_lost_is_one_line_exit_1_and_keeps_the_rows(emulators, tmp_path, capsys, monkeypatch):
    cell, rt, laser = emulators
    out = tmp_path / "run.txt"
    written = threading.Event()
    append = SampleWriter.append

    def append_and_tell(self, *args, **kwargs):
        append(self, *args, **kwargs)
        written.set()

    monkeypatch.setattr(SampleWriter, "append", append_and_tell)

    def unplug():
        if written.wait(60):
            laser.unplug()

    unplugging = threading.Thread(target=unplug, daemon=True)
    unplugging.start()
    code = main(["sample", "--profile", str(MC70), "--count", "4", "--seed", "4", "--rt", f"127.0.0.1:{rt.port}",
                 "--local-port", "0", "--laser", laser.path, "--out", str(out)])
    unplugging.join(5)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 1, err
    assert err[-1] in (f"planecal sample: laser {laser.path}: connection lost ({why})"
                       for why in ("Input/output error", "device disconnected"))
    assert "Traceback" not in "\n".join(err)
    kept = load_samples(out)
    assert 1 <= len(kept) + kept.bad_reads < 4
    assert f"{len(kept)} samples and {kept.bad_reads} bad reads written to {out}" in err[-2]
