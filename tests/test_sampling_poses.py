"""Sampling on given poses: the pose file, plans of poses, and plan -> simulate/sample -> calibrate."""

import signal

import numpy as np
import pytest

from planecal_core import load_poses, load_samples, save_poses
from planecal_core.cli import main
from planecal_core.encoder import counts_from_joints
from planecal_core.errors import InputError, PlanningError
from planecal_core.hal.rt_protocol import MAX_STEP
from planecal_core.ik import joints_for_beam
from planecal_core.sampling import RobotPosition, calibration_joints, plan_path, predicted_distance_mm
from planecal_core.sampling.planner import predicted_distances_mm
from planecal_core.sensor import beam_from_phi
from planecal_core.truth import load_truth
from tests.support.paths import MC70, MC70_3PLANES
from tests.support.recovery import assert_offsets_recovered

PROFILE = str(MC70)

ZERO = np.zeros(6, dtype=np.int64)


def counts_of(profile, q):
    return np.rint(counts_from_joints(q, profile.zero, profile.gain, profile.coupling)).astype(np.int64)


def start_counts(profile):
    return counts_of(profile, calibration_joints(profile))


@pytest.fixture(scope="module")
def free_poses(mc70):
    """Ten reachable, collision-free poses of plate 1, in the reverse of the order they were found."""
    found = plan_path(mc70, RobotPosition(start_counts(mc70), ZERO), "samples", count=10, seed=11)
    return np.array([t.counts for t in found.targets][::-1]), np.zeros(10, dtype=int)


def touching_plate(profile):
    """Counts with the sensor head 5 mm from the plate's centre: a collision."""
    plate = profile.planes[0]
    q = joints_for_beam(profile.dh, profile.sensor_origin, beam_from_phi(profile.sensor_phi),
                        plate.centre + 0.005 * plate.normal, -plate.normal, calibration_joints(profile))
    return counts_of(profile, q)


def assert_steps_within_limit(plan):
    previous = plan.start_delta
    for segment in plan.segments:
        rows = np.vstack([previous, segment])
        assert np.max(np.abs(np.diff(rows, axis=0))) <= MAX_STEP
        previous = segment[-1]


# --- the pose file ------------------------------------------------------------


@pytest.mark.parametrize("name", ["poses.txt", "poses.csv"])
def test_pose_file_round_trip_names_each_line(tmp_path, mc70, free_poses, name):
    counts, planes = free_poses
    path = tmp_path / name
    save_poses(path, counts, planes, comments=["planned"])
    poses = load_poses(path, mc70)
    np.testing.assert_array_equal(poses.counts, counts)
    assert poses.counts.dtype == np.int64 and poses.planes.tolist() == planes.tolist()
    assert poses.lines.tolist() == list(range(3, 13))  # header, comment, then one pose a line
    assert poses.where(0) == f"{path}:3" and not poses.warnings


def test_a_sample_file_gives_its_poses_without_bad_reads_and_typos(tmp_path, mc70, free_poses):
    counts, _ = free_poses
    rows = [counts[0], counts[1], counts[2] + [40_000_000, 0, 0, 0, 0, 0], counts[3]]
    body = "".join("\t".join(map(str, c)) + f"\t{dm}\t1\n" for c, dm in zip(rows, ["80.1", "0", "75", "79,5"]))
    path = tmp_path / "samples.txt"
    path.write_text("q1\tq2\tq3\tq4\tq5\tq6\tDm\tplane\n# a run\n" + body)
    poses = load_poses(path, mc70)
    np.testing.assert_array_equal(poses.counts, [counts[0], counts[3]])
    assert poses.lines.tolist() == [3, 6]
    assert len(poses.warnings) == 1 and f"{path}:5: q1 = " in poses.warnings[0]


