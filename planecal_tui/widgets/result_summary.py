"""`ResultSummary`: the optimization's outcome in a few lines."""

from __future__ import annotations

from rich.text import Text
from textual.widgets import Static

from planecal_core.calibration import CalibrationResult
from planecal_core.quality import QualityStatus

from ..css import stylesheet
from .quality_report import VERDICTS


class ResultSummary(Static):
    """The quality verdict, how the fit ended, model error before and after, iterations, outliers, warnings."""

    DEFAULT_CSS = stylesheet(__file__)

    def show(self, result: CalibrationResult | None) -> None:
        """Summarize a `CalibrationResult` (None: an empty summary)."""
        if result is None:
            self.update(Text("Open a sample file (ctrl+o), then run the optimization (ctrl+r).", style="dim"))
            return
        rms0, max0 = result.residual_stats(initial=True)
        rms, mx = result.residual_stats()
        word, _, style = VERDICTS[result.quality.status]
        text = Text()
        text.append(f"quality {word}", style=style)
        if result.quality.status is not QualityStatus.OK:
            text.append(": the Quality tab says why")
        text.append("\n")
        text.append(result.reason + "\n", style="bold green" if result.converged else "bold red")
        text.append(f"max |model error| {max0:.4f} mm -> {mx:.4f} mm   (rms {rms0:.4f} -> {rms:.4f} mm)\n")
        text.append(
            f"iterations {result.iterations}   samples used {result.samples_used}   "
            f"outliers eliminated {len(result.outlier_rows)}   bad reads {result.bad_reads}"
        )
        if result.outlier_rows:
            # By file line, as the file's own errors and an editor count them.
            where = result.samples.path.name if result.samples.path is not None else "the samples"
            text.append(f"\noutliers at lines {', '.join(map(str, result.outlier_lines))} of {where}")
        for u in result.unidentifiable:
            text.append(f"\nnot identifiable: {u.message()}", style="yellow")
        for warning in result.warnings:
            if not any(warning == u.message() for u in result.unidentifiable):
                text.append(f"\nwarning: {warning}", style="yellow")
        self.update(text)
