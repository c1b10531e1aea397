"""Section "Metrics": the metrics of every experiment (also in metrics.csv and metrics.md)."""

from __future__ import annotations

from ..context import ReportContext
from ..tables import metrics_markdown

TITLE = "Metrics"


def render(ctx: ReportContext) -> str:
    return (
        "Also in `metrics.csv` (one row per experiment, full precision) and `metrics.md`.\n\n"
        + metrics_markdown(ctx.runs).rstrip("\n")
    )
