"""`planecal report`: Markdown and JSON with the same figures."""

import json

import numpy as np
import pytest

from planecal_core import calibrate, load_samples
from planecal_core.analysis import holdout_validation, subset_analysis
from planecal_core.analysis.report import render_markdown, report_data, text_histogram, write_report
from planecal_core.cli import main
from tests.support.paths import EXAMPLE_SAMPLES, EXAMPLE_TRUTH, MC70

EXAMPLE, PROFILE = str(EXAMPLE_SAMPLES), str(MC70)


@pytest.fixture(scope="module")
def result(mc70):
    return calibrate(mc70, load_samples(EXAMPLE, mc70))


def test_report_json_and_markdown_carry_the_same_zero_references(tmp_path, mc70, result):
    subsets = subset_analysis(mc70, result.samples, sizes=(20,), repeats=3, result=result)
    data = write_report(result, tmp_path / "r.md", json_path=tmp_path / "r.json", subsets=subsets)
    text = (tmp_path / "r.md").read_text()
    saved = json.loads((tmp_path / "r.json").read_text())
    assert saved["calibration"]["encoder_zero_hex"] == result.encoder_zero_hex
    assert saved["calibration"]["encoder_zero_counts_rounded"] == result.encoder_zero_counts.tolist()
    for j in (2, 3, 4, 5):
        row = f"| q{j} | 8388608 | {result.encoder_zero[j - 1]:.3f} | {result.encoder_zero_counts[j - 1]} | " \
              f"{result.encoder_zero_hex[j - 1]} |"
        assert row in text
    assert saved["data"]["samples"] == 120 and saved["profile"]["name"] == "NACHI MC70"
    assert saved["subsets"]["sizes"][0]["size"] == 20 and saved["holdout"] is None
    assert saved["identifiability"]["joints"][0]["joint"] == 2
    for heading in ("## Profile and data", "## Zero references to enter into the controller", "## Parameters",
                    "## Residuals", "## Identifiability", "## Subset analysis (seed 9.3)"):
        assert heading in text
    assert "## Hold-out validation" not in text  # not computed, not shown
    # The subset table lists the joint offsets only.
    assert [line.split(" | ")[1] for line in text.splitlines() if line.startswith("| 20 | ")] == [
        "joint2", "joint3", "joint4", "joint5"]
    assert data["calibration"]["rms_residual_mm"] == pytest.approx(result.residual_stats()[0])


def test_report_rows_are_the_results_numbers(mc70, result):
    holdout = holdout_validation(mc70, result.samples, train=60)
    data = report_data(result, holdout=holdout)
    text = render_markdown(data)
    std_q2 = result.std[0] * 1e3
    assert f"| joint2 | mrad | 0.000000 | {result.parameters[0] * 1e3:.6f} |" in text
    assert f"{std_q2:.4g}" in text
    assert f"| updated | {holdout.after.rms:.4f} |" in text
    assert len(data["residuals"]["updated_mm"]) == result.samples_used


def test_text_histogram_counts_every_value():
    values = np.random.default_rng(0).normal(0, 1, 500)
    lines = text_histogram(values, bins=10)
    assert len(lines) == 10
    assert sum(int(line.split("mm")[1].split()[0]) for line in lines) == 500


def test_cli_report_with_truth_writes_validation_figures(tmp_path, capsys):
    out = tmp_path / "report.md"
    status = main(["report", EXAMPLE, "--profile", PROFILE, "--out", str(out), "--truth", str(EXAMPLE_TRUTH),
                   "--holdout", "0.4", "--sizes", "20", "--repeats", "3", "--bootstrap", "10"])
    assert status == 0
    data = json.loads(out.with_suffix(".json").read_text())
    assert data["accuracy"]["iso9283_after"]["ap_max_mm"] * 10 < data["accuracy"]["iso9283_before"]["ap_max_mm"]
    assert abs(data["gauge_block"]["after"]["error_mm"]) < 0.05
    assert data["holdout"]["validation_after"]["rms_mm"] < 0.01
    text = out.read_text()
    assert "## Accuracy on the simulated cell (ISO 9283" in text and "## Gauge block (seed 9.3)" in text
    assert "report written to" in capsys.readouterr().out


def test_cli_report_truth_of_another_cell_is_one_line(tmp_path, capsys):
    truth = tmp_path / "t.json"
    truth.write_text(json.dumps({"encoder_zero_counts": [0] * 6, "sensor_origin": [0, 0, 0],
                                 "sensor_phi": [0, 0], "n_tildes": [[0, 0, 1], [0, 1, 0]]}))
    assert main(["report", EXAMPLE, "--profile", PROFILE, "--out", str(tmp_path / "r.md"), "--truth", str(truth),
                 "--no-subsets"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"planecal report: {truth}: planes: the truth has 2 plane(s), the profile has 1"
    truth.write_text('{"encoder_zero_counts": [1, 2]}')
    assert main(["report", EXAMPLE, "--profile", PROFILE, "--out", str(tmp_path / "r.md"), "--truth",
                 str(truth)]) == 2
    assert "encoder_zero_counts: expected an array of 6 numbers" in capsys.readouterr().err


def test_cli_report_unwritable_output_is_one_line(tmp_path, capsys):
    assert main(["report", EXAMPLE, "--profile", PROFILE, "--out", str(tmp_path / "no" / "r.md"),
                 "--no-subsets"]) == 2
    err = capsys.readouterr().err.strip()
    assert "cannot write report" in err and "\n" not in err


@pytest.mark.parametrize("rows,reason", [
    # One pose read 120 times "converged" with a std of 8e-13 mrad, reported as counts to enter.
    (lambda data: [data[0]] * 120, "119 of the 120 samples in use repeat another row exactly"),
    (lambda data: data[:12], "12 samples for 12 free parameters"),
])
def test_cli_report_of_a_result_not_accepted_says_so_and_exits_1(tmp_path, capsys, rows, reason):
    lines = EXAMPLE_SAMPLES.read_text().splitlines()
    data = [line for line in lines if line[:1].isdigit()]
    samples = tmp_path / "s.txt"
    samples.write_text("\n".join([lines[0], *rows(data)]) + "\n")
    out = tmp_path / "r.md"
    assert main(["report", str(samples), "--profile", PROFILE, "--out", str(out), "--no-subsets"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith(f"planecal report: result not accepted: {reason}")
    assert err[-1].endswith("; the report says why")
    text = out.read_text()  # written all the same: it shows why
    assert "## Zero references to enter into the controller" not in text
    assert "## Zero references: do NOT enter them into the controller" in text
    assert "- quality: failed\n" in text and f"\n- {reason}" in text
    saved = json.loads(out.with_suffix(".json").read_text())["calibration"]
    assert not saved["success"] and saved["quality"]["status"] == "failed"


def test_the_report_of_an_accepted_result_gives_its_quality(tmp_path, capsys):
    out = tmp_path / "r.md"
    assert main(["report", EXAMPLE, "--profile", PROFILE, "--out", str(out), "--no-subsets"]) == 0
    assert "planecal report" not in capsys.readouterr().err
    assert "- quality: ok\n\n## Zero references to enter into the controller" in out.read_text()
