"""`planecal validate`: a calibrated profile predicts new samples; --refit fits only the set-up.

One seeded truth gives a calibration set and independent validation sets:
the same cell, the cell with its plate moved and the cell with its sensor
remounted. The truth itself, as a profile, predicts each set at the noise
level; that is the yardstick.
"""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from planecal_core import ModelError, calibrate, save_profile
from planecal_core.cli import main
from planecal_core.samples import format_row, header_line
from planecal_core.transforms import rot_x, rot_y
from planecal_core.truth import CellTruth
from planecal_core.workflows import Nuisance, ValidateRequest, refit_groups
from planecal_core.workflows.options import OptionError
from planecal_core.workflows.validate import validate_samples
from tests.support.synthetic import make_samples, make_truth, write_samples

#: How much worse than the truth's own a calibrated profile may predict new samples.
NOISE_FACTOR = 1.5


def truth_profile(profile, truth):
    """The profile that is the truth: its zero references, sensor and plates."""
    return profile.with_calibration(truth.encoder_zero, truth.sensor_origin, truth.sensor_phi, truth.n_tildes)


def moved_plate(truth):
    """The truth with its plate 2 mm further along its normal and tilted by 4 mrad."""
    plate = truth.plates[0]
    turn = rot_x(0.004) @ rot_y(-0.002)
    moved = replace(plate, point=plate.point + 2e-3 * plate.normal, normal=turn @ plate.normal,
                    x_axis=turn @ plate.x_axis)
    return replace(truth, plates=(moved,))


def remounted_sensor(truth):
    """The truth with the sensor 1 mm off and its beam turned by 3 mrad."""
    return CellTruth(truth.encoder_zero, truth.sensor_origin + np.array([1e-3, -0.5e-3, 0.8e-3]),
                     truth.sensor_phi + np.array([3e-3, -2e-3]), truth.plates)


@pytest.fixture(scope="module")
def cell(mc70):
    rng = np.random.default_rng(2026)
    truth = make_truth(mc70, rng)
    train = make_samples(mc70, truth, rng, 150)
    result = calibrate(mc70, train)
    assert result.success
    sets = {"same": truth, "moved": moved_plate(truth), "remounted": remounted_sensor(truth)}
    return {
        "nominal": mc70,
        "calibrated": result.calibrated_profile,
        "truths": sets,
        "samples": {name: make_samples(mc70, t, rng, 80) for name, t in sets.items()},
    }


def validation(cell, profile, name, refit=()):
    return validate_samples(ValidateRequest(profile, None, frozenset(refit)), cell["samples"][name])


def noise_rms(cell, name):
    """The rms error of the truth's own prediction of a set: the noise level, mm."""
    return validation(cell, truth_profile(cell["nominal"], cell["truths"][name]), name).summary.rms


def test_the_truth_predicts_at_the_simulated_noise(cell):
    # The readings are taken at the joints the counts say: only the laser's 2 um shows.
    assert 0.0014 < noise_rms(cell, "same") < 0.0026


def test_a_calibrated_profile_predicts_an_independent_set_at_the_noise_level(cell):
    v = validation(cell, cell["calibrated"], "same")
    assert v.summary.count == len(cell["samples"]["same"])
    assert v.summary.rms < NOISE_FACTOR * noise_rms(cell, "same")


def test_the_nominal_profile_predicts_the_same_set_far_worse(cell):
    nominal = validation(cell, cell["nominal"], "same").summary
    assert nominal.rms > 50 * noise_rms(cell, "same")
    assert nominal.max_abs >= nominal.rms >= nominal.mean_abs


def test_a_moved_plate_is_bad_without_refit_and_at_the_noise_level_with_refit_planes(cell):
    noise = noise_rms(cell, "moved")
    held = validation(cell, cell["calibrated"], "moved")
    assert held.summary.rms > 100 * noise
    refit = validation(cell, cell["calibrated"], "moved", {Nuisance.PLANES})
    assert refit.summary.rms < NOISE_FACTOR * noise
    assert refit.refit is not None and refit.refit.before.rms == held.summary.rms
    # Only the plate moved: the refit found it, to well within the move of 2 mm and 4 mrad.
    n_fit = refit.refit.parameters[refit.refit.layout.plane(0)]
    n_true = cell["truths"]["moved"].n_tildes[0]
    assert np.linalg.norm(n_fit - n_true) < 0.02 * np.linalg.norm(n_true - cell["calibrated"].planes[0].n_tilde)


