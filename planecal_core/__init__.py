"""planecal: joint-offset calibration of industrial robots on a plane.

The public API::

    profile = load_profile("profiles/nachi_mc70.toml")
    samples = load_samples("samples.txt", profile)   # .joints in .joint_unit: counts, or angles (rad)
    result = calibrate(profile, samples)   # options=replace(solver_options(profile), ...)
    result.to_dict()
    poses = load_poses("poses.txt", profile)   # .counts, .planes: poses to sample
    profile.sampling.buffer_size, profile.planes[0].n_tilde   # frozen sections, plates
    truth = load_truth("truth.json")           # a cell's hidden truth (simulated cell)
"""

from .calibration import CalibrationResult, calibrate, solver_options
from .encoder import counts_from_joints, joints_from_counts
from .errors import DeviceError, FitError, InputError, ModelError, PlanecalError, PlanningError
from .kinematics import flange2base, flange2base_transforms, geometric_jacobians
from .model import (
    Parameter,
    ParameterKind,
    ParameterLayout,
    SystemModel,
    actuators_from_counts,
    actuators_from_samples,
    joints_from_samples,
)
from .plane import Plate, distances_to_plane, n_tilde_from_point_normal, point_normal_from_n_tilde
from .profile import Profile, load_profile, save_profile
from .samples import JointUnit, PoseSet, SampleSet, SampleWriter, load_poses, load_samples, save_poses
from .sensor import beam_from_phi
from .solver import SolverOptions
from .truth import CellTruth, load_truth, save_truth

__all__ = [
    "CalibrationResult",
    "CellTruth",
    "DeviceError",
    "FitError",
    "InputError",
    "JointUnit",
    "ModelError",
    "Parameter",
    "ParameterKind",
    "ParameterLayout",
    "PlanecalError",
    "PlanningError",
    "Plate",
    "PoseSet",
    "Profile",
    "SampleSet",
    "SampleWriter",
    "SolverOptions",
    "SystemModel",
    "actuators_from_counts",
    "actuators_from_samples",
    "beam_from_phi",
    "calibrate",
    "counts_from_joints",
    "distances_to_plane",
    "flange2base",
    "flange2base_transforms",
    "geometric_jacobians",
    "joints_from_counts",
    "joints_from_samples",
    "load_poses",
    "load_profile",
    "load_samples",
    "load_truth",
    "n_tilde_from_point_normal",
    "point_normal_from_n_tilde",
    "save_poses",
    "save_profile",
    "save_truth",
    "solver_options",
]
