"""`planecal calibrate` as a user runs it: a subprocess, its stdout, stderr and status."""

import hashlib
import json
import re
import subprocess
import sys
from datetime import datetime
from importlib.metadata import version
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


def test_outliers_are_named_by_data_row_and_by_file_line(tmp_path):
    path = example_with_outlier(tmp_path)
    run = planecal("calibrate", path, "--profile", PROFILE, "--json")
    # Data row 7 is file line 10: the header and two comment lines come first.
    line = 1 + [i for i, text in enumerate(path.read_text().splitlines()) if text[:1].isdigit()][6]
    assert line == 10
    data = json.loads(run.stdout)
    assert data["outliers"] == [7] and data["outlier_lines"] == [line]
    text = planecal("calibrate", path, "--profile", PROFILE).stdout
    assert f"outliers at lines {line} of {path} (data rows 7)" in text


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
    # A limit that every correction is below does not end a fit whose cost can still fall: after the
    # one iteration the profile allows it has not converged, and the result is not accepted.
    limit = calibrate_json(profile, "--improvement-limit", "1e3")
    assert limit["iterations"] == 1 and not limit["converged"] and limit["quality"]["status"] == "failed"


TRUTH = json.loads((ROOT / "examples" / "mc70_truth.json").read_text())["encoder_zero_counts"]


def example_with(tmp_path, row, column, change, name="changed.txt"):
    """The example data set with field `column` (0-based) of data row `row` (1-based) changed; its file line."""
    lines = EXAMPLE.read_text().splitlines()
    data_lines = [i for i, line in enumerate(lines) if line[:1].isdigit()]
    fields = lines[data_lines[row - 1]].split("\t")
    fields[column] = change(fields[column])
    lines[data_lines[row - 1]] = "\t".join(fields)
    path = tmp_path / name
    path.write_text("\n".join(lines) + "\n")
    return path, data_lines[row - 1] + 1


def assert_truth_recovered(data):
    for j in (1, 2, 3, 4):
        assert abs(data["encoder_zero_counts"][j] - TRUTH[j]) < 3 * data["encoder_zero_std_counts"][j], j


@pytest.mark.parametrize("column,change,out_of_range", [
    (6, lambda v: "10.0", True),                          # the Dm = 10 among 65-95 mm
    (6, lambda v: f"{float(v) + 40:.5f}", True),          # a reading 40 mm long
    (6, lambda v: f"{float(v) - 30:.5f}", True),          # 30 mm short
    (6, lambda v: "1e308", True),                         # no Infinity in the JSON, no inf std
    (6, lambda v: f"{float(v) + 8 if float(v) < 80 else float(v) - 8:.5f}", False),  # 8 mm off, within the range
    (1, lambda v: str(int(v) + 3830), False),             # joint 2's count 3,830 off
])
def test_one_bad_row_is_named_and_the_fit_still_finds_the_truth(tmp_path, column, change, out_of_range):
    path, line = example_with(tmp_path, 21, column, change)
    out = tmp_path / "calibrated.toml"
    run = planecal("calibrate", path, "--profile", PROFILE, "--json", "--save-profile", out)
    assert run.returncode == 0, run.stderr
    data = json.loads(run.stdout)  # strict JSON: Infinity or NaN would not parse
    assert data["converged"] and data["quality"]["status"] == "ok" and data["success"]
    assert_truth_recovered(data)
    if out_of_range:
        assert data["out_of_range"] == [21] and data["outliers"] == [] and data["samples_used"] == 119
        assert any(w.startswith(f"{path}:") and "outside the sensor's range [65, 95] mm" in w for w in data["warnings"])
    else:
        assert data["outliers"] == [21] and data["out_of_range"] == []
    assert "Infinity" not in run.stdout and "NaN" not in run.stdout
    np.testing.assert_allclose(load_profile(out).zero, data["encoder_zero_counts"], rtol=1e-12)


def test_an_out_of_range_row_is_named_by_its_line_in_the_tables(tmp_path):
    path, _ = example_with(tmp_path, 21, 6, lambda v: "10.0")
    run = planecal("calibrate", path, "--profile", PROFILE)
    assert run.returncode == 0, run.stderr
    assert "Dm = 10 mm is outside the sensor's range [65, 95] mm (sensor.range_mm); row excluded" in run.stderr
    assert "rows out of the sensor's range: 21" in run.stdout and "quality: ok" in run.stdout


