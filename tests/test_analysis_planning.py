"""Planned poses against random ones, and one plane against three."""

import dataclasses
import json
from contextlib import nullcontext

import numpy as np
import pytest

from planecal_core import Plate
from planecal_core.analysis import identifiability
from planecal_core.analysis.planning import compare_designs, plan_poses, simulated_spread
from planecal_core.cli import main
from planecal_core.errors import InputError
from planecal_core.samples import load_poses
from planecal_core.sampling import PlanKind, RobotPosition, calibration_counts, plan_path
from planecal_core.truth import save_truth
from tests.support.paths import MC70
from tests.support.synthetic import make_samples, make_truth, write_samples

LASER_NOISE = 2e-6


def plate(point, normal, x_axis):
    n = np.array(normal, float)
    return Plate(n / np.linalg.norm(n), np.array(point, float), "", np.array(x_axis, float), np.array([0.35, 0.25]))


def three_near_plates(mc70):
    """The tilted plate and two low plates near the base, where joint 1 turns more over a plate."""
    return dataclasses.replace(mc70, planes=[
        mc70.planes[0], plate([0.3, -0.95, 0.35], [0, 0, 1], [1, 0, 0]), plate([1.1, -0.2, 0.35], [0, 0, 1], [0, 1, 0]),
    ])


def pool(profile, seed, n):
    rng = np.random.default_rng(seed)
    truth = make_truth(profile, rng)
    samples = make_samples(profile, truth, rng, n, cone_deg=40.0)
    return truth, samples


@pytest.fixture(scope="module")
def one_plane_pool(mc70):
    return pool(mc70, 41, 500)


def test_planned_poses_give_smaller_predicted_and_simulated_spread(mc70, one_plane_pool):
    ground, candidates = one_plane_pool
    c = compare_designs(mc70, ground, candidates.counts, candidates.planes, 50, repeats=30,
                        rng=np.random.default_rng(1), laser_noise=LASER_NOISE)
    assert c.joints == (2, 3, 4, 5)
    assert np.all(c.predicted_planned < c.predicted_random)
    assert np.mean(c.predicted_planned / c.predicted_random) < 0.8
    # Joint 2, the worst determined, gains most; every joint's simulated spread shrinks on average.
    assert c.simulated_planned[0] < 0.6 * c.simulated_random[0]
    assert np.mean(c.simulated_planned / c.simulated_random) < 0.85
    # The prediction is what the simulation shows.
    ratio = c.simulated_planned / c.predicted_planned
    assert np.all((ratio > 1 / 1.5) & (ratio < 1.5)), ratio


def test_plan_is_greedy_d_optimal_and_picks_distinct_candidates(mc70, one_plane_pool):
    _, candidates = one_plane_pool
    plan = plan_poses(mc70, candidates.counts, candidates.planes, 40, criterion="d")
    assert len(set(plan.index.tolist())) == 40
    random = [identifiability(mc70, candidates.counts[i], candidates.planes[i]).o1
              for i in (np.random.default_rng(k).choice(500, 40, replace=False) for k in range(10))]
    assert plan.identifiability.o1 > max(random)
    np.testing.assert_array_equal(plan.counts, candidates.counts[plan.index])


def test_three_planes_give_a_smaller_spread_of_joint_2_than_one(mc70):
    three = three_near_plates(mc70)
    ground1, pool1 = pool(mc70, 42, 240)
    ground3, pool3 = pool(three, 43, 240)
    rng = np.random.default_rng(2)
    n, repeats = 60, 30
    spread1 = simulated_spread(mc70, ground1, pool1.counts, pool1.planes, lambda: rng.choice(240, n, replace=False),
                               repeats, rng, LASER_NOISE)
    spread3 = simulated_spread(three, ground3, pool3.counts, pool3.planes, lambda: rng.choice(240, n, replace=False),
                               repeats, rng, LASER_NOISE)
    predicted1 = identifiability(mc70, pool1.counts, pool1.planes, noise=LASER_NOISE).joint(2).std_rad
    predicted3 = identifiability(three, pool3.counts, pool3.planes, noise=LASER_NOISE).joint(2).std_rad
    assert predicted3 < 0.8 * predicted1
    assert spread3[0] < 0.9 * spread1[0], (spread3, spread1)
    assert spread3[1] < spread1[1]  # joint 3 too


def test_bad_plans_are_clear_errors(mc70, one_plane_pool):
    _, candidates = one_plane_pool
    with pytest.raises(InputError, match="expected between 1 and 500 poses"):
        plan_poses(mc70, candidates.counts, candidates.planes, 501)
    with pytest.raises(InputError, match="10 poses cannot determine 12 parameters"):
        plan_poses(mc70, candidates.counts, candidates.planes, 10)
    with pytest.raises(InputError, match="expected a criterion of d, joints"):
        plan_poses(mc70, candidates.counts, candidates.planes, 20, criterion="e")


