"""`planecal compensate`: nominal targets turned into counts that put the calibrated robot's flange where meant.

The targets are poses of a seeded synthetic data set. Two calibrated
profiles: today's offsets-only calibration (the zero offsets carry all of
the correction), and one whose DH table differs a little from the nominal
(the inverse kinematics must do the rest).
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from planecal_core import calibrate, counts_from_joints, flange2base, joints_from_counts, load_poses, save_profile
from planecal_core.cli import main
from planecal_core.kinematics import ALPHA, A, D, flange2base_transforms
from planecal_core.samples import PoseSet, save_poses
from planecal_core.transforms import rot_z
from planecal_core.workflows import CompensateRequest
from planecal_core.workflows.compensate import compensate, pose_errors, solve_flange_poses
from tests.support.synthetic import make_samples, make_truth


@pytest.fixture(scope="module")
def profiles(mc70):
    rng = np.random.default_rng(99)
    samples = make_samples(mc70, make_truth(mc70, rng), rng, 60)
    offsets_only = calibrate(mc70, samples).calibrated_profile
    dh = offsets_only.dh.copy()
    dh[1, A] += 0.5e-3      # upper arm 0.5 mm longer
    dh[2, ALPHA] += 0.2e-3  # elbow twist 0.2 mrad off
    geometric = replace(offsets_only, robot=replace(offsets_only.robot, dh=dh))
    return {"nominal": mc70, "offsets": offsets_only, "geometric": geometric, "targets": samples.counts}


def poses_of(counts, lines=None):
    counts = np.asarray(counts, dtype=np.int64)
    lines = np.arange(2, len(counts) + 2) if lines is None else lines
    return PoseSet(counts, np.zeros(len(counts), dtype=int), lines, [], Path("targets.txt"))


def run(profiles, which, counts=None):
    counts = profiles["targets"] if counts is None else counts
    request = CompensateRequest(Path("targets.txt"), profiles[which], profiles["nominal"])
    return compensate(request, poses_of(counts))


def meant(nominal, counts):
    """The nominal model's flange poses of target counts, one at a time (n, 4, 4)."""
    return np.array([flange2base(nominal.dh, joints_from_counts(c, nominal.zero, nominal.gain, nominal.coupling))
                     for c in np.asarray(counts, dtype=float)])


def reached(profile, counts):
    """The profile's flange poses at counts, one at a time (n, 4, 4)."""
    return np.array([flange2base(profile.dh, joints_from_counts(c, profile.zero, profile.gain, profile.coupling))
                     for c in np.asarray(counts, dtype=float)])


def test_pose_errors_are_the_translation_and_rotation_vector_to_the_target():
    pose = np.eye(4)[None]
    target = np.eye(4)[None].copy()
    target[0, :3, :3] = rot_z(1e-3)
    target[0, :3, 3] = [1e-3, -2e-3, 0.5e-3]
    np.testing.assert_allclose(pose_errors(target, pose), [[1e-3, -2e-3, 0.5e-3, 0.0, 0.0, 1e-3]], atol=1e-15)


def test_the_inverse_kinematics_reaches_poses_from_nearby_seeds(mc70):
    rng = np.random.default_rng(3)
    qs = rng.uniform(-1.0, 1.0, (40, 6))
    qs[:, 4] = rng.uniform(0.3, 1.2, 40) * rng.choice([-1, 1], 40)  # away from the wrist singularity
    targets = flange2base_transforms(mc70.dh, qs)
    solution = solve_flange_poses(mc70.dh, targets, qs + rng.normal(0, 0.05, qs.shape))
    assert solution.converged.all()
    np.testing.assert_allclose(flange2base_transforms(mc70.dh, solution.qs), targets, atol=2e-9)


def test_an_offsets_only_calibration_is_carried_by_the_zero_offsets(profiles):
    c = run(profiles, "offsets")
    assert c.converged.all() and c.within_limits.all()
    position, orientation = c.zero_offsets_share()
    assert position > 1 - 1e-9 and orientation > 1 - 1e-9
    # There was something to correct, and the zero offsets left nothing of it.
    assert c.summary(c.uncompensated).position_rms > 0.1
    assert c.summary(c.zero_only).position_max < 1e-9
    np.testing.assert_allclose(c.beyond_zero_offsets, 0.0, atol=1e-6)
    np.testing.assert_allclose(c.exact_counts, profiles["targets"] + c.zero_offset_shift, atol=1e-6)


