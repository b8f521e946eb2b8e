"""Plans: random poses on the plate, joint limits, the collision check along the whole path."""

import numpy as np
import pytest

from planecal_core.encoder import counts_from_joints, joints_from_counts
from planecal_core.errors import InputError, PlanningError
from planecal_core.ik import beam_in_base
from planecal_core.profile import profile_from_dict
from planecal_core.sampling import PlanKind, RobotPosition, calibration_joints, parse_planes, plan_path
from planecal_core.sampling.collision import CollisionModel
from planecal_core.sensor import beam_from_phi


@pytest.fixture(scope="module")
def profile(mc70):
    return mc70


def start_counts(profile):
    return np.rint(counts_from_joints(calibration_joints(profile), profile.zero, profile.gain,
                                      profile.coupling)).astype(np.int64)


def test_sample_poses_aim_at_the_plate_within_the_cone_and_range(profile):
    ref = start_counts(profile)
    plan = plan_path(profile, RobotPosition(ref, np.zeros(6, int)), "samples", count=20, seed=3)
    plate = profile.planes[0]
    x_axis, y_axis = plate.frame()
    beam = beam_from_phi(profile.sensor_phi)
    limits = profile.joint_limits
    for target, segment in zip(plan.targets, plan.segments):
        q = joints_from_counts(target.counts, profile.zero, profile.gain, profile.coupling)
        assert np.all((q >= limits[:, 0]) & (q <= limits[:, 1]))
        o, z = beam_in_base(profile.dh, q, profile.sensor_origin, beam)
        t = np.dot(plate.normal, plate.point - o) / np.dot(plate.normal, z)
        assert 70 - 0.5 <= t * 1e3 <= 90 + 0.5
        u, v = np.dot(o + t * z - plate.point, x_axis), np.dot(o + t * z - plate.point, y_axis)
        assert 0 < u < plate.size[0] and 0 < v < plate.size[1]
        assert np.degrees(np.arccos(-np.dot(z, plate.normal))) <= 30.5
        assert np.array_equal(segment[-1], target.delta) and np.all(segment[-5:] == target.delta)
    assert plan.via_points == sum(len(s) for s in plan.segments)
    assert plan.duration_s == pytest.approx(plan.via_points * 0.01 + 20 * plan.read_s)


def test_perpendicular_fixed_distance_poses(profile):
    plan = plan_path(profile, RobotPosition(start_counts(profile), np.zeros(6, int)), "samples", count=5,
                     fixed_distance_mm=80.0, random_orientation=False, seed=1)
    plate = profile.planes[0]
    for target in plan.targets:
        o, z = beam_in_base(profile.dh, target.joints, profile.sensor_origin, beam_from_phi(profile.sensor_phi))
        assert np.dot(z, -plate.normal) == pytest.approx(1.0, abs=1e-6)
        assert target.distance_mm == 80.0


def test_collision_check_finds_the_head_in_the_plate_and_the_table(profile):
    model = CollisionModel(profile)
    q = calibration_joints(profile)
    assert model.collisions(q) == [""]
    plate = profile.planes[0]
    from planecal_core.ik import joints_for_beam

    centre = plate.centre
    touching = joints_for_beam(profile.dh, profile.sensor_origin, beam_from_phi(profile.sensor_phi),
                               centre + 0.005 * plate.normal, -plate.normal, q)
    assert "vs plate 1" in model.collisions(touching)[0]
    below = joints_for_beam(profile.dh, profile.sensor_origin, beam_from_phi(profile.sensor_phi),
                            centre - 0.2 * plate.normal, -plate.normal, q)
    assert below is not None and model.collisions(below)[0]
    # Both ends free, the middle through the plate: only a check along the path sees it.
    far = joints_for_beam(profile.dh, profile.sensor_origin, beam_from_phi(profile.sensor_phi),
                          centre + 0.09 * plate.normal + 0.3 * plate.y_axis, -plate.normal, q)
    assert model.collisions(far)[0] == ""
    assert model.path_collision(q, q) is None


def test_path_through_an_obstacle_is_caught_midway(profile):
    data = _profile_dict(profile)
    q = calibration_joints(profile)
    from planecal_core.kinematics import flange2base

    p0 = flange2base(profile.dh, q)[:3, 3]
    q2 = q.copy()
    q2[0] += 0.4
    p1 = flange2base(profile.dh, q2)[:3, 3]
    q_mid = q.copy()
    q_mid[0] += 0.2
    pm = flange2base(profile.dh, q_mid)[:3, 3]
    data["collision"]["table_box"] = [(pm - 0.02).tolist(), (pm + 0.02).tolist()]
    model = CollisionModel(profile_from_dict(data))
    assert model.collisions(np.array([q, q2])) == ["", ""]
    hit = model.path_collision(q, q2)
    assert hit and "vs table" in hit
    assert 5 < int(hit.split(" at ")[1].split("%")[0]) < 95
    assert np.linalg.norm(p1 - p0) > 0.1


def _profile_dict(profile):
    from planecal_core.profile import dict_from_profile

    return dict_from_profile(profile)