def test_cli_plan_writes_poses_that_load_back(tmp_path, mc70, one_plane_pool, capsys):
    ground, candidates = one_plane_pool
    path = write_samples(tmp_path / "pool.txt", candidates.subset(np.arange(200)))
    truth = tmp_path / "truth.json"
    save_truth(ground, truth)
    out = tmp_path / "poses.txt"
    status = main(["plan", str(path), "--profile", str(MC70), "--count", "30", "--out", str(out),
                   "--compare", str(truth), "--repeats", "5", "--json"])
    assert status == 0
    data = json.loads(capsys.readouterr().out)
    poses = load_poses(out, mc70)
    # Written in the visiting order: the robot moves least from the calibration position.
    picked = np.array(data["candidates"])
    assert sorted(data["order"]) == list(range(30))
    np.testing.assert_array_equal(poses.counts, candidates.counts[picked[data["order"]]])
    assert poses.planes.tolist() == [0] * 30 and data["comparison"]["n"] == 30
    times = data["robot_time_s"]
    assert times["ordered"] < 0.75 * times["picked"]
    # The time quoted is the one the sampling run plans for the file written, the poses whose straight
    # path hits the plate (this synthetic pool has some, in any order) left out as it leaves them out.
    start = RobotPosition(calibration_counts(mc70), np.zeros(6, dtype=np.int64))
    run = plan_path(mc70, start, PlanKind.POSES, poses=(poses.counts, poses.planes))
    assert run.duration_s == pytest.approx(times["ordered"])
    assert len(run.skipped) == data["skipped_in_order"] < 10 and len(run) + len(run.skipped) == 30
    (tmp_path / "bad.txt").write_text("q1 q2 q3 q4 q5 q6 plane\n1 2 3 4 5 6 2\n")
    assert main(["plan", str(tmp_path / "bad.txt"), "--profile", str(MC70), "--count", "3"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.endswith("bad.txt:2: column 7 (plane): expected a plane number 1 to 1, got '2'")


@pytest.mark.slow
def test_docs_figures_planned_against_random_on_three_layouts(mc70, mc70_3planes, capsys):
    """The tables of docs/analysis.md (run with -m slow -s to print them)."""
    layouts = {"one plate": mc70, "three plates (nachi_mc70_3planes)": mc70_3planes,
               "three plates, two low near the base": three_near_plates(mc70)}
    random_q2 = {}
    for name, profile in layouts.items():
        rng = np.random.default_rng(2024)
        truth = make_truth(profile, rng)
        candidates = make_samples(profile, truth, rng, 1000, cone_deg=40.0)
        for n in (50, 150):
            c = compare_designs(profile, truth, candidates.counts, candidates.planes, n, repeats=40,
                                rng=np.random.default_rng(1), laser_noise=LASER_NOISE)
            with capsys.disabled():
                print(f"\n## {name}, N = {n}\n" + "\n".join(c.lines()))
            assert np.all(c.predicted_planned < c.predicted_random)
            assert c.simulated_planned[0] * 1.5 < c.simulated_random[0]
            random_q2[name, n] = c.simulated_random[0]
    assert random_q2["three plates, two low near the base", 50] < random_q2["one plate", 50]


def test_a_plan_to_targets_takes_the_fewest_poses_that_meet_them(mc70, one_plane_pool):
    _, candidates = one_plane_pool
    targets = {2: 0.13e-3, 3: 0.045e-3}
    plan = plan_poses(mc70, candidates.counts, candidates.planes, 500, noise=LASER_NOISE * 10, targets=targets)
    assert plan.identifiability.joint(2).std_rad <= targets[2] and plan.identifiability.joint(3).std_rad <= targets[3]
    assert 50 < len(plan.index) < 250
    # One pose fewer of the same design misses a target.
    with pytest.raises(InputError, match=r"short of its target"):
        plan_poses(mc70, candidates.counts, candidates.planes, len(plan.index) - 1, noise=LASER_NOISE * 10,
                   targets=targets)
    # The weights steer the design to the joint the targets ask most of.
    unweighted = plan_poses(mc70, candidates.counts, candidates.planes, len(plan.index), noise=LASER_NOISE * 10)
    assert unweighted.identifiability.joint(3).std_rad > plan.identifiability.joint(3).std_rad
    with pytest.raises(InputError, match="a target for joint 1, which is not calibrated or not identifiable"):
        plan_poses(mc70, candidates.counts, candidates.planes, 100, targets={1: 1e-3})


def test_cli_plan_to_targets(tmp_path, mc70, one_plane_pool, capsys):
    _, candidates = one_plane_pool
    path = write_samples(tmp_path / "pool.txt", candidates)
    out = tmp_path / "poses.txt"
    argv = ["plan", str(path), "--profile", str(MC70), "--noise-mm", "0.02", "--json"]
    assert main([*argv, "--target-mrad", "2=0.13,3=0.045", "--out", str(out)]) == 0
    data = json.loads(capsys.readouterr().out)
    std = {p["joint"]: p["std_mrad"] for p in data["identifiability"]["joints"]}
    assert std[2] <= 0.13 and std[3] <= 0.045 and len(load_poses(out, mc70).counts) == data["count"] < 250
    for bad, where in ((["--target-mrad", "2=0"], "argument --target-mrad: expected joint=mrad pairs"),
                       (["--target-mrad", "2=0.1,2=0.2"], "argument --target-mrad: expected distinct joints"),
                       ([], "--count: give the number of poses to choose, or --target-mrad"),
                       (["--target-mrad", "2=0.001"], "--count 500: planning: 500 of the candidates determine")):
        with pytest.raises(SystemExit) if bad and "argument" in where else nullcontext():
            status = main([*argv, *bad])
            assert status == 2
        assert where in capsys.readouterr().err
