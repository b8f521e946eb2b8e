"""Subset analysis (seed 9.3) and `planecal analyze`."""

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from planecal_core import calibrate
from planecal_core.analysis import subset_analysis
from planecal_core.calibration import solver_options
from planecal_core.cli import main
from planecal_core.solver import SolverOptions
from tests.support.paths import EXAMPLE_SAMPLES, MC70
from tests.support.synthetic import make_samples, make_truth, write_samples

EXAMPLE, PROFILE = str(EXAMPLE_SAMPLES), str(MC70)


@pytest.fixture(scope="module")
def pool(mc70):
    rng = np.random.default_rng(11)
    truth = make_truth(mc70, rng)
    return truth, make_samples(mc70, truth, rng, 750)


@pytest.fixture(scope="module")
def analysis(mc70, pool):
    return subset_analysis(mc70, pool[1], sizes=(30, 50, 100, 150), repeats=40, rng=np.random.default_rng(4),
                           bootstrap=100)


def test_subset_spread_agrees_with_the_covariance_prediction_at_50_and_above(analysis):
    for size in (50, 100, 150):
        row = analysis.row(size)
        assert row.fits == 40
        ratio = row.std[:4] / row.predicted_std[:4]
        assert np.all((ratio > 1 / 1.5) & (ratio < 1.5)), (size, ratio)


def test_spread_shrinks_as_the_subsets_grow(analysis):
    sizes, stds, predicted = analysis.joint_spread_by_size()
    assert sizes.tolist() == [30, 50, 100, 150] and stds.shape == predicted.shape == (4, 4)
    assert np.all(stds[0] > stds[-1] * 1.5)
    # 30 samples against 12 parameters: the spread is well above 1/sqrt(n) of the pool's.
    small = analysis.row(30)
    assert np.all(small.std[:4] > analysis.pool_std[:4] * np.sqrt(analysis.pool_size / 30))


def test_subset_means_are_the_true_offsets(mc70, analysis, pool):
    truth, _ = pool
    for size in (50, 100, 150):
        row = analysis.row(size)
        error = row.mean[:4] - truth.offsets(mc70)[1:5]
        # mean of 40 overlapping fits: within 4 of its standard errors
        assert np.all(np.abs(error) < 4 * row.std[:4] / np.sqrt(40) + 3 * analysis.pool_std[:4]), size
        assert np.all(row.min <= row.mean) and np.all(row.mean <= row.max)


def test_bootstrap_interval_matches_the_covariance(mc70, analysis, pool):
    truth, _ = pool
    b = analysis.bootstrap
    assert b.joints == (2, 3, 4, 5) and b.resamples == 100
    ratio = b.std / analysis.pool_std[:4]
    assert np.all((ratio > 1 / 1.5) & (ratio < 1.5)), ratio
    centre = analysis.pool_corrections[:4]
    assert np.all((b.low < centre) & (centre < b.high))
    assert np.all(np.abs(truth.offsets(mc70)[1:5] - centre) < 4 * analysis.pool_std[:4])
    gains = mc70.gain[1:5]
    np.testing.assert_allclose(np.sort([mc70.zero[1:5] - gains * b.low, mc70.zero[1:5] - gains * b.high], axis=0),
                               [b.low_counts, b.high_counts])


def test_subset_fit_from_the_pool_solution_equals_a_fresh_calibration(mc70, pool):
    samples = pool[1].subset(np.arange(300))
    analysis = subset_analysis(mc70, samples, sizes=(50,), repeats=2, rng=np.random.default_rng(9))
    draw = np.random.default_rng(9)
    no_outliers = dataclasses.replace(solver_options(mc70), eliminate_outliers=False)
    fresh = [calibrate(mc70, samples.subset(draw.choice(300, 50, replace=False)), options=no_outliers)
             for _ in range(2)]
    assert all(f.success for f in fresh)
    mean = np.mean([f.corrections for f in fresh], axis=0)
    np.testing.assert_allclose(analysis.row(50).mean, mean, atol=1e-3 * fresh[0].std.min())