@pytest.mark.parametrize("body, message", [
    ("q1 q2 q3 q4 q5 q6\n", ":1: expected the header 'q1 q2 q3 q4 q5 q6 plane' (a pose file) or"),
    ("q1 q2 q3 q4 q5 q6 plane\n1 2 3 4 5 6\n", ":2: expected 7 fields (q1 .. q6 plane), got 6"),
    ("q1 q2 q3 q4 q5 q6 plane\n1 2 3.5 4 5 6 1\n", ":2: column 3 (q3): expected an integer encoder count, got '3.5'"),
    ("# planned\nq1 q2 q3 q4 q5 q6 plane\n{pose} 2\n", ":3: column 7 (plane): expected a plane number 1 to 1, got '2'"),
    ("q1 q2 q3 q4 q5 q6 plane\n{pose} 1\n84163000 8379234 8436265 8353210 8344995 8338298 1\n",
     ":3: q1 = 84163000 counts is"),
    ("q1 q2 q3 q4 q5 q6 plane\n# nothing planned\n", ": no poses in the file"),
    ("", ": no header line 'q1 q2 q3 q4 q5 q6 plane' found"),
])
def test_bad_pose_files_are_one_error_naming_file_and_line(tmp_path, mc70, free_poses, body, message):
    path = tmp_path / "bad.txt"
    path.write_text(body.format(pose=" ".join(map(str, free_poses[0][0]))))
    with pytest.raises(InputError) as info:
        load_poses(path, mc70)
    assert str(info.value).startswith(f"{path}{message}") and "\n" not in str(info.value)


# --- plans of poses ---------------------------------------------------------------


def test_plan_of_poses_has_exactly_those_targets_within_the_step_limit(mc70, free_poses):
    counts, planes = free_poses
    ref = start_counts(mc70)
    plan = plan_path(mc70, RobotPosition(ref, ZERO), "poses", poses=(counts, planes))
    assert plan.reads_laser and len(plan) == 10 and plan.rejected == plan.unreachable == 0 and not plan.skipped
    np.testing.assert_array_equal([t.counts for t in plan.targets], counts)
    assert_steps_within_limit(plan)
    dwell = mc70.sampling.dwell_cycles
    for target, segment in zip(plan.targets, plan.segments):
        np.testing.assert_array_equal(target.delta, target.counts - ref)
        assert np.all(segment[-dwell:] == target.delta) and len(segment) > dwell
        assert target.distance_mm == pytest.approx(predicted_distance_mm(mc70, target.counts))
    assert plan.duration_s == pytest.approx(plan.via_points * plan.period + 10 * plan.read_s)


def test_colliding_and_out_of_limit_poses_are_skipped_counted_and_named(mc70, free_poses):
    counts, _ = free_poses
    beyond = counts[5].copy()
    beyond[0] = np.rint(counts_from_joints(np.r_[mc70.joint_limits[0, 1] + 0.01, np.zeros(5)], mc70.zero,
                                           mc70.gain, mc70.coupling))[0]
    given = np.vstack([counts[:2], touching_plate(mc70), counts[2:5], beyond, counts[5:]])
    plan = plan_path(
        mc70, RobotPosition(start_counts(mc70), ZERO), "poses", poses=(given, np.zeros(len(given), dtype=int))
    )
    assert plan.rejected == 1 and plan.unreachable == 1
    assert [s.index for s in plan.skipped] == [2, 6]
    assert "collides" in plan.skipped[0].reason and "vs plate 1" in plan.collision_messages[0]
    assert "beyond joint 1's limits" in plan.skipped[1].reason
    np.testing.assert_array_equal([t.counts for t in plan.targets], counts)
    assert_steps_within_limit(plan)


def test_a_resumed_plan_of_poses_continues_after_the_poses_taken(mc70, free_poses):
    counts, planes = free_poses
    given = np.vstack([counts[:2], touching_plate(mc70), counts[2:]])
    given_planes = np.zeros(len(given), dtype=int)
    full = plan_path(mc70, RobotPosition(start_counts(mc70), ZERO), "poses", poses=(given, given_planes))
    resumed = plan_path(mc70, RobotPosition(start_counts(mc70), ZERO), "poses", poses=(given, given_planes), skip=3)
    np.testing.assert_array_equal([t.counts for t in resumed.targets], [t.counts for t in full.targets[3:]])
    assert resumed.rejected == 0 and not resumed.skipped  # the collision was before the poses taken
    assert_steps_within_limit(resumed)
    assert not plan_path(
        mc70, RobotPosition(start_counts(mc70), ZERO), "poses", poses=(given, given_planes), skip=10
    ).targets


