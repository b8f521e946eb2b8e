"""Joint input (issue 10, contract 1): sample files of encoder counts, or of joint angles in degrees or radians.

The calibration cases convert the shipped example's counts to the joint
angles the profile's encoder model gives them (`joints_from_samples`), as a
controller that reports joint angles would, and calibrate those through the
command line: the same offsets as from the counts, within the reported std of
the example's truth, reported in the angle unit.
"""

from __future__ import annotations

import json
import re
from dataclasses import replace

import numpy as np
import pytest

from planecal_core import (
    JointUnit,
    SampleWriter,
    actuators_from_samples,
    calibrate,
    joints_from_samples,
    load_poses,
    load_profile,
    load_samples,
    load_truth,
)
from planecal_core import samples as samples_module
from planecal_core.cli import main
from planecal_core.errors import InputError
from planecal_core.quality import assess
from tests.support.paths import EXAMPLE_SAMPLES, EXAMPLE_TRUTH, MC70

ROW_DEG = ["10", "-20.5", "30", "-40", "50,25", "60"]


def write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize("header,unit", [
    ("q1 q2 q3 q4 q5 q6 Dm plane", JointUnit.COUNTS),
    ("Q1 Q2 Q3 Q4 Q5 Q6 DM PLANE", JointUnit.COUNTS),
    ("q1_deg q2_deg q3_deg q4_deg q5_deg q6_deg Dm plane", JointUnit.DEGREES),
    ("Q1_DEG q2_Deg Q3_deg q4_DEG q5_deg Q6_DeG dm Plane", JointUnit.DEGREES),
    ("q1_rad q2_rad q3_rad q4_rad q5_rad q6_rad Dm plane", JointUnit.RADIANS),
    ("Q1_RAD\tQ2_RAD\tQ3_RAD\tQ4_RAD\tQ5_RAD\tQ6_RAD\tDM\tPLANE", JointUnit.RADIANS),
])
def test_the_header_names_the_joint_unit_in_any_case(tmp_path, header, unit):
    row = ["8388608"] * 6 if unit is JointUnit.COUNTS else ["10", "-20.5", "30", "-40", "50.25", "60"]
    path = write(tmp_path, "s.txt", f"{header}\n{' '.join(row)} 80 1\n")
    samples = load_samples(path)
    assert samples.joint_unit is unit
    if unit is JointUnit.COUNTS:
        assert samples.joints.dtype == np.int64 and samples.counts.tolist() == [[8388608] * 6]
    else:
        to_si = np.pi / 180 if unit is JointUnit.DEGREES else 1.0
        np.testing.assert_array_equal(samples.joints, [np.array([10, -20.5, 30, -40, 50.25, 60]) * to_si])


def test_degrees_are_radians_inside_in_both_formats_and_decimal_marks(tmp_path):
    text = write(tmp_path, "s.txt", "q1_deg q2_deg q3_deg q4_deg q5_deg q6_deg Dm\n" + " ".join(ROW_DEG) + " 80,5\n")
    csv = write(tmp_path, "s.csv", "q1_deg,q2_deg,q3_deg,q4_deg,q5_deg,q6_deg,Dm,plane\n"
                                   "10,-20.5,30,-40,\"50.25\",6e1,80.5,1\n")
    for path in (text, csv):
        samples = load_samples(path)
        np.testing.assert_allclose(samples.joints, np.radians([[10, -20.5, 30, -40, 50.25, 60]]), rtol=1e-15)
        assert samples.distances.tolist() == [0.0805]
        assert samples.subset(np.array([0])).joint_unit is JointUnit.DEGREES


@pytest.mark.parametrize("header,message", [
    ("q1 q2 q3_deg q4 q5 q6 Dm", r"s\.txt:2: column 3 \(q3_deg\): joint angles in degrees in a header whose "
                                 r"column 1 \(q1\) holds encoder counts"),
    ("q1_deg q2_deg q3_deg q4_deg q5_deg Q6_RAD Dm plane", r"s\.txt:2: column 6 \(Q6_RAD\): joint angles in "
                                                           r"radians .* column 1 \(q1_deg\) holds joint angles in "
                                                           r"degrees"),
    ("q1_rad q2 q3 q4 q5 q6 Dm", r"s\.txt:2: column 2 \(q2\): encoder counts in a header whose column 1 "
                                 r"\(q1_rad\)"),
])
def test_a_header_mixing_joint_units_is_refused_naming_the_column(tmp_path, header, message):
    path = write(tmp_path, "s.txt", f"# a comment first\n{header}\n")
    with pytest.raises(InputError, match=message):
        load_samples(path)


