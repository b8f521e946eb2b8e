"""Every numeric key of a profile and every option is checked at the boundary; outputs are never overwritten unasked.

Each bad value ends in one line naming the file and key (or the option),
exit status 2, before any work; each file planecal writes whole goes
through a temporary file and a rename, so a failed write leaves the old one.
"""

from __future__ import annotations

import json
import os
import time
import tomllib

import numpy as np
import pytest

from planecal_core import files, load_profile, load_truth, save_poses
from planecal_core.cli import main
from planecal_core.errors import InputError
from planecal_core.profile import MAX_NESTING, MAX_PLANES, profile_from_dict
from planecal_core.schema import Range
from planecal_core.sim import make_truth, simulate_samples
from planecal_core.truth import save_truth
from tests.support.paths import EXAMPLE_SAMPLES, MC70

TEXT = MC70.read_text()
IDENTITY = "\n".join(f"    [{', '.join('1.0' if i == j else '0.0' for j in range(6))}]," for i in range(6))
COUPLING_OF_MC70 = TEXT[TEXT.index("coupling = [\n"):TEXT.index("]\n\n[sensor]") + 1]


def run(argv, capsys):
    """``planecal ARGV`` in this process: (exit status, stdout, stderr)."""
    try:
        code = main([str(a) for a in argv])
    except SystemExit as exc:  # argparse's refusal of an option
        code = exc.code
    out = capsys.readouterr()
    return code, out.out, out.err


def one_line_error(code, err):
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def profile_file(tmp_path, old, new, name="p.toml"):
    assert old in TEXT, old
    path = tmp_path / name
    path.write_text(TEXT.replace(old, new, 1))
    return path


def refused(path, message):
    with pytest.raises(InputError, match=message) as info:
        load_profile(path)
    text = str(info.value)
    assert text.startswith(str(path)) and "\n" not in text
    return text


@pytest.mark.parametrize(
    "old,new,message",
    [
        # nan switched the floor check off; the robot then moved where floor_z = 5.0 is refused.
        ("floor_z = 0.0", "floor_z = nan", r"collision\.floor_z: expected a finite number, got nan"),
        ("floor_z = 0.0", "floor_z = -inf", r"collision\.floor_z: expected a finite number"),
        # inf "converged" in zero steps and saved the nominal values as calibrated.
        ("joints = [2, 3, 4, 5]", "joints = [2, 3, 4, 5]\nimprovement_limit = inf",
         r"calibration\.improvement_limit: expected a finite number, got inf"),
        ("joints = [2, 3, 4, 5]", "joints = [2, 3, 4, 5]\noutlier_sigma = inf",
         r"calibration\.outlier_sigma: expected a finite number, got inf"),
        ("joints = [2, 3, 4, 5]", "joints = [2, 3, 4, 5]\noutlier_sigma = 0.0",
         r"calibration\.outlier_sigma: expected a positive value"),
        ("range_mm = [65.0, 95.0]", "range_mm = [-95.0, 65.0]", r"sensor\.range_mm: expected a positive value"),
        ("range_mm = [65.0, 95.0]", "range_mm = [95.0, 65.0]", r"sensor\.range_mm: expected \[min, max\] with min"),
        ("rt_port = 5555", "rt_port = 99999", r"connection\.rt_port: expected a value from 1 to 65535, got 99999"),
        ("rt_port = 5555", "rt_port = 0", r"connection\.rt_port: expected a value from 1 to 65535"),
        ("local_port = 5556", "local_port = -1", r"connection\.local_port: expected a value from 1 to 65535"),
        ("laser_baud = 115200", "laser_baud = 0", r"connection\.laser_baud: expected a value from 1 to 10000000"),
        ("dwell_cycles = 5", "dwell_cycles = 100000000000", r"sampling\.dwell_cycles: expected a value from 1 to"),
        ("cone_deg = 30.0", "cone_deg = 90.0", r"sampling\.cone_deg: expected a value >= 0 and < 90"),
        ("margin = 0.005", "margin = -0.005", r"collision\.margin: expected a value >= 0"),
        ("table_box = [[0.70, 0.70, 0.0], [1.11, 1.02, 0.46]]", "table_box = [[1.11, 0.70, 0.0], [0.70, 1.02, 0.46]]",
         r"collision\.table_box: expected a box"),
        ("zero = [8388608.0,", "zero = [1e300,", r"encoder\.zero: expected a value from -2147483648 to 2147483647"),
        # An integer too large for a float is a number the file cannot mean, not an OverflowError.
        ("gain = [42744.1,", "gain = [" + "9" * 400 + ",", r"encoder\.gain: expected finite numbers"),
        ("joints = [2, 3, 4, 5]", "joints = [2, 3, 4, 5]\nmax_iterations = " + "9" * 400,
         r"calibration\.max_iterations: expected a finite number"),
        ("{ d = 0.6,", "{ d = nan,", r"robot\.dh\[0\]\.d: expected a finite number, got nan"),
        ("size = [0.35, 0.25]", "size = [0.35, -0.25]", r"plane\[0\]\.size: expected a positive value"),
    ],
)
def test_a_key_out_of_range_is_refused_naming_file_and_key(tmp_path, old, new, message):
    refused(profile_file(tmp_path, old, new), message)


