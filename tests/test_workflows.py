"""The workflows as the command line runs them: `planecal_core.cli.main` and the workflow API give one answer."""

import dataclasses
import json
import re
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from planecal_core.cli import main
from planecal_core.errors import InputError
from planecal_core.hal import CellSpec
from planecal_core.profile import load_profile
from planecal_core.sampling import PlanTarget, SampleRow
from planecal_core.solver import SolverOptions
from planecal_core.truth import load_truth
from planecal_core.workflows import (
    SAFETY,
    AnalyzeRequest,
    CalibrateRequest,
    PoseRequest,
    ReportRequest,
    SamplingRequest,
    SessionEventKind,
    SessionPhase,
    SolverOverrides,
    SubsetSpec,
    analyze,
    build_report,
    calibrate_file,
    check_sampling,
    choose_subset_sizes,
    open_profile,
    options,
    plate_tallies,
    save_calibrated_profile,
    start_sampling,
    write_report,
)
from planecal_core.workflows import sampling as sampling_workflow

ROOT = Path(__file__).resolve().parents[1]
PROFILE = ROOT / "profiles" / "nachi_mc70.toml"
SAMPLES = ROOT / "examples" / "mc70_samples.txt"
TRUTH = ROOT / "examples" / "mc70_truth.json"
FAST = 0.001


def without_date(data):
    """A report's data without the time it was made."""
    return {k: v for k, v in data.items() if k != "generated"}


# -- calibrate -----------------------------------------------------------------------------------------------


def test_calibrate_cli_json_is_the_workflows_outcome_and_recovers_the_truth(mc70, capsys):
    assert main(["calibrate", str(SAMPLES), "--profile", str(PROFILE), "--json", "--max-iterations", "30"]) == 0
    printed = json.loads(capsys.readouterr().out)
    outcome = calibrate_file(CalibrateRequest(mc70, SAMPLES, overrides=SolverOverrides(max_iterations=30)))
    assert outcome.result.options == SolverOptions(max_iterations=30)
    assert printed == json.loads(json.dumps(outcome.to_dict()))
    truth = load_truth(TRUTH).encoder_zero
    joints = [j - 1 for j in outcome.result.joints]
    error = np.abs(outcome.result.encoder_zero - truth)[joints]
    assert np.all(error < 3 * outcome.result.encoder_zero_std[joints]), error


def test_saving_makes_a_missing_folder_only_when_asked(mc70, tmp_path):
    outcome = calibrate_file(CalibrateRequest(mc70, SAMPLES))
    target = tmp_path / "fresh" / "config" / "calibrated.toml"
    with pytest.raises(InputError, match=f"folder {re.escape(str(target.parent))} does not exist"):
        save_calibrated_profile(outcome, target)
    assert not target.parent.exists()
    assert save_calibrated_profile(outcome, target, create_folder=True) is None
    np.testing.assert_allclose(load_profile(target).zero, outcome.result.encoder_zero)
    (tmp_path / "a-file").write_text("")
    with pytest.raises(InputError, match="cannot make folder .*a-file"):
        save_calibrated_profile(outcome, tmp_path / "a-file" / "calibrated.toml", create_folder=True)


def test_plate_tallies_count_samples_and_bad_reads_and_warn_beyond_a_fifth():
    targets = [PlanTarget(np.zeros(6, np.int64), np.zeros(6, np.int64), np.zeros(6), plane=k) for k in (0, 1, 2)
               for _ in range(5)]
    plan = SimpleNamespace(targets=[PlanTarget(np.zeros(6, np.int64), np.zeros(6, np.int64), np.zeros(6)), *targets])
    bad = {(1, 0), (2, 0), (2, 1)}  # (plate, n): one of 5 on plate 1 (a fifth: no warning), two on plate 2
    rows = [SampleRow(i, np.zeros(6, np.int64), None if (plate, n) in bad else 80.0, plate)
            for i, (plate, n) in enumerate(((p, n) for p in (1, 2, 3) for n in range(4)), 1)]
    tallies = plate_tallies(plan, rows)
    assert [(t.plate, t.planned, t.samples, t.bad_reads, t.lossy) for t in tallies] == [
        (1, 5, 3, 1, False), (2, 5, 2, 2, True), (3, 5, 4, 0, False)]
    assert [t.warning() for t in tallies] == [
        "", "plate 2: 2 of its 5 poses bad reads (more than 20%): check the laser's range there", ""]


