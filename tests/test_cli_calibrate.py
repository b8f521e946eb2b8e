"""`planecal calibrate` as a user runs it: a subprocess, its stdout, stderr and status."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from planecal_core import load_profile

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "mc70_samples.txt"
PROFILE = ROOT / "profiles" / "nachi_mc70.toml"


def planecal(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "planecal_core.cli", *map(str, args)],
                          capture_output=True, text=True, cwd=cwd, timeout=60)


def test_json_output_recovers_the_example_truth(tmp_path):
    out = tmp_path / "calibrated.toml"
    run = planecal("calibrate", EXAMPLE, "--profile", PROFILE, "--json", "--save-profile", out)
    assert run.returncode == 0, run.stderr
    data = json.loads(run.stdout)
    for key in ("samples_used", "bad_reads", "outliers", "iterations", "converged", "rms_residual_mm",
                "max_abs_residual_mm", "initial", "encoder_zero_counts", "encoder_zero_std_counts", "planes",
                "sensor", "condition_number", "unidentifiable", "history"):
        assert key in data, key
    assert data["samples_used"] == 120 and data["converged"]
    assert set(data["planes"][0]) >= {"n_tilde", "normal", "point"}
    assert set(data["sensor"]) == {"origin", "phi"}
    truth = json.loads((ROOT / "examples" / "mc70_truth.json").read_text())["encoder_zero_counts"]
    for j in (1, 2, 3, 4):
        assert abs(data["encoder_zero_counts"][j] - truth[j]) < 3 * data["encoder_zero_std_counts"][j]
    saved = load_profile(out)
    np.testing.assert_allclose(saved.zero, data["encoder_zero_counts"])


def test_tables_by_default(tmp_path):
    run = planecal("calibrate", EXAMPLE, "--profile", PROFILE, "--no-outliers", "--max-iterations", "20")
    assert run.returncode == 0, run.stderr
    assert "zero-reference counts to enter into the controller" in run.stdout
    assert "joint2" in run.stdout and "800000" in run.stdout


def test_unidentifiable_joints_are_named(tmp_path):
    run = planecal("calibrate", EXAMPLE, "--profile", PROFILE, "--joints", "1,2,3,4,5,6", "--json")
    assert run.returncode == 0, run.stderr
    assert sorted(json.loads(run.stdout)["unidentifiable"]) == ["joint1", "joint6"]


def example_with_outlier(tmp_path):
    """The example data set with data row 7 read 0.5 mm long."""
    lines = EXAMPLE.read_text().splitlines()
    data_lines = [i for i, line in enumerate(lines) if line[:1].isdigit()]
    fields = lines[data_lines[6]].split("\t")
    fields[6] = f"{float(fields[6]) + 0.5:.5f}"
    lines[data_lines[6]] = "\t".join(fields)
    path = tmp_path / "with_outlier.txt"
    path.write_text("\n".join(lines) + "\n")
    return path


def test_outlier_rows_count_data_rows_not_lines(tmp_path):
    run = planecal("calibrate", example_with_outlier(tmp_path), "--profile", PROFILE, "--json")
    assert json.loads(run.stdout)["outliers"] == [7]


@pytest.mark.parametrize(
    "args,message",
    [
        (["calibrate", "missing.txt", "--profile", PROFILE], "missing.txt: cannot read sample file"),
        (["calibrate", EXAMPLE, "--profile", "nope.toml"], "nope.toml: cannot read profile"),
        (["calibrate", EXAMPLE, "--profile", PROFILE, "--max-iterations", "0"], "expected a positive integer"),
        (["calibrate", EXAMPLE, "--profile", PROFILE, "--joints", "2,9"], "expected distinct joint numbers"),
        (["calibrate", EXAMPLE, "--profile", PROFILE, "--outlier-sigma", "2", "--no-outliers"], "not allowed with"),
    ],
)
def test_bad_input_is_one_line_and_status_2(args, message):
    run = planecal(*args)
    assert run.returncode == 2
    assert message in run.stderr
    assert len(run.stderr.strip().splitlines()) == 1 and "Traceback" not in run.stderr


def test_malformed_sample_file(tmp_path):
    path = tmp_path / "bad.txt"
    path.write_text("q1 q2 q3 q4 q5 q6 Dm\n1 2 3 4 5 6 80,1\n1 2 3 four 5 6 80\n")
    run = planecal("calibrate", path, "--profile", PROFILE)
    assert run.returncode == 2
    assert f"{path}:3: column 4 (q4)" in run.stderr


def test_a_fit_that_cannot_be_made_is_one_line_and_status_1(tmp_path):
    lines = EXAMPLE.read_text().splitlines()
    data_lines = [i for i, line in enumerate(lines) if line[:1].isdigit()]
    path = tmp_path / "ten.txt"
    path.write_text("\n".join(lines[: data_lines[9] + 1]) + "\n")
    run = planecal("calibrate", path, "--profile", PROFILE)
    assert run.returncode == 1
    assert run.stderr.strip() == "planecal calibrate: 10 samples cannot determine 12 parameters; take more samples"
    assert run.stdout == ""


def test_solver_options_come_from_the_profile_and_the_flags_override_them(tmp_path):
    samples = example_with_outlier(tmp_path)
    text = PROFILE.read_text()
    assert text.count("joints = [2, 3, 4, 5]\n") == 1
    profile = tmp_path / "settings.toml"
    profile.write_text(text.replace("joints = [2, 3, 4, 5]\n",
                                    "joints = [2, 3, 4, 5]\nmax_iterations = 1\neliminate_outliers = false\n"))

    def calibrate_json(profile, *flags):
        run = planecal("calibrate", samples, "--profile", profile, "--json", *flags)
        return json.loads(run.stdout)

    from_profile = calibrate_json(profile)
    assert from_profile["iterations"] == 1 and not from_profile["converged"] and from_profile["outliers"] == []
    flags = calibrate_json(profile, "--max-iterations", "30")
    assert flags["converged"] and flags["iterations"] > 1 and flags["outliers"] == []
    assert calibrate_json(PROFILE, "--no-outliers")["outliers"] == []
    # A threshold so wide that the outlier stays, given on the command line.
    assert calibrate_json(PROFILE, "--outlier-sigma", "1000")["outliers"] == []
    limit = calibrate_json(profile, "--improvement-limit", "1e3")
    assert limit["iterations"] == 1 and limit["converged"]
