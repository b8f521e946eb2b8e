import numpy as np
import pytest

from planecal_core.model import ParameterKind, ParameterLayout, SystemModel, actuators_from_counts
from planecal_core.sensor import beam_from_phi
from tests.support.checks import assert_jacobian_matches_central_differences
from tests.support.synthetic import make_samples, make_truth


def _perturbed_x(model, profile, rng):
    x = model.initial_parameters(profile)
    x[: model.layout.n_joints] = rng.uniform(-0.01, 0.01, model.layout.n_joints)
    return x


@pytest.mark.parametrize("robot", ["mc70", "mc70_3planes", "ur5"])
def test_analytic_jacobian_matches_central_differences(robot, request, rng):
    profile = request.getfixturevalue(robot)
    truth = make_truth(profile, rng)
    samples = make_samples(profile, truth, rng, 12)
    model = SystemModel.from_profile(profile, joints=(1, 2, 3, 4, 5, 6))
    x = _perturbed_x(model, profile, rng)
    a = actuators_from_counts(samples.counts, profile.zero, profile.gain)
    assert_jacobian_matches_central_differences(model, x, a, samples.planes)


def test_batch_distances_equal_a_loop_of_single_samples(mc70_3planes, rng):
    profile = mc70_3planes
    samples = make_samples(profile, make_truth(profile, rng), rng, 9)
    model = SystemModel.from_profile(profile)
    x = _perturbed_x(model, profile, rng)
    a = actuators_from_counts(samples.counts, profile.zero, profile.gain)
    batch = model.distances(x, a, samples.planes)
    J = model.jacobian(x, model.state(x, a, samples.planes), samples.planes)
    for i in range(len(samples)):
        one = model.state(x, a[i : i + 1], samples.planes[i : i + 1])
        assert one.distances[0] == pytest.approx(batch[i], abs=1e-15)
        np.testing.assert_allclose(model.jacobian(x, one, samples.planes[i : i + 1])[0], J[i], atol=1e-14)


def test_predicted_distance_is_the_ray_plane_intersection(mc70, rng):
    profile = mc70
    samples = make_samples(profile, make_truth(profile, rng), rng, 5)
    model = SystemModel.from_profile(profile)
    x = model.initial_parameters(profile)
    state = model.state(x, actuators_from_counts(samples.counts, profile.zero, profile.gain), samples.planes)
    plane = profile.planes[0]
    for T, d in zip(state.frames[:, -1], state.distances):
        o = T[:3, :3] @ profile.sensor_origin + T[:3, 3]
        z = T[:3, :3] @ beam_from_phi(profile.sensor_phi)
        hit = o + d * z
        assert np.dot(hit - plane.point, plane.normal) == pytest.approx(0.0, abs=1e-12)


def test_layout_names_and_packing():
    lay = ParameterLayout((2, 3, 4, 5), 2)
    assert lay.size == 4 + 5 + 6
    assert lay.names[:5] == ("joint2", "joint3", "joint4", "joint5", "sensor.o_x")
    assert lay.names[-1] == "plane2.n_z"
    x = lay.pack(np.arange(6.0), [7, 8, 9], [10, 11], [[12, 13, 14], [15, 16, 17]])
    np.testing.assert_array_equal(lay.offsets(x), [0, 1, 2, 3, 4, 0])
    np.testing.assert_array_equal(lay.n_tildes(x)[1], [15, 16, 17])


def test_batch_beams_are_the_sensor_carried_by_each_flange_pose(mc70, rng):
    # Seed eq. 6.15-6.16: o_b = R o + p and z_b = R z, with (R, p) the flange pose of each
    # pose on its own (ik.beam_in_base is beams_from_joints of one pose, so no check).
    from planecal_core.kinematics import flange2base
    from planecal_core.model import beams_from_joints

    qs = rng.uniform(-1, 1, (8, 6))
    beam = beam_from_phi(mc70.sensor_phi)
    origins, directions = beams_from_joints(mc70.dh, qs, mc70.sensor_origin, beam)
    for q, o, z in zip(qs, origins, directions):
        flange = flange2base(mc70.dh, q)
        np.testing.assert_allclose(o, flange[:3, :3] @ mc70.sensor_origin + flange[:3, 3], rtol=0, atol=1e-15)
        np.testing.assert_allclose(z, flange[:3, :3] @ beam, rtol=0, atol=1e-15)


def test_layout_describes_every_parameter():
    lay = ParameterLayout((2, 3, 4, 5), 2)
    params = lay.parameters
    assert [p.index for p in params] == list(range(lay.size))
    assert tuple(p.name for p in params) == lay.names
    J, S, A, P = (ParameterKind.JOINT_OFFSET, ParameterKind.SENSOR_ORIGIN, ParameterKind.SENSOR_ANGLE,
                  ParameterKind.PLANE)
    assert [p.kind for p in params] == [J] * 4 + [S] * 3 + [A] * 2 + [P] * 6
    assert [p.joint for p in params] == [2, 3, 4, 5] + [None] * 11
    assert [p.plane for p in params] == [None] * 9 + [0, 0, 0, 1, 1, 1]
    assert {(p.kind, p.unit, p.display_scale) for p in params} == {
        (J, "mrad", 1e3), (S, "mm", 1e3), (A, "mrad", 1e3), (P, "1/m", 1.0)}
    x = lay.pack(np.arange(6.0), [7, 8, 9], [10, 11], [[12, 13, 14], [15, 16, 17]])
    np.testing.assert_array_equal(x[lay.mask(J)], [1, 2, 3, 4])
    np.testing.assert_array_equal(x[lay.mask(S)], x[lay.origin])
    np.testing.assert_array_equal(x[lay.mask(A)], x[lay.phi])
    for p in lay.of_kind(P):
        assert x[p.index] == lay.n_tildes(x)[p.plane][p.index - lay.plane(p.plane).start]


def _big_case(profile, rng, n=50):
    samples = make_samples(profile, make_truth(profile, rng), rng, n)
    model = SystemModel.from_profile(profile)
    x = _perturbed_x(model, profile, rng)
    return model, x, actuators_from_counts(samples.counts, profile.zero, profile.gain), samples


def test_chunked_evaluation_equals_one_chunk(mc70_3planes, rng, monkeypatch):
    from planecal_core import model as model_module

    model, x, a, samples = _big_case(mc70_3planes, rng)
    whole = model.state(x, a, samples.planes)
    monkeypatch.setattr(model_module, "CHUNK", 7)
    chunked = model.state(x, a, samples.planes)
    np.testing.assert_allclose(chunked.distances, whole.distances, rtol=1e-15, atol=0)
    np.testing.assert_allclose(chunked.jacobian, whole.jacobian, rtol=1e-13, atol=1e-15)
    # The Jacobian asked for apart from the state is the same as the one computed with it.
    apart = model.jacobian(x, model.state(x, a, samples.planes, jacobian=False), samples.planes)
    np.testing.assert_allclose(apart, whole.jacobian, rtol=1e-13, atol=1e-15)
    assert model.jacobian(x, whole, samples.planes) is whole.jacobian


def test_link_frames_are_the_link_transforms_column_by_column(ur5):
    from planecal_core.kinematics import link2base_transforms, link_frames

    qs = np.random.default_rng(4).uniform(-3, 3, (50, 6))
    frames = link2base_transforms(ur5.dh, qs)
    columns = link_frames(ur5.dh, qs)
    assert columns.shape == (7, 4, 3, 50)
    np.testing.assert_allclose(columns.transpose(3, 0, 2, 1), frames[:, :, :3, :], rtol=0, atol=1e-15)
