"""The order of given poses that keeps the robot moving least."""

import numpy as np

from planecal_core.sampling.ordering import move_cycles, order_poses, travel_cycles
from planecal_core.sampling.steps import step_rows, via_point_count


def test_a_move_takes_the_step_generators_cycles():
    rng = np.random.default_rng(3)
    a = rng.integers(-40_000, 40_000, size=(7, 6))
    b = rng.integers(-40_000, 40_000, size=(5, 6))
    cycles = move_cycles(a, b)
    assert cycles.shape == (7, 5)
    for i in range(7):
        for j in range(5):
            assert cycles[i, j] == via_point_count(a[i], b[j]) == len(step_rows(a[i], b[j]))
    order = rng.permutation(5)
    assert travel_cycles(a[0], b, order) == cycles[0, order[0]] + sum(
        move_cycles(b[order[k]][None], b[order[k + 1]][None])[0, 0] for k in range(4))


def test_poses_along_one_joint_are_visited_in_a_sweep_from_the_nearer_end():
    rng = np.random.default_rng(5)
    line = np.zeros((12, 6), dtype=np.int64)
    line[:, 2] = np.arange(12) * 1_000 + 500
    shuffled = rng.permutation(12)
    order = order_poses(np.zeros(6, dtype=np.int64), line[shuffled])
    np.testing.assert_array_equal(line[shuffled][order][:, 2], line[:, 2])
    assert travel_cycles(np.zeros(6), line[shuffled], order) == 11_500 // 50


def test_the_order_is_a_permutation_no_single_reversal_can_shorten():
    rng = np.random.default_rng(8)
    start = np.zeros(6, dtype=np.int64)
    counts = rng.integers(-100_000, 100_000, size=(40, 6))
    order = order_poses(start, counts)
    assert sorted(order) == list(range(40))
    best = travel_cycles(start, counts, order)
    assert best < travel_cycles(start, counts) / 1.5
    for i in range(40):
        for j in range(i + 1, 40):
            reversed_ = order.copy()
            reversed_[i:j + 1] = reversed_[i:j + 1][::-1]
            assert travel_cycles(start, counts, reversed_) >= best


def test_few_poses():
    assert order_poses(np.zeros(6), np.zeros((0, 6))).tolist() == []
    assert order_poses(np.zeros(6), np.ones((1, 6))).tolist() == [0]
    assert travel_cycles(np.zeros(6), np.zeros((0, 6))) == 0
