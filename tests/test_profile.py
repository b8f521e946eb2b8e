import tomllib
from pathlib import Path

import numpy as np
import pytest

from planecal_core import calibrate, load_profile, save_profile
from planecal_core.errors import InputError
from synthetic import make_samples, make_truth

ROOT = Path(__file__).resolve().parents[1]

MINIMAL = """
[robot]
name = "NACHI MC70"
dh = [ { d = 0.6, a = 0.15, alpha = 1.5707963267948966, theta = 0.0 },
       { d = 0.0, a = 0.9, alpha = 0.0, theta = 1.5707963267948966 },
       { d = 0.0, a = 0.15, alpha = 1.5707963267948966, theta = 0.0 },
       { d = 0.99, a = 0.0, alpha = -1.5707963267948966, theta = 0.0 },
       { d = 0.0, a = 0.0, alpha = 1.5707963267948966, theta = 0.0 },
       { d = 0.175, a = 0.0, alpha = 0.0, theta = 0.0 } ]
joint_limits_deg = [[-165.0, 165.0], [-135.0, 80.0], [-146.0, 260.0], [-360.0, 360.0], [-125.0, 125.0], [-450.0, 450.0]]
[encoder]
gain = [42744.1, 55511.67709, -53651.3, 37012.1, -37428.0, 24536.1]
zero = [8388608.0, 8388608.0, 8388608.0, 8388608.0, 8388608.0, 8388608.0]
[sensor]
origin = [0.0257, -0.0725, 0.1769]
phi = [1.2427, -1.0472]
range_mm = [65.0, 95.0]
[[plane]]
normal = [0.0, -0.27, 0.96]
point = [0.729, 0.737, 0.484]
[calibration]
joints = [2, 3, 4, 5]
"""


@pytest.mark.parametrize("name", ["nachi_mc70.toml", "nachi_mc70_3planes.toml", "ur5.toml"])
def test_shipped_profiles_load_and_round_trip(tmp_path, name):
    profile = load_profile(ROOT / "profiles" / name)
    out = tmp_path / "again.toml"
    save_profile(profile, out)
    again = load_profile(out)
    for attr in ("dh", "joint_limits", "gain", "zero", "coupling", "sensor_origin", "sensor_phi", "sensor_range"):
        np.testing.assert_array_equal(getattr(again, attr), getattr(profile, attr), err_msg=attr)
    assert again.joints == profile.joints and again.name == profile.name
    for a, b in zip(again.planes, profile.planes):
        np.testing.assert_array_equal(a.n_tilde, b.n_tilde)
    # Saving the loaded copy gives the same document: the schema is stable.
    assert tomllib.loads(out.read_text()) == tomllib.loads(_saved_text(again, tmp_path))


def _saved_text(profile, tmp_path):
    path = tmp_path / "third.toml"
    save_profile(profile, path)
    return path.read_text()


def test_minimal_profile_loads_and_calibrates(tmp_path):
    path = tmp_path / "minimal.toml"
    path.write_text(MINIMAL)
    profile = load_profile(path)
    np.testing.assert_array_equal(profile.coupling, np.eye(6))
    rng = np.random.default_rng(21)
    truth = make_truth(profile, rng)
    result = calibrate(profile, make_samples(profile, truth, rng, 60))
    assert result.converged


def test_calibrated_profile_saves_and_loads_unchanged(tmp_path, mc70):
    rng = np.random.default_rng(22)
    result = calibrate(mc70, make_samples(mc70, make_truth(mc70, rng), rng, 60))
    path = tmp_path / "calibrated.toml"
    save_profile(result.calibrated_profile, path)
    loaded = load_profile(path)
    np.testing.assert_array_equal(loaded.zero, result.encoder_zero)
    np.testing.assert_allclose(loaded.planes[0].n_tilde, result.parameters[-3:], rtol=1e-12)
    np.testing.assert_array_equal(loaded.sensor_phi, result.parameters[7:9])


@pytest.mark.parametrize(
    "old,new,message",
    [
        ('name = "NACHI MC70"', 'name = "NACHI MC70"\ncolour = "red"', r"robot\.colour: unknown key"),
        ("range_mm = [65.0, 95.0]", "", None),
        ("phi = [1.2427, -1.0472]", "phi = [1.2427]", r"sensor\.phi: expected an array of 2 numbers"),
        ("phi = [1.2427, -1.0472]", "", r"sensor\.phi: missing"),
        ("{ d = 0.99,", "{ d = 'x',", r"robot\.dh\[3\]\.d: expected a number"),
        ("joints = [2, 3, 4, 5]", "joints = [2, 7]", r"calibration\.joints: expected joint numbers from 1 to 6"),
        ("point = [0.729, 0.737, 0.484]", "point = [0.0, 0.0, 0.0]", r"plane\[0\]: .*base origin"),
        ("[calibration]", "[calibrate]", r"calibrate: unknown section"),
        ("gain = [42744.1,", "gain = [0.0,", r"encoder\.gain: expected non-zero gains"),
    ],
)
def test_profile_errors_name_the_key(tmp_path, old, new, message):
    path = tmp_path / "p.toml"
    assert old in MINIMAL
    path.write_text(MINIMAL.replace(old, new, 1))
    if message is None:
        load_profile(path)  # optional key: loads with its default
        return
    with pytest.raises(InputError, match=message) as info:
        load_profile(path)
    assert str(info.value).startswith(str(path))
    assert "\n" not in str(info.value)


def test_every_problem_is_reported_at_once(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text(MINIMAL.replace("phi = [1.2427, -1.0472]", "phi = 3").replace("joints = [2, 3, 4, 5]", "joints = 'all'"))
    with pytest.raises(InputError) as info:
        load_profile(path)
    assert "sensor.phi" in str(info.value) and "calibration.joints" in str(info.value)


def test_unreadable_and_invalid_toml(tmp_path):
    with pytest.raises(InputError, match="cannot read profile"):
        load_profile(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[robot\n")
    with pytest.raises(InputError, match="not valid TOML"):
        load_profile(bad)