def test_solver_overrides_are_the_solver_options_by_name():
    assert [f.name for f in dataclasses.fields(SolverOverrides)] == [f.name for f in dataclasses.fields(SolverOptions)]
    base = SolverOptions(max_iterations=7, improvement_limit=1e-8, outlier_sigma=3.5, eliminate_outliers=True)
    assert SolverOverrides().apply(base) == base
    assert SolverOverrides(max_iterations=2).apply(base) == dataclasses.replace(base, max_iterations=2)
    # The Optimize screen's one outlier control: 0 is off and keeps the profile's sigma.
    assert SolverOverrides.with_threshold(0.0).apply(base) == dataclasses.replace(base, eliminate_outliers=False)
    assert SolverOverrides.with_threshold(2.5, 1e-9, 9).apply(base) == SolverOptions(9, 1e-9, 2.5, True)


def test_open_profile_takes_a_packaged_name_or_a_path(monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)
    assert open_profile("nachi_mc70").name == open_profile(PROFILE).name == "NACHI MC70"
    with pytest.raises(InputError, match="profile 'nachi': no such file"):
        open_profile("nachi")


# -- options: one parser, one message, both front ends --------------------------------------------------------


@pytest.mark.parametrize("argv, parser, text", [
    (["calibrate", str(SAMPLES), "--max-iterations", "2.5"], options.max_iterations, "2.5"),
    (["calibrate", str(SAMPLES), "--improvement-limit", "-1"], options.improvement_limit, "-1"),
    (["analyze", str(SAMPLES), "--sizes", "ten"], options.subset_sizes, "ten"),
    (["analyze", str(SAMPLES), "--repeats", "0"], options.repeats, "0"),
    (["report", str(SAMPLES), "--out", "r.md", "--holdout", "1.5"], options.holdout_share, "1.5"),
    (["sample", "--out", "x.txt", "--count", "0"], options.samples_per_plane, "0"),
    (["sample", "--out", "x.txt", "--count", "3", "--fixed-distance", "-3"], options.fixed_distance_mm, "-3"),
    (["sample", "--out", "x.txt", "--count", "3", "--seed", "-1"], options.seed, "-1"),
    (["tui", "--sim", "x"], options.seed, "x"),
])
def test_an_option_says_what_its_parser_says(argv, parser, text, capsys):
    with pytest.raises(options.OptionError) as parsed:
        parser(text)
    with pytest.raises(SystemExit) as exit_info:
        main([*argv, "--profile", str(PROFILE)])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.endswith(f": {parsed.value}")
    assert str(parsed.value).startswith("expected ") and str(parsed.value).endswith(f", got {text!r}")


def test_subset_sizes_auto_and_lists():
    assert options.subset_sizes("auto") is None
    assert options.subset_sizes("20, 40") == (20, 40)
    with pytest.raises(options.OptionError, match="expected positive subset sizes, got '0,20'"):
        options.subset_sizes("0,20")


# -- analyze --------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("pool, n_params", [(120, 12), (37, 12), (500, 12), (15, 12), (200, 20)])
def test_chosen_subset_sizes_are_few_evenly_spread_and_below_the_pool(pool, n_params):
    sizes = choose_subset_sizes(pool, n_params)
    assert 1 <= len(sizes) <= 4
    assert list(sizes) == sorted(set(sizes))
    assert n_params < sizes[0] and sizes[-1] < pool
    steps = np.diff(sizes)
    assert not len(steps) or steps.max() - steps.min() <= 1


def test_no_subset_of_a_pool_barely_larger_than_the_parameters_can_determine_them():
    assert choose_subset_sizes(14, 12) == ()


