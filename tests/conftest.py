import numpy as np
import pytest

from planecal_core import load_profile
from tests.support.paths import MC70, MC70_3PLANES, UR5


@pytest.fixture(scope="session")
def mc70():
    return load_profile(MC70)


@pytest.fixture(scope="session")
def mc70_3planes():
    return load_profile(MC70_3PLANES)


@pytest.fixture(scope="session")
def ur5():
    return load_profile(UR5)


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