@pytest.mark.parametrize("header,column,name", [
    ("q1_grad q2_grad q3_grad q4_grad q5_grad q6_grad Dm", 1, "q1_grad"),
    ("q1 q2 q3 q4 q5 q6 Dm plate", 8, "plate"),
    ("q1_deg q2_deg q3_deg q4_deg q5_deg q7_deg Dm", 6, "q7_deg"),
    ("q1 q2 q3 q4 q5 q6 Dm_mm plane", 7, "Dm_mm"),
    ("q1 q2 q3 q4 q5 q6 Dm plane extra", 9, "extra"),
])
def test_an_unknown_column_is_refused_naming_it(tmp_path, header, column, name):
    path = write(tmp_path, "s.txt", f"{header}\n")
    with pytest.raises(InputError, match=rf"^{re.escape(str(path))}:1: column {column}: unknown column '{name}'"):
        load_samples(path)


def test_a_line_of_no_known_column_is_still_a_missing_header(tmp_path):
    path = write(tmp_path, "s.txt", "8388608 8388608 8388608 8388608 8388608 8388608 80\n")
    with pytest.raises(InputError, match=r"s\.txt:1: expected the header 'q1 q2 q3 q4 q5 q6 Dm \[plane\]'"):
        load_samples(path)


@pytest.mark.parametrize("field,message", [
    ("x3", r"column 3 \(q3_deg\): expected a joint angle in deg, got 'x3'"),
    ("nan", r"column 3 \(q3_deg\): expected a joint angle in deg, got 'nan'"),
    ("1e999", r"column 3 \(q3_deg\): expected a finite joint angle in deg, got '1e999'"),
    ("1_0", r"column 3 \(q3_deg\): expected a joint angle"),
    ("\u0661", r"column 3 \(q3_deg\): expected a joint angle"),
    ("", r"expected 7 fields, got 6"),
])
def test_angles_are_finite_ascii_decimals_named_by_line_and_column(tmp_path, field, message):
    row = ROW_DEG[:2] + [field] + ROW_DEG[3:5] + ["60"]
    path = write(tmp_path, "s.txt", "q1_deg q2_deg q3_deg q4_deg q5_deg q6_deg Dm\n" + " ".join(row) + " 80\n")
    with pytest.raises(InputError, match=rf"s\.txt:2: {message}"):
        load_samples(path)


def test_angles_far_outside_the_limits_are_excluded_naming_the_column(tmp_path, mc70):
    path = write(tmp_path, "s.txt", "q1_deg q2_deg q3_deg q4_deg q5_deg q6_deg Dm\n0 0 0 0 0 0 80\n"
                                    "0 170 0 0 0 0 80\n")
    samples = load_samples(path, mc70)
    assert len(samples) == 1 and samples.rows.tolist() == [1]
    assert samples.warnings == [f"{path}:3: q2_deg = 170.0 deg, far outside joint 2's limits [-135, 80] deg "
                                "(a typo?); row excluded"]


@pytest.mark.parametrize("suffix,unit,separator,mark", [(".txt", "deg", "\t", "."), (".txt", "rad", " ", ","),
                                                       (".csv", "deg", ",", ".")])
@pytest.mark.parametrize("same_width", [True, False])
def test_plain_angle_files_are_read_by_numpy_as_line_by_line(tmp_path, monkeypatch, suffix, unit, separator, mark,
                                                               same_width):
    rng = np.random.default_rng(3)
    if same_width:
        # One layout for every line (each column of one sign and width): numpy reads the lines as a table.
        angles = rng.uniform(10, 99, (500, 6)) * [1, -1, 1, -1, -1, 1]
        first = ["10.000000", "-00.000000", "99.500000", "-10.000000", "-00.000000", "12.500000"]
    else:
        angles = rng.uniform(-170, 170, (500, 6))
        first = ["0", "-0", "-0.000000001", "180", "-180.0", "12.5"]
    text = "%.6f" if same_width else "%.9g"
    rows = [[text % v for v in q] + [f"{d:.5f}", "1"] for q, d in zip(angles, rng.uniform(66, 94, 500), strict=True)]
    rows[1][:6] = first  # the first data row is read line by line, the rest by numpy
    if mark == ",":
        rows = [[f.replace(".", ",") for f in row] for row in rows]
    header = separator.join([f"q{j}_{unit}" for j in range(1, 7)] + ["Dm", "plane"])
    path = write(tmp_path, f"s{suffix}", "\n".join([header] + [separator.join(r) for r in rows]) + "\n")
    kept, layouts = [], []
    fast, layout = samples_module._TableReader._fast, samples_module._values_of_layout
    monkeypatch.setattr(samples_module._TableReader, "_fast",
                        lambda self, block, line: kept.append(fast(self, block, line)) or kept[-1])
    monkeypatch.setattr(samples_module, "_values_of_layout", lambda *args: layouts.append(1) or layout(*args))
    by_numpy = load_samples(path)
    assert kept == [True] and len(layouts) == same_width
    monkeypatch.setattr(samples_module._TableReader, "_fast", lambda self, block, line: False)
    by_line = load_samples(path)
    for name in ("joints", "distances", "planes", "rows", "lines"):
        assert getattr(by_numpy, name).tobytes() == getattr(by_line, name).tobytes(), name
    assert np.signbit(by_numpy.joints[1, 1]) and not np.signbit(by_numpy.joints[1, 0])


