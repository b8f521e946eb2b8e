"""The app's screens: profile picker, sampling, optimization, analysis, and the file dialog."""

from .analysis import AnalysisScreen
from .optimization import OptimizationScreen
from .path_dialog import PathDialog
from .profiles import ProfileScreen
from .sampling import SamplingScreen

__all__ = ["AnalysisScreen", "OptimizationScreen", "PathDialog", "ProfileScreen", "SamplingScreen"]