def test_large_share_of_the_pool_is_warned_and_oversized_skipped(mc70):
    from planecal_core import load_samples

    samples = load_samples(EXAMPLE, mc70)
    analysis = subset_analysis(mc70, samples, sizes=(20, 50, 500), repeats=3)
    assert [r.size for r in analysis.rows] == [20, 50]
    text = "\n".join(analysis.warnings)
    assert "subsets of 50 are 42% of the pool of 120 samples" in text
    assert "subsets of 20" not in text
    assert "subset size 500 is larger than the pool of 120 samples; skipped" in text
    data = analysis.to_dict()
    assert [s["size"] for s in data["sizes"]] == [20, 50]
    assert data["sizes"][0]["parameters"][0]["name"] == "joint2"
    kinds = [p["kind"] for p in data["sizes"][0]["parameters"]]
    assert kinds[3:6] == ["joint_offset", "sensor_origin", "sensor_origin"]


def test_subset_fits_use_the_pools_solver_options_without_outlier_elimination(mc70, monkeypatch):
    from planecal_core import load_samples
    from planecal_core.analysis import subsets

    samples = load_samples(EXAMPLE, mc70)
    result = calibrate(mc70, samples, options=SolverOptions(max_iterations=7, improvement_limit=1e-9))
    seen = []

    def identify(*args):
        seen.append(args[-1])
        return real(*args)

    real = subsets.identify
    monkeypatch.setattr(subsets, "identify", identify)
    subset_analysis(mc70, samples, sizes=(20,), repeats=2, bootstrap=2, result=result)
    assert seen == [SolverOptions(7, 1e-9, 4.0, False)] * 4


def test_cli_analyze_json(tmp_path, mc70, pool, capsys):
    _, samples = pool
    path = write_samples(tmp_path / "pool.txt", samples.subset(np.arange(400)))
    status = main(["analyze", str(path), "--profile", PROFILE, "--sizes", "30,60",
                   "--repeats", "5", "--bootstrap", "20", "--json"])
    assert status == 0
    data = json.loads(capsys.readouterr().out)
    assert [s["size"] for s in data["subsets"]["sizes"]] == [30, 60]
    assert data["subsets"]["pool_size"] == 400
    assert len(data["subsets"]["bootstrap"]["joints"]) == 4
    assert [j["joint"] for j in data["identifiability"]["joints"]] == [2, 3, 4, 5]
    assert data["identifiability"]["recommendations"]


def test_cli_analyze_tables(capsys):
    status = main(["analyze", EXAMPLE, "--profile", PROFILE, "--sizes", "20", "--repeats", "3",
                   "--bootstrap", "10"])
    out = capsys.readouterr()
    assert status == 0
    assert "pred. std" in out.out and "bootstrap 95% intervals" in out.out and "recommendation:" in out.out


@pytest.mark.parametrize("args, message", [
    (["--sizes", "30,x"], "argument --sizes: expected subset sizes like 30,50,100,150, got '30,x'"),
    (["--sizes", "0"], "argument --sizes: expected positive subset sizes"),
    (["--repeats", "0"], "argument --repeats: expected a positive integer"),
])
def test_cli_analyze_bad_arguments(args, message, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["analyze", EXAMPLE, "--profile", PROFILE, *args])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1


def test_cli_analyze_missing_file_is_one_line(tmp_path, capsys):
    missing = tmp_path / "nope.txt"
    assert main(["analyze", str(missing), "--profile", PROFILE]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"planecal analyze: {missing}: cannot read sample file") and "\n" not in err


def test_progress_counts_every_calibration(mc70):
    from planecal_core import load_samples

    calls = []
    subset_analysis(mc70, load_samples(EXAMPLE, mc70), sizes=(20, 500, 30), repeats=3, bootstrap=4,
                    progress=lambda done, total: calls.append((done, total)))
    assert calls == [(k, 10) for k in range(1, 11)]


def test_cli_analyze_json_of_a_pool_without_degrees_of_freedom_is_strict_json(tmp_path, capsys):
    # 12 samples for 12 parameters: no noise estimate, no predicted std. They were NaN: not JSON.
    lines = Path(EXAMPLE).read_text().splitlines()
    path = tmp_path / "twelve.txt"
    path.write_text("\n".join([lines[0], *[line for line in lines if line[:1].isdigit()][:12]]) + "\n")
    assert main(["analyze", str(path), "--profile", PROFILE, "--sizes", "20", "--repeats", "3", "--bootstrap", "0",
                 "--json"]) == 0

    def not_json(constant):
        raise AssertionError(f"the JSON holds {constant}")

    data = json.loads(capsys.readouterr().out, parse_constant=not_json)
    assert data["identifiability"]["noise_mm"] is None
