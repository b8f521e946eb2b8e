"""The one cell truth: its JSON forms, its checks, and what it says about readings."""

import json

import numpy as np
import pytest

from planecal_core.errors import InputError
from planecal_core.sim import make_truth
from planecal_core.truth import FORMAT, CellTruth, check_truth, load_truth, save_truth, truth_from_dict
from tests.support.paths import EXAMPLE_TRUTH as EXAMPLE


def test_written_form_is_versioned_and_reads_back_the_same(tmp_path, mc70_3planes):
    truth = make_truth(mc70_3planes, seed=4)
    path = tmp_path / "truth.json"
    save_truth(truth, path)
    data = json.loads(path.read_text())
    assert data["format"] == FORMAT and data["version"] == 1 and data["seed"] == 4
    assert set(data) == {"format", "version", "seed", "encoder_zero", "sensor_origin", "sensor_phi", "planes"}
    assert set(data["planes"][0]) == {"point", "normal", "name", "x_axis", "size", "n_tilde"}
    back = load_truth(path)
    for name in ("encoder_zero", "sensor_origin", "sensor_phi"):
        np.testing.assert_array_equal(getattr(back, name), getattr(truth, name), err_msg=name)
    for a, b in zip(back.plates, truth.plates, strict=True):
        np.testing.assert_array_equal(a.point, b.point)
        np.testing.assert_allclose(a.normal, b.normal, rtol=0, atol=1e-15)
        np.testing.assert_array_equal(a.x_axis, b.x_axis)
        np.testing.assert_array_equal(a.size, b.size)
        assert a.name == b.name
    assert back.seed == 4 and back.to_dict() == truth_from_dict(back.to_dict()).to_dict()
    with pytest.raises(ValueError, match="read-only"):
        back.encoder_zero[0] = 0.0


def test_the_example_form_reads_as_unbounded_planes(mc70):
    truth = load_truth(EXAMPLE)
    data = json.loads(EXAMPLE.read_text())
    np.testing.assert_array_equal(truth.encoder_zero, data["encoder_zero_counts"])
    np.testing.assert_allclose(truth.n_tildes, data["n_tildes"], rtol=1e-14)
    plate = truth.plates[0]
    assert plate.size is None and plate.x_axis is None and truth.seed is None
    # The normal points away from the base origin, and the MC70 measures from that side.
    assert plate.point @ plate.normal > 0 and plate.normal @ mc70.planes[0].normal > 0.99
    check_truth(truth, mc70, "example")
    # Its zero errors are those of the example's joints 2 to 5.
    offsets = truth.offsets(mc70)
    assert offsets[0] == offsets[5] == 0 and np.all(np.abs(offsets[1:5]) > 1e-5)


def test_the_simulators_first_form_still_reads(mc70):
    truth = make_truth(mc70, seed=9)
    first = truth.to_dict()
    del first["format"], first["version"]
    first["offsets"] = truth.offsets(mc70).tolist()
    first["planes"][0]["size"] = None
    del first["planes"][0]["name"]
    back = truth_from_dict(first)
    np.testing.assert_array_equal(back.encoder_zero, truth.encoder_zero)
    assert back.plates[0].size is None and back.seed == 9
    np.testing.assert_allclose(back.n_tildes, truth.n_tildes, rtol=1e-14)


def test_the_truth_says_what_the_cell_reads(mc70):
    truth = make_truth(mc70, seed=2)
    counts = np.rint(mc70.zero + np.array([[0, 1e4, -2e4, 1e3, 3e4, 0], [1e3, 2e4, 1e4, -1e3, 2e4, 5e2]]))
    origins, directions = truth.beams(mc70, counts)
    d = truth.distances(mc70, counts, [0, 0])
    np.testing.assert_allclose((origins + d[:, None] * directions) @ truth.n_tildes[0], 1.0, rtol=1e-12)
    noisy = truth.distances(mc70, counts, [0, 0], np.random.default_rng(0), noise=1e-3)
    assert 0 < np.max(np.abs(noisy - d)) < 5e-3
    x, layout = truth.parameters(mc70)
    assert layout.joints == (1, 2, 3, 4, 5, 6) and len(x) == layout.size
    np.testing.assert_allclose(layout.offsets(x), truth.offsets(mc70))
    np.testing.assert_allclose(truth.offsets(mc70) * mc70.gain, mc70.zero - truth.encoder_zero)
    flange = truth.flange_positions(mc70, counts)
    assert flange.shape == (2, 3) and not np.allclose(flange, origins)


def good_v1(mc70):
    return make_truth(mc70, seed=1).to_dict()


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda d: d.update(format="other"), r"t\.json: format: expected 'planecal-truth', got 'other'"),
        (lambda d: d.update(version=2), r"version: expected 1, got 2"),
        (lambda d: d.pop("sensor_phi"), r"t\.json: sensor_phi: missing$"),
        (lambda d: d.update(encoder_zero=[1, 2]), r"encoder_zero: expected an array of 6 numbers, got \[1, 2\]"),
        (lambda d: d.update(colour="red"), r"colour: unknown key"),
        (lambda d: d.update(planes=[]), r"planes: expected one or more tables"),
        (lambda d: d["planes"][0].update(normal=[0, 0, 0]), r"planes\[0\]\.normal: expected a non-zero vector"),
        (lambda d: d["planes"][0].pop("point"), r"planes\[0\]\.point: missing"),
        (lambda d: d["planes"][0].update(n_tilde=[0.0, 0.0, 1.0]),
         r"planes\[0\]\.n_tilde: expected the plane of point and normal"),
        (lambda d: d["planes"][0].update(point=[0.0, 0.0, 0.0]), r"planes\[0\]: .*base origin"),
        (lambda d: (d.update(encoder_zero="x"), d.pop("sensor_origin")),
         r"encoder_zero: expected an array of 6 numbers, got 'x'; sensor_origin: missing"),
    ],
)
def test_bad_truths_name_the_key(mc70, change, message):
    data = good_v1(mc70)
    change(data)
    with pytest.raises(InputError, match=message):
        truth_from_dict(data, "t.json")


def test_bad_example_forms_and_files_name_the_key(tmp_path, mc70):
    example = json.loads(EXAMPLE.read_text())
    with pytest.raises(InputError, match=r"n_tildes: expected an array of Nx3 numbers"):
        truth_from_dict({**example, "n_tildes": [1, 2, 3]})
    with pytest.raises(InputError, match=r"n_tildes: expected non-zero plane vectors"):
        truth_from_dict({**example, "n_tildes": [[0, 0, 0]]})
    with pytest.raises(InputError, match=r"encoder_zero_counts: expected an array of 6 numbers"):
        truth_from_dict({**example, "encoder_zero_counts": [1, 2]})
    with pytest.raises(InputError, match=r"<truth>: expected a JSON object, got list"):
        truth_from_dict([])
    with pytest.raises(InputError, match="cannot read truth file"):
        load_truth(tmp_path / "missing.json")
    (tmp_path / "bad.json").write_text("{")
    with pytest.raises(InputError, match="not a JSON truth file"):
        load_truth(tmp_path / "bad.json")
    with pytest.raises(InputError, match="cannot write truth"):
        save_truth(make_truth(mc70, seed=1), tmp_path / "no" / "t.json")


def test_a_truth_of_another_cell_is_refused(mc70, mc70_3planes):
    with pytest.raises(InputError, match=r"^t: planes: the truth has 3 plane\(s\), the profile has 1$"):
        check_truth(make_truth(mc70_3planes, seed=1), mc70, "t")
    assert isinstance(make_truth(mc70, seed=1), CellTruth)