def test_twelve_samples_for_twelve_parameters_report_no_std_and_fail(tmp_path):
    lines = EXAMPLE.read_text().splitlines()
    data_lines = [i for i, line in enumerate(lines) if line[:1].isdigit()]
    path = tmp_path / "twelve.txt"
    path.write_text("\n".join(lines[: data_lines[11] + 1]) + "\n")
    out = tmp_path / "never.toml"
    run = planecal("calibrate", path, "--profile", PROFILE, "--json", "--save-profile", out)
    assert run.returncode == 1
    data = json.loads(run.stdout)
    assert data["encoder_zero_std_counts"][1:5] == [None] * 4 and data["dof"] == 0
    assert data["quality"]["status"] == "failed" and not data["success"]
    assert "12 samples for 12 free parameters: at least 24 are needed" in data["quality"]["failed"][0]
    assert not out.exists()
    assert run.stderr.strip().splitlines()[-1].startswith("planecal calibrate: result not accepted: 12 samples")
    assert "profile not saved" in run.stderr


def test_unidentifiable_joints_report_a_null_std(tmp_path):
    run = planecal("calibrate", EXAMPLE, "--profile", PROFILE, "--joints", "1,2,3,4,5,6", "--json")
    assert run.returncode == 0, run.stderr
    data = json.loads(run.stdout)
    std = data["encoder_zero_std_counts"]
    assert std[0] is None and std[5] is None and all(s > 0 for s in std[1:5])
    assert data["quality"]["status"] == "warnings" and len(data["quality"]["warnings"]) == 2


def test_one_row_repeated_120_times_fails_and_is_not_saved(tmp_path):
    lines = EXAMPLE.read_text().splitlines()
    first = next(i for i, line in enumerate(lines) if line[:1].isdigit())
    path = tmp_path / "same.txt"
    path.write_text("\n".join(lines[:first] + [lines[first]] * 120) + "\n")
    out = tmp_path / "never.toml"
    run = planecal("calibrate", path, "--profile", PROFILE, "--save-profile", out)
    assert run.returncode == 1 and not out.exists()
    assert "119 of the 120 samples in use repeat another row exactly" in run.stderr.splitlines()[-1]
    assert "do NOT enter them into the controller" in run.stdout


def test_a_gated_fit_is_saved_only_with_force(tmp_path):
    profile = tmp_path / "strict.toml"
    profile.write_text(PROFILE.read_text().replace("joints = [2, 3, 4, 5]\n",
                                                   "joints = [2, 3, 4, 5]\nmax_std_counts = 1.0\n"))
    out = tmp_path / "gated.toml"
    run = planecal("calibrate", EXAMPLE, "--profile", profile, "--save-profile", out)
    assert run.returncode == 1 and not out.exists()
    assert "joint 2: std 2.33 counts is above the limit of 1 counts" in run.stderr
    forced = planecal("calibrate", EXAMPLE, "--profile", profile, "--save-profile", out, "--force")
    assert forced.returncode == 1 and out.exists()  # written, and still not a success
    assert load_profile(out).provenance.quality == "failed"


def test_a_huge_improvement_limit_does_not_save_the_nominal_values(tmp_path):
    out = tmp_path / "calibrated.toml"
    run = planecal("calibrate", EXAMPLE, "--profile", PROFILE, "--improvement-limit", "1e300", "--json",
                   "--save-profile", out)
    assert run.returncode == 0, run.stderr
    data = json.loads(run.stdout)
    assert data["iterations"] > 1
    assert_truth_recovered(data)
    saved = load_profile(out)
    assert np.all(saved.zero[1:5] != load_profile(PROFILE).zero[1:5])


def test_an_existing_profile_is_not_overwritten_without_overwrite(tmp_path):
    out = tmp_path / "mine.toml"
    out.write_text("# my notes\n" + PROFILE.read_text())
    before = out.read_bytes()
    run = planecal("calibrate", EXAMPLE, "--profile", PROFILE, "--save-profile", out)
    assert run.returncode == 2 and run.stdout == ""
    assert run.stderr.strip() == (f"planecal calibrate: {out}: file exists (give --overwrite to replace it, "
                                  "a backup is kept; or choose another name)")
    assert out.read_bytes() == before


