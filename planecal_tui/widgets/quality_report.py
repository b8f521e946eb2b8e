"""`QualityReport`: whether a fit may be trusted, and how well its joints are determined."""

from __future__ import annotations

from rich.text import Text
from textual.widgets import Static

from planecal_core.analysis import Identifiability
from planecal_core.analysis.identifiability import COLLINEAR_LIMIT
from planecal_core.quality import Quality, QualityStatus

from ..css import stylesheet

#: The verdict in words (and a glyph), so that it reads without colour.
VERDICTS = {
    QualityStatus.OK: ("✓ OK", "every quality gate passed", "bold green"),
    QualityStatus.WARNINGS: ("! WARNINGS", "the gates passed; read the warnings before using the zero references",
                             "bold yellow"),
    QualityStatus.FAILED: ("✗ FAILED", "do not enter these zero references into the controller", "bold red"),
}
#: The correlations shown; the report lists them all.
CORRELATIONS_SHOWN = 3


def verdict(quality: Quality) -> str:
    """``FAILED``, ``WARNINGS`` or ``OK``, with its glyph."""
    return VERDICTS[quality.status][0]


class QualityReport(Static):
    """The quality gates' findings, then the identifiability summary of the fit's own samples.

    The summary is `planecal_core.analysis.identifiability_of_result`'s: the
    condition number, each joint's std in mrad, counts and mm at the flange,
    the strongest correlations and the advice.
    """

    DEFAULT_CSS = stylesheet(__file__)

    def show(self, quality: Quality | None, identifiability: Identifiability | None) -> None:
        """Show a fit's `Quality` and `Identifiability` (None: nothing to show yet)."""
        if quality is None:
            self.update(Text("Run the optimization (ctrl+r): its quality and identifiability show here.",
                             style="dim"))
            return
        word, meaning, style = VERDICTS[quality.status]
        text = Text()
        text.append(f"Quality: {word}", style=style)
        text.append(f": {meaning}\n")
        for gate in quality.failed:
            text.append(f"  ✗ {gate.message}\n", style="red")
        for gate in quality.warnings:
            text.append(f"  ! {gate.message}\n", style="yellow")
        if identifiability is not None:
            text.append_text(self._identifiability(identifiability))
        self.update(text)

    @staticmethod
    def _identifiability(summary: Identifiability) -> Text:
        plates = sum(1 for c in summary.plane_counts if c)
        text = Text()
        text.append("\nIdentifiability", style="bold")
        text.append(f" of the {summary.n_samples} samples in use, on {plates} plate(s):\n")
        text.append(f"  condition number {summary.condition_number:.4g} (scaled Jacobian), reading noise "
                    f"{summary.noise * 1e3:.4f} mm\n")
        text.append(f"  {'joint':<6}{'std mrad':>10}{'std counts':>12}{'flange mm':>11}\n", style="bold")
        for joint in summary.joints:
            if joint.std_rad is None or joint.std_counts is None or joint.std_flange_mm is None:
                text.append(f"  q{joint.joint:<5}{'not identifiable':>33}\n", style="yellow")
            else:
                text.append(f"  q{joint.joint:<5}{joint.std_rad * 1e3:>10.4f}{joint.std_counts:>12.2f}"
                            f"{joint.std_flange_mm:>11.4f}\n")
        if summary.collinear:
            text.append(f"  strongest correlations ({len(summary.collinear)} pairs beyond ±{COLLINEAR_LIMIT:g}):\n")
            shown = summary.collinear[:CORRELATIONS_SHOWN]
            width = max(len(p.name) for a, b, _ in shown for p in (a, b))
            for a, b, r in shown:
                text.append(f"    {a.name:<{width}} ~ {b.name:<{width}} {r:+.3f}\n")
            if len(summary.collinear) > CORRELATIONS_SHOWN:
                text.append(f"    ({len(summary.collinear) - CORRELATIONS_SHOWN} more in the report, ctrl+b)\n")
        else:
            text.append(f"  no two parameters correlated beyond ±{COLLINEAR_LIMIT:g}\n")
        for advice in summary.recommendations:
            text.append(f"  advice: {advice}\n", style="yellow")
        text.rstrip()
        return text