def test_poses_are_filtered_by_plane(mc70_3planes):
    found = plan_path(mc70_3planes, RobotPosition(start_counts(mc70_3planes), ZERO), "samples", count=2, seed=4)
    counts = np.array([t.counts for t in found.targets])
    planes = np.array([t.plane for t in found.targets])
    plan = plan_path(
        mc70_3planes, RobotPosition(start_counts(mc70_3planes), ZERO), "poses", planes=[1, 2], poses=(counts, planes)
    )
    np.testing.assert_array_equal([t.counts for t in plan.targets], counts[planes > 0])
    assert [t.plane for t in plan.targets] == [1, 1, 2, 2]
    assert_steps_within_limit(plan)
    batch = predicted_distances_mm(mc70_3planes, counts, planes)
    np.testing.assert_allclose(batch, [predicted_distance_mm(mc70_3planes, c, k) for c, k in zip(counts, planes)])


def test_bad_plans_of_poses_are_clear_errors(mc70, free_poses):
    counts, planes = free_poses
    ref = start_counts(mc70)
    with pytest.raises(InputError, match="needs the poses"):
        plan_path(mc70, RobotPosition(ref, ZERO), "poses")
    with pytest.raises(InputError, match="none of the 10 poses is on plane 2"):
        plan_path(mc70, RobotPosition(ref, ZERO), "poses", planes=[1], poses=(counts, planes))
    with pytest.raises(PlanningError, match=r"none of the 1 poses left can be visited \(1 collide"):
        plan_path(mc70, RobotPosition(ref, ZERO), "poses", poses=(touching_plate(mc70)[None, :], [0]))


# --- end to end: plan, then sample the planned poses ----------------------------------


def assert_counts_are_the_poses(samples_path, poses, profile):
    """Each sample taken at its pose.

    The simulated servo (first order, 3-message constant) has settled long
    before the read ends (the dwell, then 100 readings); what is left is the
    arm's unseen position within its count, which the encoder rounds to the
    commanded count, or one off at a count's very edge.
    """
    samples = load_samples(samples_path, profile)
    assert len(samples) == len(poses) and samples.bad_reads == 0
    assert np.max(np.abs(samples.counts - poses.counts)) <= 1
    assert samples.planes.tolist() == poses.planes.tolist()
    return samples


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    """``planecal simulate`` a pool of 150 random poses, ``planecal plan`` 60 of them."""
    root = tmp_path_factory.mktemp("planned")
    pool, poses = root / "pool.txt", root / "poses.txt"
    assert main(["simulate", "--profile", PROFILE, "--count", "150", "--seed", "5", "--out", str(pool),
                 "--truth", str(root / "pool_truth.json")]) == 0
    assert main(["plan", str(pool), "--profile", PROFILE, "--count", "60", "--out", str(poses), "--json"]) == 0
    return poses


def test_simulate_on_planned_poses_then_calibrate_recovers_joints_2_to_5(mc70, planned, tmp_path, capsys):
    out, truth_path = tmp_path / "on_plan.txt", tmp_path / "truth.json"
    capsys.readouterr()
    assert main(["simulate", "--profile", PROFILE, "--poses", str(planned), "--seed", "5", "--out", str(out),
                 "--truth", str(truth_path)]) == 0
    assert "60 samples and 0 bad reads" in capsys.readouterr().err
    assert_counts_are_the_poses(out, load_poses(planned, mc70), mc70)
    assert_offsets_recovered(mc70, out, load_truth(truth_path))


@pytest.fixture
def sigterm_restored():
    handler = signal.getsignal(signal.SIGTERM)
    yield
    signal.signal(signal.SIGTERM, handler)