def test_a_coupling_is_judged_by_its_condition_number_not_its_determinant(tmp_path):
    # det(1e-3 I) = 1e-18: the determinant test refused a well-conditioned (scaled) coupling.
    scaled = f"coupling = [\n{IDENTITY}\n]".replace("1.0", "0.001")
    profile = load_profile(profile_file(tmp_path, COUPLING_OF_MC70, scaled))
    np.testing.assert_array_equal(profile.coupling, 1e-3 * np.eye(6))
    # Rows 4 and 5 all but equal: refused, with its condition number.
    near = f"coupling = [\n{IDENTITY}\n]".replace("[0.0, 0.0, 0.0, 0.0, 1.0, 0.0]", "[0.0, 0.0, 0.0, 1.0, 1e-9, 0.0]")
    text = refused(profile_file(tmp_path, COUPLING_OF_MC70, near, "near.toml"),
                   r"encoder\.coupling: expected an invertible 6x6 matrix, its condition number is ([0-9.e+]+)")
    condition = float(text.split("condition number is ")[1].split()[0])
    assert condition > 1e8


def test_arrays_nested_1500_deep_are_named_by_line_and_key(tmp_path, capsys):
    deep = "[" * 1500 + "1.0" + "]" * 1500
    path = profile_file(tmp_path, "gain = [42744.1, 55511.67709, -53651.3, 37012.1, -37428.0, 24536.1]",
                        f"gain = {deep}")
    line = TEXT[:TEXT.index("gain = [42744.1")].count("\n") + 1
    refused(path, rf":{line}: encoder\.gain: arrays or tables nested more than {MAX_NESTING} deep")
    for argv in (["calibrate", EXAMPLE_SAMPLES], ["analyze", EXAMPLE_SAMPLES], ["emulate", "rt"]):
        error = one_line_error(*run([*argv, "--profile", path], capsys)[::2])
        assert f"{path}:{line}: encoder.gain" in error


def test_20000_plane_tables_are_refused_before_any_is_read(tmp_path):
    plane = TEXT[TEXT.index("[[plane]]"):TEXT.index("[calibration]")]
    path = profile_file(tmp_path, plane, plane * 20_000)
    line = TEXT.index("[[plane]]")
    line = TEXT[:line].count("\n") + 1 + MAX_PLANES * plane.count("\n")
    start = time.perf_counter()
    refused(path, rf"p\.toml:{line}: plane: expected at most {MAX_PLANES} \[\[plane\]\] tables$")
    assert time.perf_counter() - start < 1.0
    # 100 are fine; 101 given another way (one inline array) are refused by the schema.
    assert len(load_profile(profile_file(tmp_path, plane, plane * MAX_PLANES, "hundred.toml")).planes) == MAX_PLANES
    document = tomllib.loads(TEXT)
    document["plane"] *= MAX_PLANES + 1
    with pytest.raises(InputError, match=rf"^doc: plane: expected at most {MAX_PLANES} tables, got {MAX_PLANES + 1}$"):
        profile_from_dict(document, "doc")


def test_a_key_with_a_newline_and_many_problems_still_make_one_line(tmp_path):
    extra = "".join(f'"bad\\nkey{i}" = 1\n' for i in range(50))
    path = profile_file(tmp_path, '[robot]\n', f'[robot]\n{extra}')
    text = refused(path, r"robot\.bad\\nkey0: unknown key")
    assert text.endswith("more problem(s)")


def test_a_truth_file_nested_too_deep_is_refused(tmp_path):
    path = tmp_path / "t.json"
    path.write_text('{"encoder_zero": ' + "[" * 100_000 + "]" * 100_000 + "}")
    with pytest.raises(InputError, match="nested too deep"):
        load_truth(path)


def test_the_range_check_says_what_it_expects():
    assert Range(1, 65535)(99999) == "expected a value from 1 to 65535"
    assert Range(0, low_open=True)([1.0, -1.0]) == "expected a positive value"
    assert Range(0, 90, high_open=True)(90.0) == "expected a value >= 0 and < 90"
    assert Range(0.5)(1.0) is None and Range(0.5)(0.25) == "expected a value >= 0.5"


