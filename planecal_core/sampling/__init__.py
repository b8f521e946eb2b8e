"""Sampling: plans of moves, of random or given poses, and running them on a cell.

The API the TUI codes against (no domain logic of its own needed)::

    from planecal_core.hal import CellSpec, open_cell
    from planecal_core.sampling import measure_distance_bias, parse_planes, plan_for_cell, run_plan

    # 1. open a cell: simulated or real (the profile's [connection] has defaults)
    cell = open_cell(profile, robot="sim:7")
    cell = open_cell(profile, robot="udp://192.168.0.2:5555?local_port=5556",
                     laser="serial:///dev/ttyUSB0?baud=115200")
    cell = open_cell(profile, CellSpec.from_options(rt="192.168.0.2", connection=profile.connection))
    # 2. the laser read test
    cell.read_laser()                       # mm, or None when out of range
    cell.status()                           # CellStatus: counts, joints, laser, connection, fault
    # 3. a path: PlanKind "home", "calibration", "samples" or "poses" (after
    #    the calibration move, measure_distance_bias(cell) keeps a mis-mounted
    #    sensor in range; planning and that stable read block for ~1 s: call
    #    them from a worker); plan_for_cell(cell, ...) is
    #    plan_path(cell.profile, robot_position(cell), ...), and a
    #    RobotPosition travels to a planner's process where a cell cannot
    plan = plan_for_cell(cell, "samples", count=30, fixed_distance_mm=0.0,
                         random_orientation=True, planes=parse_planes("all", 1),
                         distance_bias_mm=measure_distance_bias(cell))
    plan.via_points, plan.duration_s, plan.rejected   # messages, seconds, collided poses
    #    or given poses (planecal plan's), visited in order; one that collides
    #    or breaks a joint limit is left out: plan.skipped (SkippedPose: index,
    #    reason), counted in plan.rejected / plan.unreachable
    poses = load_poses("poses.txt", profile)          # planecal_core.samples
    plan = plan_for_cell(cell, "poses", poses=(poses.counts, poses.planes),
                         planes=parse_planes("all", 1), distance_bias_mm=measure_distance_bias(cell))
    # 4. run it in the hardware layer's threads, samples appended as they come
    run = run_plan(cell, plan, out="samples.txt")   # resume=True continues a file
    #    (plan it with skip=rows already in the file: random poses leave out the
    #    first `skip`; given poses the first `skip` a run from the same start took)
    run.snapshot()      # RunSnapshot: reference/current counts, joints (rad),
                        # laser_mm, connection, done/total, eta_s, samples,
                        # bad_reads, fault, finished  -- poll at ~10 Hz
    run.events.get_nowait()   # RunEvent(RunEventKind.SAMPLE, row=SampleRow) | (FAULT, message) | (DONE)
    run.stop()          # freezes the commanded delta within one 10 ms cycle
    cell.close()        # stops any motion, closes both devices

Losing a device stops the motion: the motion loop holds the last delta, the
run ends with the fault's message and every sample so far is on disk. A plan
that cannot be made raises `PlanningError`; bad options raise `InputError`.
The software is not the safety device: the teach pendant's enabling switch
is (seed 7.3.1); the robot moves only while it is held.

Without the real-time loop: `planecal_core.sim.simulate_samples`
(``planecal simulate``), on random poses or, with ``poses=(counts,
planes)``, on given ones.
"""

from __future__ import annotations

from typing import Unpack

from ..errors import DeviceError
from ..hal.cell import Cell, ConnectionState
from .laser_read import LaserRead, ReadReason, stable_read
from .planner import (
    KINDS,
    MAX_RANDOM_POSES,
    GivenPoses,
    Plan,
    PlanKind,
    PlanOptions,
    PlanTarget,
    RobotPosition,
    SkippedPose,
    calibration_counts,
    calibration_joints,
    check_fixed_distance,
    check_pose_count,
    distance_bias_mm,
    parse_planes,
    plan_path,
    predicted_distance_mm,
)
from .runner import RunEvent, RunEventKind, RunOptions, RunPhase, RunSnapshot, SampleRow, SamplingRun, run_plan
from .steps import DWELL_CYCLES, step_rows, via_point_count, with_dwell


def robot_position(cell: Cell) -> RobotPosition:
    """Where `cell`'s robot is now, for `plan_path`.

    Raises
    ------
    DeviceError
        When the cell has faulted or has not answered yet.
    """
    if cell.fault is not None:
        raise cell.fault
    status = cell.motion.status
    if status is None:
        raise DeviceError("robot: no encoder reading yet")
    return RobotPosition(status.reference, cell.motion.delta, cell.motion.period)


def measure_distance_bias(cell: Cell, plane: int = 0) -> float:
    """Stable read at the robot's pose minus the nominal distance there, mm (0 when out of range).

    Take it at the calibration position and pass it to `plan_for_cell`.

    Raises
    ------
    DeviceError
        The laser does not answer, or the robot has not answered yet.
    """
    s = cell.profile.sampling
    read = stable_read(cell.read_laser, cell.motion.period, s.buffer_size, s.stable_spread_mm,
                       s.max_out_of_range)
    status = cell.motion.status
    if status is None:
        raise DeviceError("robot: no encoder reading yet")
    return distance_bias_mm(cell.profile, status.current, read.distance_mm, plane)


def plan_for_cell(cell: Cell, kind: PlanKind | str, **options: Unpack[PlanOptions]) -> Plan:
    """`plan_path` from where `cell`'s robot is now; `options` as `plan_path`'s.

    Raises
    ------
    DeviceError
        When the cell has not answered yet or has faulted.
    InputError, PlanningError
        From `plan_path`.
    """
    return plan_path(cell.profile, robot_position(cell), kind, **options)


__all__ = [
    "DWELL_CYCLES",
    "KINDS",
    "MAX_RANDOM_POSES",
    "ConnectionState",
    "GivenPoses",
    "LaserRead",
    "Plan",
    "PlanKind",
    "PlanOptions",
    "PlanTarget",
    "ReadReason",
    "RobotPosition",
    "RunEvent",
    "RunEventKind",
    "RunOptions",
    "RunPhase",
    "RunSnapshot",
    "SampleRow",
    "SamplingRun",
    "SkippedPose",
    "calibration_counts",
    "calibration_joints",
    "check_fixed_distance",
    "check_pose_count",
    "distance_bias_mm",
    "measure_distance_bias",
    "parse_planes",
    "plan_for_cell",
    "plan_path",
    "predicted_distance_mm",
    "robot_position",
    "run_plan",
    "stable_read",
    "step_rows",
    "via_point_count",
    "with_dwell",
]
