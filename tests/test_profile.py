import dataclasses
import tomllib

import numpy as np
import pytest

from planecal_core import calibrate, load_profile, save_profile
from planecal_core.errors import InputError
from planecal_core.plane import n_tilde_from_point_normal
from planecal_core.profile import (
    ProvenanceSection,
    SamplingSection,
    dict_from_profile,
    format_float,
    profile_from_dict,
    toml_text,
)
from tests.support.paths import PROFILES
from tests.support.synthetic import make_samples, make_truth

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
    profile = load_profile(PROFILES / name)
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
        ("phi = [1.2427, -1.0472]", "phi = [1.2427]", r"sensor\.phi: expected an array of 2 numbers"),
        ("phi = [1.2427, -1.0472]", "", r"sensor\.phi: missing"),
        ("{ d = 0.99,", "{ d = 'x',", r"robot\.dh\[3\]\.d: expected a finite number"),
        ("joints = [2, 3, 4, 5]", "joints = [2, 7]", r"calibration\.joints: expected joint numbers from 1 to 6"),
        ("point = [0.729, 0.737, 0.484]", "point = [0.0, 0.0, 0.0]", r"plane\[0\]: .*base origin"),
        ("[calibration]", "[calibrate]", r"calibrate: unknown section"),
        ("gain = [42744.1,", "gain = [0.0,", r"encoder\.gain: expected non-zero gains"),
        ("point = [0.729, 0.737, 0.484]", "point = [0.729, 0.737, 0.484]\ncolour = 'red'",
         r"plane\[0\]\.colour: unknown key \(expected one of normal, point, name, x_axis, size\)"),
        ("normal = [0.0, -0.27, 0.96]", "normal = [0.0, 0.0, 0.0]", r"plane\[0\]\.normal: expected a non-zero vector"),
        ("point = [0.729, 0.737, 0.484]", "point = [0.729, 0.737, 0.484]\nx_axis = [0.0, -0.27, 0.96]",
         r"plane\[0\]\.x_axis: expected a direction along the plate"),
        ("[calibration]", "[sampling]\nbuffer_size = 0\ncone_deg = true\n[calibration]",
         r"sampling\.cone_deg: expected a number, got True; "
         r"sampling\.buffer_size: expected a value from 1 to 1000000, got 0"),
        ("[calibration]", "[connection]\nrt_port = 5.5\n[calibration]", r"connection\.rt_port: expected an integer"),
        ("[robot]", "collision = 3\n[robot]", r"collision: expected a table"),
        ("range_mm = [65.0, 95.0]", "range_mm = [95.0, 65.0]", r"sensor\.range_mm: expected \[min, max\]"),
    ],
)
def test_profile_errors_name_the_key(tmp_path, old, new, message):
    path = tmp_path / "p.toml"
    assert old in MINIMAL
    path.write_text(MINIMAL.replace(old, new, 1))
    with pytest.raises(InputError, match=message) as info:
        load_profile(path)
    assert str(info.value).startswith(str(path))
    assert "\n" not in str(info.value)