@pytest.fixture(scope="module")
def example(mc70):
    return load_samples(EXAMPLE_SAMPLES, mc70)


def angle_file(path, samples, profile, unit: JointUnit) -> None:
    """The samples' joints as the angles `unit` (of the profile's encoder model), in a sample file."""
    qs = joints_from_samples(samples, profile) / (unit.to_si or 1.0)
    header = [unit.column(j).upper() for j in range(1, 7)] + ["Dm", "plane"]
    lines = [" ".join(header)] + [" ".join([f"{v:.12g}" for v in q] + [f"{d * 1e3:.5f}", str(k + 1)])
                                  for q, d, k in zip(qs, samples.distances, samples.planes, strict=True)]
    path.write_text("\n".join(lines) + "\n")


def test_the_model_input_is_the_same_from_counts_and_their_angles(tmp_path, mc70, example):
    # MC70's wrist coupling is not the identity: angles reach the actuators through its inverse.
    assert not np.allclose(mc70.coupling, np.eye(6))
    expected = actuators_from_samples(example, mc70)
    for unit in (JointUnit.DEGREES, JointUnit.RADIANS):
        angle_file(tmp_path / f"{unit.key}.txt", example, mc70, unit)
        np.testing.assert_allclose(actuators_from_samples(load_samples(tmp_path / f"{unit.key}.txt", mc70), mc70),
                                   expected, rtol=0, atol=1e-11)


def calibrate_json(path, capsys, *extra):
    capsys.readouterr()
    status = main(["calibrate", str(path), "--profile", str(MC70), "--json", *map(str, extra)])
    out = capsys.readouterr()
    assert status == 0, out.err
    return json.loads(out.out)


@pytest.mark.parametrize("unit", [JointUnit.DEGREES, JointUnit.RADIANS])
def test_calibrating_angles_gives_the_offsets_of_the_counts_in_the_angle_unit(tmp_path, mc70, example, unit,
                                                                                capsys):
    counts = calibrate_json(EXAMPLE_SAMPLES, capsys)
    path = tmp_path / f"angles_{unit.key}.txt"
    angle_file(path, example, mc70, unit)
    angles = calibrate_json(path, capsys)
    assert counts["joint_unit"] == "counts" and angles["joint_unit"] == unit.key
    assert "encoder_zero_counts" not in angles and "encoder_zero_hex" not in angles
    offsets = np.array(angles[f"zero_offsets_{unit.key}"]) * unit.to_si
    std = np.array([np.nan if s is None else s for s in angles[f"zero_offsets_std_{unit.key}"]]) * unit.to_si
    # The joints driven by calibrated joints 2-5 (6 through the wrist coupling) carry an offset and a std.
    assert np.isnan(std[0]) and offsets[0] == 0.0 and np.all(std[1:] > 0)
    # The same fit as from the counts: the counts' offsets, carried into the joints by the coupling.
    from_counts = (mc70.zero - np.array(counts["encoder_zero_counts"])) / mc70.gain
    np.testing.assert_allclose(offsets, mc70.coupling @ from_counts, rtol=0, atol=1e-9)
    counts_std = np.array([s or 0.0 for s in counts["encoder_zero_std_counts"]]) / np.abs(mc70.gain)
    # Joints 2-4 are their actuators (5 and 6 mix them through the coupling).
    np.testing.assert_allclose(std[1:4], counts_std[1:4], rtol=1e-6)
    # Within 3 reported sigma of the truth.
    truth = mc70.coupling @ load_truth(EXAMPLE_TRUTH).offsets(mc70)
    assert np.all(np.abs(offsets[1:] - truth[1:]) < 3 * std[1:]), (offsets - truth) / std


