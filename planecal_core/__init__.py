"""planecal: joint-offset calibration of industrial robots on a plane.

The public API::

    profile = load_profile("profiles/nachi_mc70.toml")
    samples = load_samples("samples.txt", profile)
    result = calibrate(profile, samples)
    result.to_dict()
    poses = load_poses("poses.txt", profile)   # .counts, .planes: poses to sample
"""

from .calibration import CalibrationResult, calibrate
from .encoder import counts_from_joints, joints_from_counts
from .errors import DeviceError, InputError, ModelError, PlanecalError
from .kinematics import flange2base, flange2base_transforms, geometric_jacobians
from .model import ParameterLayout, SystemModel, actuators_from_counts
from .plane import n_tilde_from_point_normal, point_normal_from_n_tilde
from .profile import Plane, Profile, load_profile, save_profile
from .samples import PoseSet, SampleSet, SampleWriter, load_poses, load_samples, save_poses
from .sensor import beam_from_phi

__all__ = [
    "CalibrationResult",
    "DeviceError",
    "InputError",
    "ModelError",
    "ParameterLayout",
    "PlanecalError",
    "Plane",
    "PoseSet",
    "Profile",
    "SampleSet",
    "SampleWriter",
    "SystemModel",
    "actuators_from_counts",
    "beam_from_phi",
    "calibrate",
    "counts_from_joints",
    "flange2base",
    "flange2base_transforms",
    "geometric_jacobians",
    "joints_from_counts",
    "load_poses",
    "load_profile",
    "load_samples",
    "n_tilde_from_point_normal",
    "point_normal_from_n_tilde",
    "save_poses",
    "save_profile",
]
