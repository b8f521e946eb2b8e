"""The tests' own synthetic data: readings under the truth, and a bounded search for poses."""

import numpy as np
import pytest

from tests.support.synthetic import make_samples, make_truth


def test_samples_read_the_truth_and_poses_hit_their_plates(mc70_3planes):
    rng = np.random.default_rng(5)
    truth = make_truth(mc70_3planes, rng)
    samples = make_samples(mc70_3planes, truth, rng, 9, laser_noise=0.0, joint_noise=0.0)
    assert samples.planes.tolist() == [0, 0, 0, 1, 1, 1, 2, 2, 2]
    np.testing.assert_allclose(truth.distances(mc70_3planes, samples.counts, samples.planes), samples.distances,
                               rtol=0, atol=1e-12)
    origins, directions = truth.beams(mc70_3planes, samples.counts)
    for k in range(3):
        on = samples.planes == k
        hits = origins[on] + samples.distances[on, None] * directions[on]
        assert truth.plates[k].contains(hits).all()


def test_poses_that_cannot_be_found_stop_the_search_with_a_clear_error(mc70):
    rng = np.random.default_rng(6)
    truth = make_truth(mc70, rng)
    # Readings 100 m off: none falls in the sensor's range, however long one draws.
    with pytest.raises(RuntimeError, match=r"plane 1: only 0 of 2 samples found in 400 draws"):
        make_samples(mc70, truth, rng, 2, laser_noise=100.0)