@pytest.mark.parametrize(
    "argv,option",
    [
        (["simulate", "--profile", "nachi_mc70", "--count", "2", "--out", "s.txt", "--truth", "t.json", "--seed", "-1"],
         "--seed"),
        (["emulate", "rt", "--profile", "nachi_mc70", "--seed", "-1"], "--seed"),
        (["sample", "--profile", "nachi_mc70", "--count", "2", "--out", "s.txt", "--seed", "-1"], "--seed"),
        (["sample", "--profile", "nachi_mc70", "--count", "2", "--out", "s.txt", "--sim", "-3"], "--sim"),
        (["analyze", "x.txt", "--profile", "nachi_mc70", "--seed", "-1"], "--seed"),
        (["report", "x.txt", "--profile", "nachi_mc70", "--out", "r.md", "--seed", "-1"], "--seed"),
        (["plan", "x.txt", "--profile", "nachi_mc70", "--count", "3", "--seed", "-1"], "--seed"),
        (["emulate", "rt", "--profile", "nachi_mc70", "--rt-port", "99999"], "--rt-port"),
        (["emulate", "rt", "--profile", "nachi_mc70", "--reply-port", "70000"], "--reply-port"),
        (["emulate", "rt", "--profile", "nachi_mc70", "--reply-port", "0"], "--reply-port"),
        (["calibrate", "x.txt", "--profile", "nachi_mc70", "--improvement-limit", "inf"], "--improvement-limit"),
        (["calibrate", "x.txt", "--profile", "nachi_mc70", "--outlier-sigma", "inf"], "--outlier-sigma"),
        (["calibrate", "x.txt", "--profile", "nachi_mc70", "--outlier-sigma", "nan"], "--outlier-sigma"),
        # Digit separators and other scripts' digits: int() takes them, no one types them on purpose.
        (["analyze", "x.txt", "--profile", "nachi_mc70", "--seed", "1_0"], "--seed"),
        (["analyze", "x.txt", "--profile", "nachi_mc70", "--seed", "\u0663"], "--seed"),
        (["analyze", "x.txt", "--profile", "nachi_mc70", "--joints", "2,\u0663"], "--joints"),
        (["sample", "--profile", "nachi_mc70", "--count", "2", "--out", "s.txt", "--baud", "99999999999"], "--baud"),
    ],
)
def test_a_bad_option_is_one_line_naming_it(argv, option, capsys):
    code, _, err = run(argv, capsys)
    assert f"argument {option}" in one_line_error(code, err)


def test_simulate_refuses_to_overwrite_unless_asked(tmp_path, capsys):
    out, truth = tmp_path / "s.txt", tmp_path / "t.json"
    argv = ["simulate", "--profile", "nachi_mc70", "--count", "2", "--out", out, "--truth", truth]
    assert run(argv, capsys)[0] == 0
    first = out.read_bytes()
    for existing in (out, truth):
        other = out if existing is truth else truth
        kept = other.read_bytes()
        other.unlink()
        error = one_line_error(*run(argv, capsys)[::2])
        assert error == f"planecal simulate: {existing}: file exists (use --overwrite to replace it)"
        assert not other.exists()  # refused before anything was written
        other.write_bytes(kept)
    assert run([*argv, "--seed", "5", "--overwrite"], capsys)[0] == 0
    assert out.read_bytes() != first and json.loads(truth.read_text())["seed"] == 5
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


def test_report_refuses_to_overwrite_either_file_unless_asked(tmp_path, capsys):
    markdown, data = tmp_path / "r.md", tmp_path / "r.json"
    argv = ["report", EXAMPLE_SAMPLES, "--profile", "nachi_mc70", "--out", markdown, "--no-subsets"]
    data.write_text("mine\n")
    error = one_line_error(*run(argv, capsys)[::2])
    assert error == f"planecal report: {data}: file exists (use --overwrite to replace it)"
    assert not markdown.exists() and data.read_text() == "mine\n"
    code, out, err = run([*argv, "--overwrite"], capsys)
    assert code == 0, err
    assert markdown.read_text().startswith("#") and json.loads(data.read_text())
    markdown.write_text("mine too\n")
    assert run(argv, capsys)[0] == 2 and markdown.read_text() == "mine too\n"


def test_plan_refuses_to_overwrite_its_poses_unless_asked(tmp_path, capsys):
    poses = tmp_path / "poses.txt"
    poses.write_text("keep\n")
    argv = ["plan", EXAMPLE_SAMPLES, "--profile", "nachi_mc70", "--count", "20", "--out", poses]
    error = one_line_error(*run(argv, capsys)[::2])
    assert error == f"planecal plan: {poses}: file exists (use --overwrite to replace it)"
    assert poses.read_text() == "keep\n"
    assert run([*argv, "--overwrite"], capsys)[0] == 0
    assert poses.read_text().startswith("q1") and len(poses.read_text().splitlines()) == 20 + 2


