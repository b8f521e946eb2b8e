import numpy as np
import pytest

from planecal_core import load_profile
from tests.support.paths import MC70, MC70_3PLANES, UR5


@pytest.fixture(scope="session", autouse=True)
def neutral_folder(tmp_path_factory):
    """The tests run in an empty folder, whichever folder pytest was started from.

    Set up before every other fixture, so `make test` checks what running
    from any other folder would: a test or a fixture that finds a file by a
    path relative to the checkout fails here too (tests.support.paths names
    the shipped files absolutely), and nothing written by a relative name
    lands in the checkout.
    """
    with pytest.MonkeyPatch.context() as patch:
        patch.chdir(tmp_path_factory.mktemp("cwd"))
        yield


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
