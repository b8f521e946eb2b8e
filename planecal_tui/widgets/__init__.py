"""The app's widgets, one per module, each styled by the ``.tcss`` beside it."""

from .cell_settings import CellSettings
from .cell_state import CellState
from .joint_readout import JointReadout
from .parameter_table import ParameterTable
from .plate_counts import PlateCounts
from .plot_view import PlotView
from .quality_report import QualityReport
from .result_summary import ResultSummary
from .run_progress import RunProgress
from .safety_banner import SafetyBanner
from .sample_table import SampleTable
from .toggles import Check, Choice
from .zero_table import ZeroTable

__all__ = [
    "CellSettings",
    "CellState",
    "Check",
    "Choice",
    "JointReadout",
    "ParameterTable",
    "PlateCounts",
    "PlotView",
    "QualityReport",
    "ResultSummary",
    "RunProgress",
    "SafetyBanner",
    "SampleTable",
    "ZeroTable",
]

from .bootstrap_table import BootstrapTable
from .gauge_table import GaugeTable
from .holdout_table import HoldoutTable

__all__ += ["BootstrapTable", "GaugeTable", "HoldoutTable"]
