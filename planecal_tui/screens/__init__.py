"""The app's screens: profile picker, sampling, optimization, analysis, and the file, confirmation and help dialogs."""

from .analysis import AnalysisScreen
from .confirm import ConfirmDialog
from .help import HelpDialog
from .optimization import OptimizationScreen
from .path_dialog import PathDialog
from .profiles import ProfileScreen
from .sampling import SamplingScreen

__all__ = [
    "AnalysisScreen", "ConfirmDialog", "HelpDialog", "OptimizationScreen", "PathDialog", "ProfileScreen",
    "SamplingScreen",
]