def test_overwrite_keeps_a_backup_and_records_the_provenance(tmp_path):
    out = tmp_path / "mine.toml"
    out.write_text("# my notes\n" + PROFILE.read_text())
    before = out.read_bytes()
    run = planecal("calibrate", EXAMPLE, "--profile", out, "--save-profile", out, "--overwrite", "--json")
    assert run.returncode == 0, run.stderr
    data = json.loads(run.stdout)
    assert (tmp_path / "mine.toml.bak").read_bytes() == before
    saved = load_profile(out)
    provenance = saved.provenance
    assert provenance.samples == str(EXAMPLE.resolve())
    assert provenance.samples_sha256 == hashlib.sha256(EXAMPLE.read_bytes()).hexdigest()
    assert datetime.fromisoformat(provenance.date).tzinfo is not None
    assert provenance.planecal_version == version("planecal")
    assert provenance.rms_mm == pytest.approx(data["rms_residual_mm"], rel=1e-9)
    assert provenance.joints == (2, 3, 4, 5) and provenance.quality == "ok"
    np.testing.assert_allclose(provenance.std_counts, data["encoder_zero_std_counts"][1:5], rtol=1e-9)
    text = out.read_text()
    assert "[provenance]" in text and "calibrated from" in text.splitlines()[1]


def test_the_saved_profile_keeps_matrix_rows_on_one_line_and_no_float_noise(tmp_path):
    out = tmp_path / "calibrated.toml"
    run = planecal("calibrate", EXAMPLE, "--profile", PROFILE, "--save-profile", out)
    assert run.returncode == 0, run.stderr
    text = out.read_text()
    assert "coupling = [\n    [1.0, 0.0, 0.0, 0.0, 0.0, 0.0],\n    [0.0, 1.0, 0.0, 0.0, 0.0, 0.0],\n" in text
    assert "    [0.0, 0.0, 0.0, 0.017137476, -0.016949152, 1.0],\n]" in text
    assert "joint_limits_deg = [\n    [-165.0, 165.0],\n" in text
    # Float noise is a run of 0s or 9s before a last digit: 125.00000000000001, 0.30000000000000004.
    assert not re.search(r"\d\.\d*(0{8,}|9{8,})\d", text), re.search(r".*(0{8,}|9{8,}).*", text)


def test_a_save_cut_short_by_a_file_size_limit_leaves_the_profile_whole(tmp_path):
    # `ulimit -f 1` while --save-profile replaced the profile it read: the profile was left as 1,024 bytes of
    # invalid TOML. Written through a temporary file and a rename, the old one stays, comments and all.
    import resource

    mine = tmp_path / "mine.toml"
    mine.write_text("# my notes\n" + PROFILE.read_text())
    before = mine.read_bytes()
    assert len(before) > 2048

    def limit_file_size():
        resource.setrlimit(resource.RLIMIT_FSIZE, (1024, 1024))

    run = subprocess.run([sys.executable, "-m", "planecal_core.cli", "calibrate", str(EXAMPLE), "--profile",
                          str(mine), "--save-profile", str(mine), "--overwrite"], capture_output=True, text=True,
                         cwd=ROOT, timeout=60, preexec_fn=limit_file_size)
    assert run.returncode == 2, run.stderr
    assert run.stderr.strip() == f"planecal calibrate: {mine}: cannot write profile: File too large"
    assert mine.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine.toml"]


def test_an_outlier_threshold_that_removes_every_sample_is_one_line_and_status_1(tmp_path):
    # --outlier-sigma 1e-10 removed every sample, then a ValueError's traceback.
    out = tmp_path / "never.toml"
    run = planecal("calibrate", EXAMPLE, "--profile", PROFILE, "--outlier-sigma", "1e-10", "--save-profile", out)
    assert run.returncode == 1 and run.stdout == ""
    assert run.stderr.strip() == ("planecal calibrate: outlier elimination left 0 samples, too few for 12 parameters; "
                                  "raise the outlier threshold or take more samples")
    assert not out.exists()