def test_the_text_output_says_the_angle_unit_and_no_zero_counts(tmp_path, mc70, example, capsys):
    path = tmp_path / "deg.txt"
    angle_file(path, example, mc70, JointUnit.DEGREES)
    assert main(["calibrate", str(path), "--profile", str(MC70)]) == 0
    out = capsys.readouterr().out
    assert "joint offsets in deg to enter into the controller; the true joint angle is the reported one plus " \
           "the offset:" in out
    assert "zero-reference counts" not in out
    assert re.search(r"^joint2 +deg +0\.000000 +-0\.07\d+", out, re.M), out
    rows = dict(re.findall(r"^(q\d_deg) +(-?\d+\.\d{6}) ", out, re.M))
    assert list(rows) == ["q2_deg", "q3_deg", "q4_deg", "q5_deg", "q6_deg"]
    assert float(rows["q2_deg"]) == pytest.approx(-0.0703, abs=5e-4)


def test_a_profile_calibrated_from_angles_holds_the_zero_references_of_the_counts(tmp_path, mc70, example,
                                                                                    capsys):
    from_counts, from_angles = tmp_path / "counts.toml", tmp_path / "angles.toml"
    path = tmp_path / "rad.txt"
    angle_file(path, example, mc70, JointUnit.RADIANS)
    calibrate_json(EXAMPLE_SAMPLES, capsys, "--save-profile", from_counts)
    calibrate_json(path, capsys, "--save-profile", from_angles)
    counts_profile, angles_profile = load_profile(from_counts), load_profile(from_angles)
    np.testing.assert_allclose(angles_profile.zero, counts_profile.zero, rtol=0, atol=1e-4)
    assert np.abs(angles_profile.zero - mc70.zero).max() > 10
    assert (counts_profile.provenance.joint_unit, angles_profile.provenance.joint_unit) == ("counts", "rad")
    # The calibrated profile is the robot with the offsets entered: the angles the controller reports once
    # corrected (the old ones plus the offsets) fit it to the noise; the uncorrected ones do not.
    offsets = np.array(calibrate_json(path, capsys)["zero_offsets_rad"])
    corrected = load_samples(path)
    corrected.joints = corrected.joints + offsets
    angle_file(tmp_path / "corrected.txt", corrected, mc70, JointUnit.RADIANS)
    for samples, limit in ((path, (0.1, np.inf)), (tmp_path / "corrected.txt", (0.0, 0.003))):
        capsys.readouterr()
        assert main(["validate", str(samples), "--profile", str(from_angles), "--json"]) == 0
        rms = json.loads(capsys.readouterr().out)["rms_mm"]
        assert limit[0] < rms < limit[1], (samples, rms)


def test_the_report_of_angles_gives_the_joint_offsets_not_zero_counts(tmp_path, mc70, example, capsys):
    path = tmp_path / "deg.txt"
    angle_file(path, example, mc70, JointUnit.DEGREES)
    out = tmp_path / "report.md"
    assert main(["report", str(path), "--profile", str(MC70), "--out", str(out)]) == 0, capsys.readouterr().err
    text = out.read_text()
    assert "## Joint offsets (deg) to enter into the controller" in text and "Zero references" not in text
    rows = dict(re.findall(r"^\| (q\d_deg) \| (-?\d+\.\d+) \| \d+\.\d+ \|$", text, re.M))
    assert list(rows) == ["q2_deg", "q3_deg", "q4_deg", "q5_deg", "q6_deg"]
    data = json.loads(out.with_suffix(".json").read_text())["calibration"]
    assert [row["joint"] for row in data["offset_table"]] == [2, 3, 4, 5, 6] and "zero_table" not in data
    assert float(rows["q2_deg"]) == pytest.approx(data["zero_offsets_deg"][1], abs=1e-6)


def test_the_analysis_of_angles_is_that_of_the_counts_without_zero_counts(tmp_path, mc70, example, capsys):
    path = tmp_path / "rad.txt"
    angle_file(path, example, mc70, JointUnit.RADIANS)
    outputs = []
    for samples in (EXAMPLE_SAMPLES, path):
        capsys.readouterr()
        assert main(["analyze", str(samples), "--profile", str(MC70), "--sizes", "30,60", "--repeats", "3"]) == 0
        outputs.append(capsys.readouterr().out)
    # The subset table (size, joint, ...) and the bootstrap intervals (joint, low, high), digit for digit.
    pattern = r"^ *\d+ +q\d .*$|^q\d +-?\d+\.\d{4} +-?\d+\.\d{4}"
    from_counts, from_angles = (re.findall(pattern, out, re.M) for out in outputs)
    assert len(from_counts) == 12 and from_angles == from_counts
    assert "zero counts" in outputs[0] and "zero counts" not in outputs[1]