def test_emulate_refuses_to_overwrite_its_truth(tmp_path, capsys):
    truth = tmp_path / "t.json"
    truth.write_text("keep\n")
    error = one_line_error(*run(["emulate", "rt", "--profile", "nachi_mc70", "--truth", truth], capsys)[::2])
    assert error.endswith(f"{truth}: file exists (use --overwrite to replace it)") and truth.read_text() == "keep\n"


def failing_fsync(fd):
    raise OSError(28, "No space left on device")


@pytest.mark.parametrize("what", ["poses", "truth", "report", "samples"])
def test_a_failed_write_leaves_the_old_file_whole(tmp_path, monkeypatch, mc70, what, capsys):
    target = tmp_path / ("out.json" if what == "truth" else "out.txt")
    target.write_text("the old file\n")
    monkeypatch.setattr(files.os, "fsync", failing_fsync)
    with pytest.raises(InputError, match=rf"{target}: cannot write .*No space left on device"):
        if what == "poses":
            save_poses(target, [[1, 2, 3, 4, 5, 6]], [0], overwrite=True)
        elif what == "truth":
            save_truth(make_truth(mc70, 1), target, overwrite=True)
        elif what == "samples":  # planecal simulate's sample file
            simulate_samples(mc70, 2, target, overwrite=True)
        else:
            code, _, err = run(["report", EXAMPLE_SAMPLES, "--profile", "nachi_mc70", "--out", target, "--no-subsets",
                                "--overwrite"], capsys)
            raise InputError(one_line_error(code, err))
    assert target.read_text() == "the old file\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == [target.name]


def test_the_library_writers_refuse_an_existing_file_without_overwrite(tmp_path, mc70):
    poses = tmp_path / "p.txt"
    save_poses(poses, [[1, 2, 3, 4, 5, 6]], [0])
    with pytest.raises(InputError, match="file exists"):
        save_poses(poses, [[1, 2, 3, 4, 5, 7]], [0])
    truth = tmp_path / "t.json"
    save_truth(make_truth(mc70, 1), truth)
    with pytest.raises(InputError, match="file exists"):
        save_truth(make_truth(mc70, 2), truth)
    assert load_truth(truth).seed == 1
    assert os.stat(truth).st_mode & 0o777 == 0o644


@pytest.mark.parametrize("command", ["calibrate", "analyze", "validate", "report", "plan", "sample --resume",
                                     "sample --poses", "simulate --poses", "compensate"])
def test_a_count_of_2_63_is_one_line_in_every_command_that_reads_counts(tmp_path, capsys, monkeypatch, command):
    # A count of 2**63 or more was an OverflowError's traceback in every command that reads samples or poses.
    from planecal_core.workflows import sampling as sampling_workflow

    def refuse(*args, **kwargs):
        raise AssertionError("the cell was opened")

    monkeypatch.setattr(sampling_workflow, "open_cell", refuse)
    samples, poses = tmp_path / "s.txt", tmp_path / "poses.txt"
    rows = [line for line in EXAMPLE_SAMPLES.read_text().splitlines() if line[:1].isdigit()][:30]
    samples.write_text("q1\tq2\tq3\tq4\tq5\tq6\tDm\tplane\n" + "\n".join(rows[:20]) + f"\n{2**63}\t"
                       + "\t".join(rows[20].split("\t")[1:]) + "\n" + "\n".join(rows[21:]) + "\n")
    poses.write_text(f"q1\tq2\tq3\tq4\tq5\tq6\tplane\n8388608\t{2**63}\t8388608\t8388608\t8388608\t8388608\t1\n")
    argv = {
        "calibrate": ["calibrate", samples], "analyze": ["analyze", samples], "validate": ["validate", samples],
        "report": ["report", samples, "--out", tmp_path / "r.md"], "plan": ["plan", samples, "--count", "3"],
        "sample --resume": ["sample", "--count", "40", "--out", samples, "--resume", "--sim", "1"],
        "sample --poses": ["sample", "--poses", poses, "--out", tmp_path / "new.txt", "--sim", "1"],
        "simulate --poses": ["simulate", "--poses", poses, "--out", tmp_path / "new.txt", "--truth",
                             tmp_path / "t.json"],
        "compensate": ["compensate", poses, "--nominal", "nachi_mc70", "--out", tmp_path / "c.txt"],
    }[command]
    before = samples.read_bytes()
    error = one_line_error(*run([*argv, "--profile", "nachi_mc70"], capsys)[::2])
    reads_poses = command in ("sample --poses", "simulate --poses", "compensate")
    where, column = (f"{poses}:2", "column 2 (q2)") if reads_poses else (f"{samples}:22", "column 1 (q1)")
    assert error.endswith(f"{where}: {column}: encoder count '{2**63}' is outside the encoder's 32-bit range "
                          "-2147483648 to 2147483647"), error
    assert samples.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["poses.txt", "s.txt"]  # nothing written