def test_sample_on_the_simulated_cell_visits_the_poses_and_resumes(mc70, planned, tmp_path, capsys, sigterm_restored):
    every = load_poses(planned, mc70)
    # The three planned poses nearest the calibration position, in planned order: a short run.
    near = np.sort(np.argsort(np.max(np.abs(every.counts - start_counts(mc70)), axis=1))[:3])
    few = tmp_path / "few.txt"
    save_poses(few, every.counts[near], every.planes[near])
    poses = load_poses(few, mc70)
    out = tmp_path / "run.txt"
    # The pool's cell (seed 5): planned poses hit the plates of the cell they were planned on.
    argv = ["sample", "--profile", PROFILE, "--poses", str(few), "--sim", "5", "--cycle-ms", "1", "--out", str(out)]
    assert main(argv) == 0
    err = capsys.readouterr().err
    assert "enabling switch" in err and "3 samples and 0 bad reads" in err and "0 poses skipped" in err
    assert_counts_are_the_poses(out, poses, mc70)
    # A run that died after its first sample: --resume takes the other two.
    lines = out.read_text().splitlines(keepends=True)
    out.write_text("".join(lines[:3]))
    assert main(argv + ["--resume"]) == 0
    assert "2 samples and 0 bad reads" in capsys.readouterr().err
    assert_counts_are_the_poses(out, poses, mc70)
    assert main(argv + ["--resume"]) == 0
    assert "nothing to do" in capsys.readouterr().err


def one_line_exit_2(argv, capsys):
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own errors
        code = exc.code
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    return err[0]


def test_bad_pose_input_is_one_line_and_exit_2(tmp_path, capsys):
    out = str(tmp_path / "out.txt")
    simulate = ["simulate", "--profile", PROFILE, "--out", out, "--truth", str(tmp_path / "t.json")]
    sample = ["sample", "--profile", PROFILE, "--out", out, "--sim", "1"]
    missing = str(tmp_path / "missing.txt")
    assert "missing.txt: cannot read pose file" in one_line_exit_2(simulate + ["--poses", missing], capsys)
    assert "missing.txt: cannot read pose file" in one_line_exit_2(sample + ["--poses", missing], capsys)
    header = tmp_path / "header.txt"
    header.write_text("a b c\n")
    assert "header.txt:1: expected the header" in one_line_exit_2(sample + ["--poses", str(header)], capsys)
    plane = tmp_path / "plane.txt"
    plane.write_text("q1 q2 q3 q4 q5 q6 plane\n8388608 8388608 8388608 8388608 8388608 8388608 3\n")
    assert "plane.txt:2: column 7 (plane)" in one_line_exit_2(simulate + ["--poses", str(plane)], capsys)
    good = tmp_path / "good.txt"
    save_poses(good, [[8388608] * 6], [0])
    assert "not allowed with argument --count" in one_line_exit_2(
        sample + ["--count", "3", "--poses", str(good)], capsys)
    assert "one of the arguments --count --poses is required" in one_line_exit_2(simulate, capsys)
    assert "do not apply to --poses" in one_line_exit_2(simulate + ["--poses", str(good), "--perpendicular"], capsys)
    three = ["--profile", str(MC70_3PLANES), "--poses", str(good), "--planes", "2,3"]
    assert one_line_exit_2(sample + three, capsys).endswith("good.txt: no pose on plane 2,3")
    assert not (tmp_path / "out.txt").exists()


def test_simulate_names_the_pose_it_skips_by_its_line(mc70, free_poses, tmp_path, capsys):
    counts, _ = free_poses
    path = tmp_path / "poses.txt"
    save_poses(path, np.vstack([counts[:1], touching_plate(mc70), counts[1:2]]), [0, 0, 0], comments=["by hand"])
    out = tmp_path / "out.txt"
    assert main(["simulate", "--profile", PROFILE, "--poses", str(path), "--out", str(out), "--truth",
                 str(tmp_path / "t.json")]) == 0
    err = capsys.readouterr().err
    assert f"{path}:4: pose skipped: the path collides (sensor head vs plate 1" in err
    assert "; 1 poses skipped (1 rejected by the collision check, 0 beyond the joint limits)" in err
    samples = load_samples(out, mc70)
    assert len(samples) + samples.bad_reads == 2