def test_colliding_poses_are_replaced_and_counted(profile):
    data = _profile_dict(profile)
    # A head box reaching 40 mm past the beam origin meets the plate at short distances and steep tilts.
    data["sensor"]["head_box"] = [[-0.03, -0.12, 0.14], [0.05, -0.005, 0.2]]
    tight = profile_from_dict(data)
    plan = plan_path(tight, RobotPosition(start_counts(tight), np.zeros(6, int)), "samples", count=10, seed=2)
    assert len(plan) == 10 and plan.rejected > 0
    model = CollisionModel(tight)
    q_prev = calibration_joints(tight)
    for target in plan.targets:
        assert model.path_collision(q_prev, target.joints) is None
        q_prev = target.joints


def test_home_and_calibration_moves(profile):
    ref = np.rint(profile.zero).astype(np.int64)
    to_cal = plan_path(profile, RobotPosition(ref, np.zeros(6, int)), "calibration")
    assert len(to_cal) == 1 and not to_cal.reads_laser
    assert np.array_equal(to_cal.targets[0].counts, start_counts(profile))
    back = plan_path(profile, RobotPosition(ref, to_cal.targets[0].delta), "home")
    assert np.array_equal(back.segments[0][-1], np.zeros(6))


def test_bad_plan_input_is_one_clear_error(profile):
    ref = start_counts(profile)
    with pytest.raises(InputError, match="fixed distance"):
        plan_path(profile, RobotPosition(ref, np.zeros(6, int)), "samples", count=3, fixed_distance_mm=120)
    with pytest.raises(InputError, match="path kind"):
        plan_path(profile, RobotPosition(ref, np.zeros(6, int)), "dance")
    with pytest.raises(InputError, match="planes"):
        parse_planes("1,3", 1)
    assert parse_planes("all", 2) == [0, 1]


def test_profile_with_only_contract_keys_still_loads_and_plans(profile):
    data = _profile_dict(profile)
    for name in ("sampling", "connection", "collision"):
        data.pop(name)
    data["sensor"].pop("head_box")
    data["sensor"].pop("adapter_box")
    bare = profile_from_dict(data)
    assert bare.sampling.cone_deg == 30.0
    plan = plan_path(bare, RobotPosition(start_counts(profile), np.zeros(6, int)), "samples", count=3, seed=0)
    assert len(plan) == 3


def test_several_planes_are_visited_in_turn(profile):
    data = _profile_dict(profile)
    second = dict(data["plane"][0])
    second["name"] = "second plate"
    second["point"] = [data["plane"][0]["point"][0] + 0.45] + list(data["plane"][0]["point"][1:])
    data["plane"].append(second)
    two = profile_from_dict(data)
    plan = plan_path(
        two,
        RobotPosition(start_counts(two), np.zeros(6, int)),
        "samples",
        count=4,
        planes=parse_planes("all", 2),
        seed=4,
    )
    assert [t.plane for t in plan.targets] == [0] * 4 + [1] * 4
    resumed = plan_path(
        two, RobotPosition(start_counts(two), np.zeros(6, int)), "samples", count=4, planes=[0, 1], seed=4, skip=6
    )
    assert [t.plane for t in resumed.targets] == [1, 1]


def test_a_resumed_random_plan_does_not_take_the_first_runs_poses_again(profile):
    # Stopped after 2 of 4 samples and resumed with the same seed, the run took poses 1 and 2 again
    # (and never pose 3 and 4): the file held two poses twice.
    position = RobotPosition(start_counts(profile), np.zeros(6, int))
    first = plan_path(profile, position, "samples", count=4, seed=4)
    resumed = plan_path(profile, position, "samples", count=4, seed=4, skip=2)
    assert len(resumed.targets) == 2
    taken = [t.counts for t in first.targets[:2]]
    for target in resumed.targets:
        assert min(np.abs(target.counts - c).max() for c in taken) > 1000
    # The same resumed plan for the same seed and skip: a resumed run is reproducible.
    again = plan_path(profile, position, "samples", count=4, seed=4, skip=2)
    np.testing.assert_array_equal([t.counts for t in again.targets], [t.counts for t in resumed.targets])


def test_plans_that_cannot_be_made_are_planning_errors_not_input_errors(profile):
    data = _profile_dict(profile)
    data["sampling"].pop("calibration_position_deg")
    data["plane"][0]["point"] = [v + 20.0 for v in data["plane"][0]["point"]]  # 20 m away: out of reach
    far = profile_from_dict(data)
    here = RobotPosition(start_counts(profile), np.zeros(6, int))
    with pytest.raises(PlanningError, match="calibration_position_deg: missing") as info:
        plan_path(far, here, "calibration")
    assert info.value.exit_code == 1 and not isinstance(info.value, InputError)
    with pytest.raises(PlanningError, match="plane 1: no pose looking at the plate"):
        plan_path(far, here, "samples", count=2)
    with pytest.raises(InputError) as info:
        plan_path(far, here, "samples", count=0)
    assert info.value.exit_code == 2


def test_the_robot_position_is_all_a_plan_needs(profile):
    here = RobotPosition(start_counts(profile), np.zeros(6, int), period=0.002)
    plan = plan_path(profile, here, "home")
    assert plan.kind is PlanKind.HOME and plan.period == 0.002
    assert np.array_equal(plan.reference, here.reference) and np.array_equal(plan.start_delta, here.delta)
    assert not here.reference.flags.writeable and np.array_equal(here.counts, start_counts(profile))