def test_a_geometric_error_needs_the_inverse_kinematics(profiles):
    c = run(profiles, "geometric")
    assert c.converged.all() and c.within_limits.all()
    # Checked on the matrices, independently of the pose error the solver minimises.
    wanted = meant(profiles["nominal"], profiles["targets"])
    got = reached(profiles["geometric"], c.exact_counts)
    assert np.max(np.abs(got[:, :3, 3] - wanted[:, :3, 3])) * 1e3 < 1e-6
    assert np.max(np.abs(got[:, :3, :3] - wanted[:, :3, :3])) < 1e-9
    zero_only = c.summary(c.zero_only)
    assert zero_only.position_max > 0.3 and zero_only.orientation_max > 0.15
    position, orientation = c.zero_offsets_share()
    assert 0.0 < position < 0.95 and 0.0 < orientation < 0.99
    assert np.max(c.beyond_zero_offsets) > 10  # counts: real work beyond the zero shift
    # Whole counts leave the rounding: well below what the zero offsets alone leave.
    assert c.summary(c.written).position_max < 0.1 * zero_only.position_max
    np.testing.assert_array_equal(c.counts, np.rint(c.exact_counts))


def write_files(tmp_path, profiles, which="geometric", counts=None):
    targets = tmp_path / "targets.txt"
    counts = profiles["targets"] if counts is None else counts
    save_poses(targets, counts, np.zeros(len(counts), dtype=int))
    calibrated = tmp_path / "calibrated.toml"
    save_profile(profiles[which], calibrated)
    return targets, calibrated


def cli(targets, calibrated, out, *extra):
    return main(["compensate", str(targets), "--profile", str(calibrated), "--nominal", "nachi_mc70",
                 "--out", str(out), *extra])


def no_constants(name):
    raise AssertionError(f"JSON holds {name}")


def test_the_corrected_file_is_a_pose_file_with_each_rows_error(tmp_path, profiles, capsys):
    targets, calibrated = write_files(tmp_path, profiles)
    out = tmp_path / "corrected.txt"
    assert cli(targets, calibrated, out, "--json") == 0
    data = json.loads(capsys.readouterr().out, parse_constant=no_constants)
    back = load_poses(out, profiles["geometric"])
    expected = run(profiles, "geometric")
    np.testing.assert_array_equal(back.counts, expected.counts)
    np.testing.assert_array_equal(back.planes, 0)
    comments = [line for line in out.read_text().splitlines() if line.startswith("# line ")]
    assert len(comments) == len(back)
    first = data["per_row"][0]
    assert comments[0] == (f"# line {first['line']}: {first['written']['position_mm']:.6f} mm "
                           f"{first['written']['orientation_mrad']:.6f} mrad; zero offsets alone "
                           f"{first['zero_only']['position_mm']:.6f} mm {first['zero_only']['orientation_mrad']:.6f}"
                           " mrad; ok")
    # Each comment sits right before its row.
    lines = out.read_text().splitlines()
    i = lines.index(comments[1])
    assert lines[i + 1].split("\t")[:6] == [str(v) for v in back.counts[1]]


def test_json_of_the_command(tmp_path, profiles, capsys):
    targets, calibrated = write_files(tmp_path, profiles)
    out = tmp_path / "corrected.csv"
    assert cli(targets, calibrated, out, "--json") == 0
    data = json.loads(capsys.readouterr().out, parse_constant=no_constants)
    n = len(profiles["targets"])
    assert data["rows"] == n == data["converged_rows"] and len(data["per_row"]) == n
    assert data["written"] is True and data["out"] == str(out)
    assert data["not_converged_lines"] == [] and data["outside_limits_lines"] == []
    assert data["compensated_exact"]["position_max_mm"] < 1e-6
    assert 0 < data["zero_offsets_share"]["position"] < 1
    for key in ("uncompensated", "zero_offsets_only", "compensated"):
        assert set(data[key]) == {"position_rms_mm", "position_max_mm", "orientation_rms_mrad",
                                  "orientation_max_mrad"}
    assert len(data["zero_offset_shift_counts"]) == 6 and len(data["beyond_zero_offsets_max_counts"]) == 6
    assert data["per_row"][0]["line"] == 2  # the first data line of the target file, after its header
    assert out.read_text().startswith("q1,q2,q3,q4,q5,q6,plane\n")
    np.testing.assert_array_equal(load_poses(out, profiles["geometric"]).counts, run(profiles, "geometric").counts)


def test_the_text_report_says_what_the_zero_offsets_carry(tmp_path, profiles, capsys):
    targets, calibrated = write_files(tmp_path, profiles, "offsets")
    assert cli(targets, calibrated, tmp_path / "corrected.txt") == 0
    out = capsys.readouterr().out
    assert "the zero offsets carry 100.0% of the position error, 100.0% of the orientation error" in out
    assert "corrected targets written to" in out


def test_an_existing_file_is_not_overwritten_without_overwrite(tmp_path, profiles, capsys):
    targets, calibrated = write_files(tmp_path, profiles)
    out = tmp_path / "corrected.txt"
    out.write_text("keep me\n")
    assert cli(targets, calibrated, out) == 2
    assert capsys.readouterr().err.strip() == f"planecal compensate: {out}: file exists (use --overwrite to replace it)"
    assert out.read_text() == "keep me\n"
    assert cli(targets, calibrated, out, "--overwrite") == 0
    assert load_poses(out, profiles["geometric"]).counts.shape == profiles["targets"].shape