def test_refit_planes_fits_the_planes_and_nothing_else(cell):
    v = validation(cell, cell["calibrated"], "moved", {Nuisance.PLANES})
    fitted = [p.name for p in v.refit.layout.parameters if v.refit.free[p.index]]
    assert fitted == ["plane1.n_x", "plane1.n_y", "plane1.n_z"]
    changed = np.flatnonzero(v.refit.parameters != v.refit.initial)
    assert set(changed) == {p.index for p in v.refit.layout.of_kind(v.refit.layout.parameters[-1].kind)}
    assert np.all(v.refit.std[v.refit.free] > 0)


def test_a_remounted_sensor_is_back_at_the_noise_level_with_refit_sensor(cell):
    noise = noise_rms(cell, "remounted")
    assert validation(cell, cell["calibrated"], "remounted").summary.rms > 20 * noise
    # The plate has not moved: the planes stay held, the sensor alone is refitted.
    v = validation(cell, cell["calibrated"], "remounted", {Nuisance.SENSOR})
    assert v.summary.rms < NOISE_FACTOR * noise
    assert [p.name for p in v.refit.layout.parameters if v.refit.free[p.index]] == [
        "sensor.o_x", "sensor.o_y", "sensor.o_z", "sensor.phi_y", "sensor.phi_z"]
    # The remount found within 3 reported sigma (the calibrated plate is not exactly the true one).
    lay, x, std = v.refit.layout, v.refit.parameters, v.refit.std
    truth = cell["truths"]["remounted"]
    assert np.linalg.norm(x[lay.phi] - truth.sensor_phi) < 3 * np.linalg.norm(std[lay.phi])
    assert np.linalg.norm(x[lay.origin] - truth.sensor_origin) < 3 * np.linalg.norm(std[lay.origin])


def test_refit_option_words(cell):
    assert refit_groups("planes") == {Nuisance.PLANES}
    assert refit_groups("Sensor, planes") == {Nuisance.PLANES, Nuisance.SENSOR}
    for text in ("base", "planes,tool", ""):
        with pytest.raises(OptionError, match="planes, sensor"):
            refit_groups(text)


def files(tmp_path, cell, name="same", bad_reads=0):
    """The calibrated profile and a validation set on disk, with `bad_reads` rows of ``Dm = 0`` in between."""
    profile = tmp_path / "calibrated.toml"
    save_profile(cell["calibrated"], profile)
    samples = cell["samples"][name]
    path = tmp_path / f"{name}.txt"
    if not bad_reads:
        return profile, write_samples(path, samples)
    lines = [header_line()]
    for i, (c, d, k) in enumerate(zip(samples.counts, samples.distances, samples.planes)):
        lines.append(format_row(c, d * 1e3, k + 1))
        if i < bad_reads:
            lines.append(format_row(c, None, k + 1))
    path.write_text("".join(lines))
    return profile, path


def no_constants(name):
    raise AssertionError(f"JSON holds {name}")


def test_json_of_the_command(tmp_path, cell, capsys):
    profile, samples = files(tmp_path, cell, "moved", bad_reads=3)
    assert main(["validate", str(samples), "--profile", str(profile), "--refit", "planes", "--json"]) == 0
    data = json.loads(capsys.readouterr().out, parse_constant=no_constants)
    n = len(cell["samples"]["moved"])
    assert data["rows"] == n and data["bad_reads"] == 3 and data["kind"] == "laser"
    assert len(data["residuals_mm"]) == n and len(data["data_rows"]) == n
    # Data rows count the bad reads: the first good rows are 1, 3, 5, 7 and then one after another.
    assert data["data_rows"][:5] == [1, 3, 5, 7, 8]
    residuals = np.array(data["residuals_mm"])
    assert data["rms_mm"] == pytest.approx(np.sqrt(np.mean(residuals**2)))
    assert data["mean_abs_mm"] == pytest.approx(np.mean(np.abs(residuals)))
    assert data["max_abs_mm"] == pytest.approx(np.max(np.abs(residuals)))
    assert data["profile"] == str(profile) and data["samples"] == str(samples)
    refit = data["refit"]
    assert refit["what"] == ["planes"] and refit["before"]["rms_mm"] > 100 * data["rms_mm"]
    assert [p["name"] for p in refit["parameters"]] == ["plane1.n_x", "plane1.n_y", "plane1.n_z"]
    assert all({"initial", "value", "std", "unit"} <= set(p) for p in refit["parameters"])


