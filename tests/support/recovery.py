"""Whether a calibration found a cell's hidden truth."""

from __future__ import annotations

from pathlib import Path

from planecal_core import calibrate, load_samples
from planecal_core.profile import Profile
from planecal_core.truth import CellTruth


def assert_offsets_recovered(profile: Profile, samples_path: Path, truth: CellTruth) -> None:
    """Calibrating `samples_path` finds joints 2-5's true offsets within 3 reported sigma, each sigma under 2 mrad."""
    result = calibrate(profile, load_samples(samples_path, profile))
    assert result.success
    for j in (2, 3, 4, 5):
        i = result.names.index(f"joint{j}")
        error = result.parameters[i] - truth.offsets(profile)[j - 1]
        assert abs(error) < 3 * result.std[i], (j, error, result.std[i])
        assert result.std[i] < 2e-3