def test_an_optional_key_left_out_takes_the_schemas_default(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text(MINIMAL.replace("range_mm = [65.0, 95.0]\n", "", 1))
    assert "range_mm" not in path.read_text()
    np.testing.assert_allclose(load_profile(path).sensor_range, [0.065, 0.095], rtol=1e-15)


def test_every_problem_is_reported_at_once(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text(
        MINIMAL.replace("phi = [1.2427, -1.0472]", "phi = 3").replace("joints = [2, 3, 4, 5]", "joints = 'all'")
    )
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


def test_profile_is_frozen_and_its_arrays_read_only(mc70):
    with pytest.raises(dataclasses.FrozenInstanceError):
        mc70.path = None
    with pytest.raises(dataclasses.FrozenInstanceError):
        mc70.sensor.origin = np.zeros(3)
    for array in (mc70.dh, mc70.zero, mc70.gain, mc70.coupling, mc70.sensor_origin, mc70.sensor_range,
                  mc70.planes[0].normal, mc70.sampling.calibration_position_deg):
        with pytest.raises(ValueError, match="read-only"):
            array[0] = 1.0
    assert isinstance(mc70.planes, tuple) and isinstance(mc70.joints, tuple)
    # A replaced profile holds its own copies.
    origin = np.array([0.02, -0.07, 0.18])
    moved = dataclasses.replace(mc70, sensor=dataclasses.replace(mc70.sensor, origin=origin))
    origin[0] = 9.0
    assert moved.sensor_origin[0] == 0.02 and mc70.sensor_origin[0] == 0.0257


def test_sections_hold_the_file_in_model_units(tmp_path, mc70):
    assert mc70.name == mc70.robot.name == "NACHI MC70"
    np.testing.assert_allclose(mc70.joint_limits[1], np.radians([-135.0, 80.0]))
    np.testing.assert_allclose(mc70.sensor.range, [0.065, 0.095])
    assert mc70.sensor_range is mc70.sensor.range and mc70.zero is mc70.encoder.zero
    assert mc70.joints == mc70.calibration.joints == (2, 3, 4, 5)
    assert mc70.calibration.max_iterations == 50 and mc70.calibration.outlier_sigma == 4.0
    assert mc70.sampling.dwell_cycles == 5 and mc70.sampling.buffer_size == 100
    assert mc70.connection.rt_host == "192.168.0.2" and mc70.connection.laser_baud == 115200
    np.testing.assert_array_equal(mc70.collision.table_box, [[0.70, 0.70, 0.0], [1.11, 1.02, 0.46]])
    assert mc70.planes[0].name == "tilted plate"
    np.testing.assert_allclose(np.linalg.norm(mc70.planes[0].normal), 1.0)
    # Left out of the file: the schema's defaults, the same as a section of its own defaults.
    path = tmp_path / "minimal.toml"
    path.write_text(MINIMAL)
    minimal = load_profile(path)
    assert minimal.sampling == SamplingSection() == dataclasses.replace(minimal.sampling)
    assert minimal.sampling.calibration_position_deg is None and minimal.sensor.head_box is None
    assert minimal.connection.rt_port == 5555 and minimal.collision.enabled
    assert minimal.planes[0].x_axis is None and minimal.planes[0].size is None and minimal.planes[0].name == ""


def stale_values(profile, result):
    """What in `profile` (attributes, sections, document) differs from `result`'s calibration."""
    lay, x = result.layout, result.parameters
    want = {"zero": result.encoder_zero, "origin": x[lay.origin], "phi": x[lay.phi], "n_tildes": lay.n_tildes(x)}
    doc = dict_from_profile(profile)
    found = {
        "zero": [profile.zero, profile.encoder.zero, doc["encoder"]["zero"]],
        "origin": [profile.sensor_origin, profile.sensor.origin, doc["sensor"]["origin"]],
        "phi": [profile.sensor_phi, profile.sensor.phi, doc["sensor"]["phi"]],
        "n_tildes": [[p.n_tilde for p in profile.planes],
                     [n_tilde_from_point_normal(p["point"], p["normal"]) for p in doc["plane"]]],
    }
    stale = [f"{name}[{i}]" for name, values in found.items() for i, value in enumerate(values)
             if not np.allclose(value, want[name], rtol=1e-12, atol=0)]
    joints = [profile.joints, profile.calibration.joints, tuple(doc["calibration"]["joints"])]
    stale += [f"joints[{i}]" for i, value in enumerate(joints) if value != result.joints]
    return stale


def test_calibrated_profile_holds_the_calibration_everywhere(tmp_path, mc70):
    rng = np.random.default_rng(23)
    result = calibrate(mc70, make_samples(mc70, make_truth(mc70, rng), rng, 60), joints=(2, 3, 5))
    assert result.joints == (2, 3, 5) != mc70.joints
    calibrated = result.calibrated_profile
    assert calibrated.path is None and stale_values(calibrated, result) == []
    # The nominal profile is untouched, and stale everywhere against the calibration.
    assert len(stale_values(mc70, result)) == 14
    path = tmp_path / "calibrated.toml"
    save_profile(calibrated, path)
    assert stale_values(load_profile(path), result) == []
    # Everything that was not calibrated is kept.
    for section in ("robot", "sampling", "connection", "collision"):
        assert dict_from_profile(calibrated)[section] == dict_from_profile(mc70)[section]
    assert calibrated.calibration.outlier_sigma == mc70.calibration.outlier_sigma


def test_calibrated_plates_keep_their_side_extent_and_names(mc70_3planes):
    p = mc70_3planes
    same = p.with_calibration(p.zero, p.sensor_origin, p.sensor_phi, [plate.n_tilde for plate in p.planes])
    # The front wall faces the robot: its normal points towards the base origin.
    assert p.planes[2].point @ p.planes[2].normal < 0
    for before, after in zip(p.planes, same.planes):
        np.testing.assert_allclose(after.normal, before.normal, atol=1e-12)
        np.testing.assert_allclose(after.point, before.point, atol=1e-12)
        np.testing.assert_array_equal(after.size, before.size)
        assert after.name == before.name
    assert same.joints == p.joints
    only_3 = p.with_calibration(
        p.zero, p.sensor_origin, p.sensor_phi, [plate.n_tilde for plate in p.planes], joints=[3]
    )
    assert only_3.joints == only_3.calibration.joints == (3,)


def test_a_profile_needs_its_sections_and_a_plane():
    data = tomllib.loads(MINIMAL)
    data.pop("sensor")
    data["plane"] = []
    with pytest.raises(InputError, match=r"^p: sensor: missing section; plane: expected one or more tables"):
        profile_from_dict(data, "p")


@pytest.mark.parametrize("value,text", [
    (-125.00000000000001, "-125.0"), (0.1 + 0.2, "0.3"), (1e-10, "1e-10"), (0.0, "0.0"), (5, "5.0"),
    (1.5707963267948966, "1.5707963267948966"), (8388679.291467793, "8388679.291467793"), (2.5e-05, "2.5e-05"),
])
def test_floats_are_written_without_noise_and_read_back_within_1e12(value, text):
    assert format_float(value) == text
    assert tomllib.loads(f"x = {text}")["x"] == pytest.approx(value, rel=1e-12, abs=0)


def test_a_non_finite_value_is_not_written(tmp_path, mc70):
    bad = dataclasses.replace(mc70, calibration=dataclasses.replace(mc70.calibration, outlier_sigma=float("inf")))
    with pytest.raises(InputError, match=r"calibration.outlier_sigma: cannot write inf \(not a finite number\)"):
        save_profile(bad, tmp_path / "bad.toml")
    assert not (tmp_path / "bad.toml").exists()


def test_matrices_keep_one_row_per_line_and_strings_are_escaped():
    text = toml_text({"encoder": {"coupling": [[1.0, 0.0], [0.5, 1.0]], "gain": [1.0, 2.0]},
                      "robot": {"name": 'say "hi"\\ \t\x7f'}, "plane": [{"name": "a"}, {"name": "b"}]}, "head")
    assert text == ('# head\n\n[encoder]\ncoupling = [\n    [1.0, 0.0],\n    [0.5, 1.0],\n]\ngain = [1.0, 2.0]\n\n'
                    '[robot]\nname = "say \\"hi\\"\\\\ \\t\\u007F"\n\n[[plane]]\nname = "a"\n\n[[plane]]\nname = "b"\n')
    assert tomllib.loads(text)["robot"]["name"] == 'say "hi"\\ \t\x7f'


def test_a_saved_calibrated_profile_with_provenance_round_trips(tmp_path, mc70):
    rng = np.random.default_rng(24)
    result = calibrate(mc70, make_samples(mc70, make_truth(mc70, rng), rng, 60))
    provenance = ProvenanceSection(samples="/data/run 1.txt", samples_sha256="ab" * 32, date="2026-01-02T03:04:05Z",
                                   planecal_version="0.1.0", rms_mm=0.002, joints=(2, 3, 4, 5),
                                   std_counts=[2.5, 0.8, 0.3, 0.6], quality="ok")
    profile = dataclasses.replace(result.calibrated_profile, provenance=provenance)
    path = tmp_path / "calibrated.toml"
    assert save_profile(profile, path) is None
    loaded = load_profile(path)
    assert loaded.provenance.samples == "/data/run 1.txt" and loaded.provenance.joints == (2, 3, 4, 5)
    np.testing.assert_array_equal(loaded.provenance.std_counts, [2.5, 0.8, 0.3, 0.6])
    np.testing.assert_allclose(loaded.zero, profile.zero, rtol=1e-12)
    np.testing.assert_allclose(loaded.coupling, profile.coupling, rtol=1e-12)
    # A profile calibrated again starts without the old provenance.
    again = loaded.with_calibration(loaded.zero, loaded.sensor_origin, loaded.sensor_phi,
                                    [p.n_tilde for p in loaded.planes])
    assert again.provenance == ProvenanceSection()
    assert "[provenance]" not in toml_text(dict_from_profile(again))


def test_saving_never_replaces_a_file_unasked_and_keeps_a_backup(tmp_path, mc70):
    path = tmp_path / "profile.toml"
    path.write_text("# mine\n")
    with pytest.raises(InputError, match="profile.toml: file exists"):
        save_profile(mc70, path)
    assert path.read_text() == "# mine\n"
    backup = save_profile(mc70, path, overwrite=True)
    assert backup == tmp_path / "profile.toml.bak" and backup.read_text() == "# mine\n"
    assert load_profile(path).name == mc70.name
