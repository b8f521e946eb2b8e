import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))

from planecal_core import load_profile  # noqa: E402


@pytest.fixture(scope="session")
def mc70():
    return load_profile(ROOT / "profiles" / "nachi_mc70.toml")


@pytest.fixture(scope="session")
def mc70_3planes():
    return load_profile(ROOT / "profiles" / "nachi_mc70_3planes.toml")


@pytest.fixture(scope="session")
def ur5():
    return load_profile(ROOT / "profiles" / "ur5.toml")


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
