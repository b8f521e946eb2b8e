"""The app's screens: profiles, sampling, optimization, analysis; the file, confirmation, help and plot dialogs."""

from .analysis import AnalysisScreen
from .confirm import ConfirmDialog
from .help import HelpDialog
from .optimization import OptimizationScreen
from .path_dialog import PathDialog
from .plot_dialog import PlotDialog
from .profiles import ProfileScreen
from .sampling import SamplingScreen

__all__ = [
    "AnalysisScreen", "ConfirmDialog", "HelpDialog", "OptimizationScreen", "PathDialog", "PlotDialog",
    "ProfileScreen", "SamplingScreen",
]