def test_a_joint_std_above_the_limit_is_also_said_in_the_angle_unit(tmp_path, mc70, example):
    path = tmp_path / "deg.txt"
    angle_file(path, example, mc70, JointUnit.DEGREES)
    result = calibrate(mc70, load_samples(path, mc70))
    strict = replace(mc70, calibration=replace(mc70.calibration, max_std_counts=1.0))
    messages = [g.message for g in assess(result, strict).failed]
    std_deg = np.degrees(result.joint_offsets_std[1])
    assert f"joint 2: std {result.encoder_zero_std[1]:.3g} counts ({std_deg:.3g} deg) is above the limit of 1 " \
           "counts ([calibration] max_std_counts)" in messages, messages


@pytest.mark.parametrize("body,message", [
    ("q1_deg q2_deg q3_deg q4_deg q5_deg q6_deg Dm\n1 2 x 4 5 6 80\n", ":2: column 3 (q3_deg): expected a joint angle "
                                                                      "in deg, got 'x'"),
    ("q1 q2 q3 q4_rad q5 q6 Dm\n", "column 4 (q4_rad): joint angles in radians in a header whose column 1 (q1) "
                                   "holds encoder counts"),
    ("# made by hand\nq1 q2 q3 q4 q5 q6 Dm plate\n", "column 8: unknown column 'plate'"),
])
def test_the_command_line_refuses_bad_headers_in_one_line_exit_2(tmp_path, capsys, body, message):
    path = write(tmp_path, "bad.txt", body)
    status = main(["calibrate", str(path), "--profile", str(MC70)])
    err = capsys.readouterr().err
    assert status == 2
    assert err.count("\n") == 1 and err.startswith(f"planecal calibrate: {path}:") and message in err, err
    assert "Traceback" not in err


def test_poses_are_counts_an_angle_pose_or_sample_file_is_refused(tmp_path, mc70):
    poses = write(tmp_path, "poses.txt", "q1_deg q2_deg q3_deg q4_deg q5_deg q6_deg plane\n0 0 0 0 0 0 1\n")
    with pytest.raises(InputError, match=r"poses\.txt:1: a pose file lists encoder counts .*not joint angles in "
                                         r"degrees"):
        load_poses(poses, mc70)
    samples = write(tmp_path, "samples.txt", "q1_rad q2_rad q3_rad q4_rad q5_rad q6_rad Dm\n0 0 0 0 0 0 80\n")
    with pytest.raises(InputError, match=r"samples\.txt: holds joint angles in radians \(q1_rad \.\.\); poses are "
                                         r"encoder counts \(q1 \.\.\), the robot moves in counts"):
        load_poses(samples, mc70)
    with pytest.raises(InputError, match=r"samples\.txt: holds joint angles in radians \(q1_rad \.\.\), not "
                                         r"encoder counts"):
        load_samples(samples).counts  # noqa: B018 (the property raises)


@pytest.mark.parametrize("command", [["plan", "{path}", "--profile", "{profile}", "--count", "5"],
                                     ["compensate", "{path}", "--profile", "{profile}", "--nominal", "{profile}",
                                      "--out", "{out}"],
                                     ["simulate", "--profile", "{profile}", "--poses", "{path}", "--out", "{out}",
                                      "--truth", "{out}.json"]])
def test_commands_that_move_in_counts_refuse_a_file_of_angles_in_one_line(tmp_path, capsys, command):
    path = write(tmp_path, "angles.txt", "q1_deg q2_deg q3_deg q4_deg q5_deg q6_deg Dm plane\n0 0 0 0 0 0 80 1\n")
    args = [a.format(path=path, profile=MC70, out=tmp_path / "out.txt") for a in command]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err == (f"planecal {command[0]}: {path}: holds joint angles in degrees (q1_deg ..); poses are encoder "
                   "counts (q1 ..), the robot moves in counts\n")
    assert not (tmp_path / "out.txt").exists()


def test_a_sampling_run_does_not_continue_a_file_of_angles(tmp_path):
    path = write(tmp_path, "s.txt", "q1_deg q2_deg q3_deg q4_deg q5_deg q6_deg Dm plane\n0 0 0 0 0 0 80 1\n")
    with pytest.raises(InputError, match=r"s\.txt: holds joint angles in degrees; a sampling run writes encoder "
                                         r"counts"):
        SampleWriter(path, resume=True)
    assert path.read_text().count("\n") == 2