def test_without_refit_the_json_says_so_and_the_text_summary_by_default(tmp_path, cell, capsys):
    profile, samples = files(tmp_path, cell)
    assert main(["validate", str(samples), "--profile", str(profile), "--json"]) == 0
    data = json.loads(capsys.readouterr().out, parse_constant=no_constants)
    assert data["refit"] is None and data["bad_reads"] == 0
    assert main(["validate", str(samples), "--profile", str(profile)]) == 0
    out = capsys.readouterr().out
    assert f"rms {data['rms_mm']:.4f} mm" in out and "80 samples" in out


def test_a_large_error_is_reported_with_status_0(tmp_path, cell, capsys):
    profile, samples = files(tmp_path, cell, "moved")
    assert main(["validate", str(samples), "--profile", str(profile), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["rms_mm"] > 0.5


def test_a_std_without_degrees_of_freedom_is_null(tmp_path, cell, capsys):
    # Three samples for the three plane parameters: a fit, but no spread to estimate.
    profile, _ = files(tmp_path, cell)
    samples = tmp_path / "three.txt"
    write_samples(samples, cell["samples"]["moved"].subset(np.arange(3)))
    assert main(["validate", str(samples), "--profile", str(profile), "--refit", "planes", "--json"]) == 0
    data = json.loads(capsys.readouterr().out, parse_constant=no_constants)
    assert [p["std"] for p in data["refit"]["parameters"]] == [None, None, None]


@pytest.mark.parametrize("refit,message", [
    ("base", "argument --refit: base: the base frame is not in the model yet; expected a comma-separated "
             "list of planes, sensor"),
    ("planes,tool", "argument --refit: expected a comma-separated list of planes, sensor, got 'planes,tool'"),
])
def test_a_bad_refit_value_exits_2_naming_the_option(tmp_path, cell, capsys, refit, message):
    profile, samples = files(tmp_path, cell)
    with pytest.raises(SystemExit) as stop:
        main(["validate", str(samples), "--profile", str(profile), "--refit", refit])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert err.strip().splitlines() == [f"planecal: {message}"]


def test_bad_input_exits_2_with_one_line(tmp_path, cell, capsys):
    profile, _ = files(tmp_path, cell)
    assert main(["validate", str(tmp_path / "missing.txt"), "--profile", str(profile)]) == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        f"planecal validate: {tmp_path / 'missing.txt'}: cannot read sample file: No such file or directory"]
    only_bad = tmp_path / "bad.txt"
    only_bad.write_text(header_line() + format_row([8388608] * 6, None, 1))
    assert main(["validate", str(only_bad), "--profile", str(profile)]) == 2
    assert capsys.readouterr().err.strip() == f"planecal validate: {only_bad}: no valid samples to validate with"


def test_plates_no_sample_measures_are_not_refitted(mc70_3planes):
    rng = np.random.default_rng(5)
    truth = make_truth(mc70_3planes, rng)
    samples = make_samples(mc70_3planes, truth, rng, 40, planes=[0, 2])
    v = validate_samples(ValidateRequest(truth_profile(mc70_3planes, truth), None,
                                         frozenset({Nuisance.PLANES})), samples)
    fitted = [p.name for p in v.refit.layout.parameters if v.refit.free[p.index]]
    assert fitted == ["plane1.n_x", "plane1.n_y", "plane1.n_z", "plane3.n_x", "plane3.n_y", "plane3.n_z"]
    # An unmeasured plate is simply not refitted: no warning that it cannot be determined.
    assert v.refit.held == () and v.warnings == ()
    np.testing.assert_array_equal(v.refit.parameters[v.refit.layout.plane(1)], v.refit.initial[v.refit.layout.plane(1)])


def test_a_plate_behind_the_sensor_cannot_be_predicted(cell):
    calibrated = cell["calibrated"]
    plate = calibrated.planes[0]
    behind = replace(calibrated, planes=(replace(plate, point=plate.point + 0.3 * plate.normal),))
    with pytest.raises(ModelError, match=r"data row 1: the profile cannot predict its reading of plate 1 "
                                         r"\(80 row\(s\) in all\)"):
        validation(cell, behind, "same")
