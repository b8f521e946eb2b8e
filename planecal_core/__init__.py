"""planecal: joint-offset calibration of industrial robots on a plane.

The public API::

    profile = load_profile("profiles/nachi_mc70.toml")
    samples = load_samples("samples.txt", profile)
    result = calibrate(profile, samples)
    result.to_dict()
"""

from .calibration import CalibrationResult, calibrate
from .encoder import counts_from_joints, joints_from_counts
from .errors import DeviceError, InputError, ModelError, PlanecalError
from .kinematics import flange2base, flange2base_transforms, geometric_jacobians
from .model import ParameterLayout, SystemModel, actuators_from_counts
from .plane import n_tilde_from_point_normal, point_normal_from_n_tilde
from .profile import Plane, Profile, load_profile, save_profile
from .samples import SampleSet, SampleWriter, load_samples
from .sensor import beam_from_phi

__all__ = [
    "CalibrationResult",
    "DeviceError",
    "InputError",
    "ModelError",
    "ParameterLayout",
    "PlanecalError",
    "Plane",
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
    "load_profile",
    "load_samples",
    "n_tilde_from_point_normal",
    "point_normal_from_n_tilde",
    "save_profile",
]
