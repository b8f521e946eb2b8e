"""End to end: sample the simulated cell, calibrate, recover its hidden joint offsets."""

import contextlib
import subprocess
import sys

import numpy as np
import pytest

from planecal_core import load_samples
from planecal_core.cli import main
from planecal_core.encoder import counts_from_joints
from planecal_core.hal import open_cell
from planecal_core.model import SystemModel, actuators_from_counts
from planecal_core.sampling import RunEventKind, calibration_joints, measure_distance_bias, plan_for_cell, run_plan
from planecal_core.sim import LaserEmulator, RtEmulator, SimCell, make_truth
from planecal_core.truth import load_truth
from tests.support.paths import MC70
from tests.support.recovery import assert_offsets_recovered

PROFILE = str(MC70)


@pytest.fixture(scope="module")
def profile(mc70):
    return mc70


def test_planecal_simulate_then_calibrate_recovers_joints_2_to_5(profile, tmp_path, capsys):
    out, truth_path = tmp_path / "sim.txt", tmp_path / "truth.json"
    code = main(["simulate", "--profile", PROFILE, "--count", "60", "--seed", "5", "--out", str(out),
                 "--truth", str(truth_path)])
    assert code == 0
    assert "60 samples" in capsys.readouterr().err
    truth = load_truth(truth_path)
    np.testing.assert_allclose(truth.encoder_zero, make_truth(profile, 5).encoder_zero, rtol=0, atol=1e-6)
    assert_offsets_recovered(profile, out, truth)


def emulated_run(profile, tmp_path, count, seed, period):
    start = np.rint(counts_from_joints(calibration_joints(profile), profile.zero, profile.gain, profile.coupling))
    cell = SimCell(profile, seed=seed, start_counts=start)
    rt, laser = RtEmulator(cell).start(), LaserEmulator(cell).start()
    out = tmp_path / "emulated.txt"
    try:
        with open_cell(profile, f"udp://127.0.0.1:{rt.port}?local_port=0", f"serial://{laser.path}?baud=115200",
                       period=period, reply_timeout=1.0) as hw:
            plan = plan_for_cell(hw, "samples", count=count, seed=seed, distance_bias_mm=measure_distance_bias(hw))
            run = run_plan(hw, plan, out)
            # A run says at most: one sample per pose, a fault, done.
            events = [run.events.get(timeout=60)]
            while events[-1].kind is not RunEventKind.DONE and len(events) < count + 2:
                events.append(run.events.get(timeout=60))
            assert events[-1].kind is RunEventKind.DONE, [e.kind for e in events]
            rows = [e.row for e in events if e.kind is RunEventKind.SAMPLE]
            snap = run.snapshot()
            assert snap.finished and snap.fault is None and snap.done == snap.total == count
    finally:
        rt.close()
        laser.close()
    return cell, out, rows


def test_sampling_through_the_emulators_writes_what_the_cell_measured(profile, tmp_path):
    cell, out, rows = emulated_run(profile, tmp_path, count=6, seed=8, period=0.001)
    samples = load_samples(out, profile)
    assert len(samples) + samples.bad_reads == len(rows) == 6
    good = [r for r in rows if r.distance_mm is not None]
    assert np.array_equal(samples.counts, [r.counts for r in good])
    # Each reading agrees with the hidden truth at its counts within the unseen joint deflection.
    x, layout = cell.truth.parameters(profile)
    actuators = actuators_from_counts(samples.counts, profile.zero, profile.gain)
    predicted = SystemModel(profile.dh, profile.coupling, layout).distances(x, actuators, samples.planes)
    assert np.max(np.abs(predicted - samples.distances)) < 1e-4


def test_sample_cli_bad_input_is_one_line_exit_2(tmp_path, capsys):
    code = main(["sample", "--profile", PROFILE, "--count", "3", "--out", str(tmp_path / "x.txt"), "--rt",
                 "127.0.0.1:9", "--planes", "2"])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "planes" in err[0]
    code = main(["sample", "--profile", PROFILE, "--count", "3", "--out", str(tmp_path / "x.txt"), "--laser", "/dev/x"])
    assert code == 2 and "--rt" in capsys.readouterr().err


def test_sample_cli_lost_robot_is_one_line_exit_1(tmp_path, capsys):
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as silent:
        silent.bind(("127.0.0.1", 0))
        code = main(["sample", "--profile", PROFILE, "--count", "3", "--out", str(tmp_path / "x.txt"), "--rt",
                     f"127.0.0.1:{silent.getsockname()[1]}", "--local-port", "0", "--laser", "loop://"])
    assert code == 1  # a device failed, not the input
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no answer" in err[0]


@pytest.mark.slow
def test_60_poses_through_the_emulators_recover_joints_2_to_5(profile, tmp_path):
    cell, out, rows = emulated_run(profile, tmp_path, count=60, seed=12, period=0.002)
    assert len(rows) == 60
    assert_offsets_recovered(profile, out, cell.truth)


@contextlib.contextmanager
def cli_emulator():
    """``planecal emulate rt laser`` in a process of its own: yields (HOST:PORT of the RT system, the laser's pty)."""
    emulator = subprocess.Popen([sys.executable, "-m", "planecal_core.cli", "emulate", "rt", "laser", "--profile",
                                 PROFILE, "--rt-port", "0", "--seed", "3"], stdout=subprocess.PIPE, text=True)
    try:
        rt = emulator.stdout.readline().split("udp://")[1].strip()
        yield rt, emulator.stdout.readline().split("laser: ")[1].strip()
    finally:
        emulator.terminate()
        emulator.wait(5)


@pytest.mark.slow
def test_cli_sample_against_cli_emulate_at_100_hz(tmp_path):
    with cli_emulator() as (rt, pty):
        out = tmp_path / "cli.txt"
        done = subprocess.run([sys.executable, "-m", "planecal_core.cli", "sample", "--profile", PROFILE,
                               "--count", "2", "--rt", rt, "--local-port", "0", "--laser", pty, "--out", str(out)],
                              capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, done.stderr
        assert "enabling switch" in done.stderr and "poses rejected by the collision check" in done.stderr
        samples = load_samples(out)
        assert len(samples) + samples.bad_reads == 2


@pytest.mark.slow
def test_cli_sample_interrupted_then_resumed_against_one_cli_emulate(tmp_path):
    import signal

    with cli_emulator() as (rt, pty):
        out = tmp_path / "cli.txt"
        cmd = [sys.executable, "-m", "planecal_core.cli", "sample", "--profile", PROFILE, "--count", "4", "--seed",
               "2", "--rt", rt, "--local-port", "0", "--laser", pty, "--out", str(out)]
        first = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        rows = 0
        while rows < 1:
            try:
                first.wait(0.05)
                break  # ended on its own: the assertions below say how
            except subprocess.TimeoutExpired:
                rows = out.read_text().count("\n") - 2 if out.exists() else 0  # header and comment
        first.send_signal(signal.SIGINT)  # Ctrl-C
        err = first.communicate(timeout=30)[1]
        assert first.returncode == 130, err
        assert "interrupted: motion stopped" in err
        kept = load_samples(out)
        assert 1 <= len(kept) + kept.bad_reads < 4
        # The same emulator, a new session: the robot is where the first run left it, no bit-jump.
        done = subprocess.run(cmd + ["--resume"], capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, done.stderr
        final = load_samples(out)
        assert len(final) + final.bad_reads == 4
        assert np.array_equal(final.counts[: len(kept)], kept.counts)
