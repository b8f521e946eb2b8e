"""The step generator (seed 7.1.2, eq. 7.1 and 7.2) and the stable laser read (7.1.3)."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from planecal_core.sampling import ReadReason, stable_read, step_rows, via_point_count, with_dwell

counts = st.lists(st.integers(-200_000, 200_000), min_size=6, max_size=6)


def test_seed_example_path_matrix():
    rows = step_rows(np.zeros(6, int), [300, 300, 300, -300, -300, 0])
    expected = np.array([[50, 50, 50, -50, -50, 0]]) * np.arange(1, 7)[:, None]
    assert np.array_equal(rows, expected)


@settings(max_examples=300, deadline=None)
@given(counts, counts)
def test_steps_never_exceed_the_limit_and_end_on_target(start, target):
    rows = step_rows(start, target)
    path = np.vstack([start, rows])
    assert np.all(np.abs(np.diff(path, axis=0)) <= 50)
    assert len(rows) == via_point_count(start, target)
    if len(rows):
        assert np.array_equal(rows[-1], target)
    else:
        assert start == target


@given(counts)
def test_slowest_joint_sets_the_via_point_count(target):
    rows = step_rows(np.zeros(6, int), target)
    slowest = int(np.argmax(np.abs(target)))
    assert len(rows) == -(-abs(target[slowest]) // 50)


def test_dwell_repeats_the_last_row_five_times():
    rows = with_dwell(step_rows([0] * 6, [120, 0, 0, 0, 0, 0]), [120, 0, 0, 0, 0, 0])
    assert rows.shape == (8, 6)
    assert np.all(rows[-6:, 0] == 120)


def test_stable_read_accepts_under_the_spread():
    rng = np.random.default_rng(1)
    result = stable_read(lambda: 80.0 + rng.normal(0, 0.002), period=0.0)
    assert result.reason is ReadReason.STABLE and result.reads == 100
    assert abs(result.distance_mm - 80.0) < 0.001 and result.spread_mm < 0.005


def test_stable_read_waits_for_a_drifting_reading_to_settle():
    values = iter(np.concatenate([np.linspace(70, 80, 300), np.full(200, 80.0)]))
    result = stable_read(lambda: float(next(values)), period=0.0)
    assert result.reason is ReadReason.STABLE and result.reads > 300
    assert abs(result.distance_mm - 80.0) < 0.001


def test_400_out_of_range_reads_in_a_row_are_a_bad_read():
    calls = []

    def read():
        calls.append(1)
        return 80.0 if len(calls) == 200 else None

    result = stable_read(read, period=0.0)
    assert result.bad and result.reason is ReadReason.OUT_OF_RANGE
    assert result.reads == 200 + 400