def test_analyze_chooses_sizes_from_the_pool_and_its_intervals_hold_the_truth(mc70, capsys):
    assert main(["analyze", str(SAMPLES), "--profile", str(PROFILE), "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    analysis = analyze(AnalyzeRequest(CalibrateRequest(mc70, SAMPLES)))
    assert printed == json.loads(json.dumps(analysis.to_dict()))
    pool = analysis.subsets.pool_size
    assert pool == 120
    sizes = [s["size"] for s in printed["subsets"]["sizes"]]
    assert sizes == list(choose_subset_sizes(pool, 12)) == [24, 48, 72, 96]
    for size in printed["subsets"]["sizes"]:
        assert all(p["std"] > 0 for p in size["parameters"] if p["kind"] == "joint_offset")
    truth = load_truth(TRUTH).encoder_zero
    for joint in printed["subsets"]["bootstrap"]["joints"]:
        assert joint["zero_counts_low"] < truth[joint["joint"] - 1] < joint["zero_counts_high"], joint


def test_analyze_text_is_what_the_command_prints(mc70, capsys):
    assert main(["analyze", str(SAMPLES), "--profile", str(PROFILE), "--sizes", "20,40", "--repeats", "3",
                 "--bootstrap", "10"]) == 0
    out = capsys.readouterr()
    analysis = analyze(AnalyzeRequest(CalibrateRequest(mc70, SAMPLES), SubsetSpec((20, 40), 3, 10)))
    assert out.out == analysis.text() + "\n"
    assert out.err == "".join(f"warning: {w}\n" for w in analysis.warnings)


def test_a_pool_that_cannot_be_fitted_is_a_fit_error_with_status_1(tmp_path, capsys):
    lines = SAMPLES.read_text().splitlines()
    data = [i for i, line in enumerate(lines) if line[:1].isdigit()]
    few = tmp_path / "few.txt"
    few.write_text("\n".join(lines[: data[9] + 1]) + "\n")
    assert main(["analyze", str(few), "--profile", str(PROFILE)]) == 1
    assert capsys.readouterr().err == ("planecal analyze: 10 samples cannot determine 12 parameters; take more "
                                       "samples\n")


# -- report ---------------------------------------------------------------------------------------------------


def test_report_cli_writes_the_workflows_report(mc70, tmp_path, capsys):
    argv = ["report", str(SAMPLES), "--profile", str(PROFILE), "--out", str(tmp_path / "cli.md"), "--truth",
            str(TRUTH), "--holdout", "0.3", "--sizes", "20,40", "--repeats", "3", "--bootstrap", "10"]
    assert main(argv) == 0
    assert capsys.readouterr().out == f"report written to {tmp_path / 'cli.md'} and {tmp_path / 'cli.json'}\n"
    request = ReportRequest(CalibrateRequest(mc70, SAMPLES), SubsetSpec((20, 40), 3, 10), 0.3, load_truth(TRUTH))
    report = build_report(request)
    assert write_report(report, tmp_path / "api.md") == (tmp_path / "api.md", tmp_path / "api.json")
    cli = json.loads((tmp_path / "cli.json").read_text())
    api = json.loads((tmp_path / "api.json").read_text())
    assert without_date(cli) == without_date(api)
    for section in ("subsets", "holdout", "accuracy", "gauge_block"):
        assert cli[section] is not None, section
    # The calibration made the cell more accurate, as measured on its truth.
    assert cli["accuracy"]["iso9283_after"]["ap_max_mm"] * 10 < cli["accuracy"]["iso9283_before"]["ap_max_mm"]
    assert abs(cli["gauge_block"]["after"]["error_mm"]) < abs(cli["gauge_block"]["before"]["error_mm"])
    assert cli["holdout"]["validation_after"]["rms_mm"] < cli["holdout"]["validation_before"]["rms_mm"]


def test_report_sizes_left_to_the_workflow_stay_below_the_pool(mc70):
    report = build_report(ReportRequest(CalibrateRequest(mc70, SAMPLES), SubsetSpec(repeats=3, bootstrap=0)))
    sizes = [row.size for row in report.subsets.rows]
    assert sizes == list(choose_subset_sizes(120, 12))
    assert all(row.std[0] > 0 for row in report.subsets.rows)


def test_report_of_another_calibration_is_refused(mc70):
    request = CalibrateRequest(mc70, SAMPLES)
    other = calibrate_file(CalibrateRequest(mc70, SAMPLES))
    with pytest.raises(ValueError, match="another request"):
        build_report(ReportRequest(request, None), calibrated=other)


# -- sample ---------------------------------------------------------------------------------------------------


def sim_request(profile, out, count, seed=5, **poses):
    return SamplingRequest(profile, CellSpec.parse(f"sim:{seed}"), out, PoseRequest(count, seed=seed, **poses),
                           period=FAST, reply_timeout=1.0)


def follow(session, timeout=120):
    """Every event of `session` until it ends."""
    events = []
    assert session.join(timeout), "the session did not end"
    while not session.events.empty():
        events.append(session.events.get_nowait())
    return events


def test_a_sampling_session_runs_the_sequence_and_its_samples_recover_the_truth(mc70, tmp_path):
    out = tmp_path / "run.txt"
    # 20 readings per sample instead of 100: a quicker run, as noisy as the simulated laser.
    fast = dataclasses.replace(mc70, sampling=dataclasses.replace(mc70.sampling, buffer_size=20))
    session = start_sampling(sim_request(fast, out, 30))
    events = follow(session)
    kinds = [(e.kind, e.phase) for e in events if e.kind is not SessionEventKind.SAMPLE]
    assert kinds == [
        (SessionEventKind.NOTICE, SessionPhase.OPENING),
        (SessionEventKind.PHASE, SessionPhase.CALIBRATION),
        (SessionEventKind.MOVED, SessionPhase.CALIBRATION),
        (SessionEventKind.PHASE, SessionPhase.BIAS),
        (SessionEventKind.PHASE, SessionPhase.PLANNING),
        (SessionEventKind.NOTICE, SessionPhase.PLANNING),
        (SessionEventKind.PHASE, SessionPhase.SAMPLING),
        (SessionEventKind.MOVED, SessionPhase.SAMPLING),
        (SessionEventKind.FINISHED, SessionPhase.FINISHED),
    ]
    assert events[0].text == SAFETY
    rows = [e.row for e in events if e.kind is SessionEventKind.SAMPLE]
    outcome = session.outcome()
    assert outcome.error is None and outcome.sampled and not outcome.stopped
    assert outcome.samples + outcome.bad_reads == len(rows) == 30
    assert session.cell.closed
    # The file the session wrote calibrates to the simulated cell's hidden truth.
    calibrated = calibrate_file(CalibrateRequest(mc70, out)).result
    truth = sampling_workflow.simulated_truth(session.cell)
    assert truth is not None
    joints = [j - 1 for j in calibrated.joints]
    error = np.abs(calibrated.encoder_zero - truth.encoder_zero)[joints]
    assert np.all(error < 3 * calibrated.encoder_zero_std[joints]), (error, calibrated.encoder_zero_std[joints])


def test_a_bad_request_is_refused_before_the_cell_opens(mc70, mc70_3planes, tmp_path, monkeypatch):
    def no_cell(*args, **kwargs):
        raise AssertionError("the cell was opened")

    monkeypatch.setattr(sampling_workflow, "open_cell", no_cell)
    taken = tmp_path / "taken.txt"
    taken.write_text("q1 q2 q3 q4 q5 q6 Dm\n")
    taken.write_text(taken.read_text() + "8388608 8388608 8388608 8388608 8388608 8388608 80.0\n")
    with pytest.raises(InputError, match="taken.txt: file exists"):
        start_sampling(sim_request(mc70, taken, 3))
    with pytest.raises(InputError, match="planes: expected 'all' or distinct plane numbers from 1 to 3, got '4'"):
        start_sampling(sim_request(mc70_3planes, tmp_path / "new.txt", 3, planes="4"))
    check = check_sampling(dataclasses.replace(sim_request(mc70, taken, 1), resume=True))
    assert check.skip == 1 and check.complete


def test_a_stopped_session_stops_the_robot_and_closes_the_cell(mc70, tmp_path):
    session = start_sampling(sim_request(mc70, tmp_path / "run.txt", 5))
    while session.snapshot().phase is SessionPhase.OPENING:
        assert not session.join(0.01)
    session.stop()
    follow(session, timeout=30)
    outcome = session.outcome()
    assert outcome.stopped and outcome.error is None and not outcome.sampled
    assert session.cell.closed and not session.cell.motion.moving


def test_sample_cli_prints_the_sessions_notices(mc70, tmp_path, capsys):
    out = tmp_path / "cli.txt"
    assert main(["sample", "--profile", str(PROFILE), "--count", "3", "--sim", "5", "--seed", "5", "--cycle-ms",
                 "1", "--out", str(out)]) == 0
    err = capsys.readouterr().err.splitlines()
    assert err[0] == SAFETY
    assert err[1].startswith("3 poses, ") and "mm off the nominal model at the calibration position" in err[1]
    assert err[2] == f"3 samples and 0 bad reads written to {out}; 0 poses rejected by the collision check"
    assert main(["sample", "--profile", str(PROFILE), "--count", "3", "--sim", "5", "--cycle-ms", "1", "--out",
                 str(out), "--resume"]) == 0
    assert capsys.readouterr().err == f"{out}: already holds 3 samples; nothing to do\n"