def stretched_target(nominal):
    """Counts of the arm stretched out: the wrist centre as far from the shoulder as it goes."""
    dh = nominal.dh
    q = np.array([0.3, 0.0, np.pi / 2 - np.arctan2(dh[2, A], dh[3, D]), 0.0, 0.5, 0.0])
    return np.rint(counts_from_joints(q, nominal.zero, nominal.gain, nominal.coupling)).astype(np.int64)


def test_an_unreachable_target_is_flagged_and_not_written_without_force(tmp_path, profiles, capsys):
    # The calibrated upper arm 50 mm shorter: the stretched target is out of its reach.
    dh = profiles["offsets"].dh.copy()
    dh[1, A] -= 0.05
    short = replace(profiles["offsets"], robot=replace(profiles["offsets"].robot, dh=dh))
    counts = np.vstack([profiles["targets"][:3], stretched_target(profiles["nominal"])])
    c = compensate(CompensateRequest(Path("t.txt"), short, profiles["nominal"]), poses_of(counts))
    np.testing.assert_array_equal(c.converged, [True, True, True, False])
    assert c.summary(c.exact[3:]).position_max > 1.0
    # The row not converged keeps the zero-offset counts, said so in its status.
    np.testing.assert_array_equal(c.counts[3], np.rint(counts[3] + c.zero_offset_shift))
    assert c.status(3) == "not converged: zero offsets only"

    profiles_short = dict(profiles, short=short)
    targets, calibrated = write_files(tmp_path, profiles_short, "short", counts)
    out = tmp_path / "corrected.txt"
    assert cli(targets, calibrated, out, "--json") == 1
    captured = capsys.readouterr()
    data = json.loads(captured.out, parse_constant=no_constants)
    assert data["not_converged_lines"] == [5] and data["written"] is False
    assert captured.err.strip() == (f"planecal compensate: 1 target(s) not compensated or outside the joint limits; "
                                    f"{out} not written (--force writes it)")
    assert not out.exists()
    assert cli(targets, calibrated, out, "--force") == 1
    assert "not converged: zero offsets only" in out.read_text().splitlines()[-2]
    assert len(load_poses(out, short)) == 4


def test_a_target_outside_the_joint_limits_is_flagged(tmp_path, profiles, capsys):
    # Joint 1 of the calibrated robot allowed only up to 1 degree below the first target's.
    nominal = profiles["nominal"]
    q1 = joints_from_counts(profiles["targets"][:1].astype(float), nominal.zero, nominal.gain, nominal.coupling)[0, 0]
    limits = profiles["offsets"].joint_limits.copy()
    limits[0, 1] = q1 - np.radians(1.0)
    limited = replace(profiles["offsets"], robot=replace(profiles["offsets"].robot, joint_limits=limits))
    c = compensate(CompensateRequest(Path("t.txt"), limited, nominal), poses_of(profiles["targets"][:4]))
    assert c.converged.all() and not c.within_limits[0]
    assert c.status(0) == "outside joint limits"
    targets, calibrated = write_files(tmp_path, dict(profiles, limited=limited), "limited", profiles["targets"][:4])
    assert cli(targets, calibrated, tmp_path / "corrected.txt", "--json") == 1
    data = json.loads(capsys.readouterr().out)
    assert data["outside_limits_lines"] == [2] and data["per_row"][0]["within_limits"] is False


def test_bad_input_exits_2_with_one_line(tmp_path, profiles, capsys):
    _, calibrated = write_files(tmp_path, profiles)
    missing = tmp_path / "missing.txt"
    assert cli(missing, calibrated, tmp_path / "out.txt") == 2
    assert capsys.readouterr().err.strip() == (f"planecal compensate: {missing}: cannot read pose file: "
                                               "No such file or directory")
    with pytest.raises(SystemExit) as stop:
        main(["compensate", str(missing), "--profile", str(calibrated), "--out", "x.txt"])
    assert stop.value.code == 2
    assert "the following arguments are required: --nominal" in capsys.readouterr().err


def test_a_failed_write_leaves_the_old_corrected_file_whole(tmp_path, profiles, capsys, monkeypatch):
    from planecal_core import files

    def failing_fsync(fd):
        raise OSError(28, "No space left on device")

    targets, calibrated = write_files(tmp_path, profiles)
    out = tmp_path / "corrected.txt"
    out.write_text("keep me\n")
    monkeypatch.setattr(files.os, "fsync", failing_fsync)
    assert cli(targets, calibrated, out, "--overwrite") == 2
    assert capsys.readouterr().err.strip().splitlines()[-1] == (
        f"planecal compensate: {out}: cannot write corrected pose file: No space left on device")
    assert out.read_text() == "keep me\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["calibrated.toml", "corrected.txt", "targets.txt"]
