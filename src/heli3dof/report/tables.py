"""The report's tables and the formatting of its numbers: one row per experiment in
metrics.csv and metrics.md, and the helpers every section formats its cells with."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from ..analysis.report_numbers import FINAL_WINDOW, TOL
from ..analysis.rows import partial_note
from ..model.disturbances import ANGLE_AXES as AXES

if TYPE_CHECKING:
    from ..studies.paper import Run

GREEK = {"eps": "ε", "psi": "ψ", "theta": "θ"}
ESTIMATE_LABELS = {
    "P_eps_J": "P̂_ε,1 = J_ε/L_a",
    "P_eps_G": "P̂_ε,2 = G/L_a",
    "P_psi": "P̂_ψ = J_ψ/L_a",
    "P_theta": "P̂_θ = J_θ/L_h",
}

CSV_COLUMNS = (
    "experiment", "figure", "success", "message", "t_fail",
    "sigma_e", "sigma_c", "sigma_e_eps", "sigma_e_psi", "sigma_e_theta",
    "sigma_c_v1", "sigma_c_v2", "sigma_c_u2",
    "max_abs_e_eps", "max_abs_e_psi", "max_abs_e_theta",
    "rms_e_eps", "rms_e_psi", "rms_e_theta",
    "final_abs_e_eps", "final_abs_e_psi", "final_abs_e_theta",
    "settling_eps", "settling_psi", "settling_theta",
    "saturation_fraction",
    "P_eps_J_rel_error", "P_eps_G_rel_error", "P_psi_rel_error", "P_theta_rel_error",
)  # fmt: skip


def fmt(value, digits: int = 3) -> str:
    """A number for the report: ``digits`` significant digits, "–" for None or NaN, "∞",
    booleans as yes/no, integers in full."""
    if value is None:
        return "–"
    if isinstance(value, bool | np.bool_):
        return "yes" if value else "no"
    if isinstance(value, int | np.integer):
        return str(int(value))
    value = float(value)
    if math.isnan(value):
        return "–"
    if math.isinf(value):
        return "∞" if value > 0 else "−∞"
    if value == 0:
        return "0"
    return f"{value:.{digits}g}"


def measured(row: dict, key: str = "sigma_e", digits: int = 4) -> str:
    """``fmt`` of ``row[key]``, marked "(partial: lost at 4.13 s)" for a run that lost control
    (its σ_e covers only the seconds before the loss)."""
    note = partial_note(row)
    text = fmt(row.get(key), digits)
    return f"{text} ({note})" if note else text


def pct(value) -> str:
    """A fraction as a percentage, 3 significant digits ("–" for None or NaN)."""
    return "–" if value is None or math.isnan(value) else f"{100 * value:.3g} %"


def fmt_tuple(values, digits: int = 4) -> str:
    """Values as "(a, b, c)", each with ``fmt``."""
    return "(" + ", ".join(fmt(v, digits) for v in values) + ")"


def _cell(text) -> str:
    """Text for a Markdown table cell (pipes escaped, newlines as spaces)."""
    return str(text).replace("|", "\\|").replace("\n", " ")


def markdown_table(header: list[str], rows: list[list]) -> str:
    """A Markdown table."""
    lines = ["| " + " | ".join(_cell(h) for h in header) + " |"]
    lines.append("|" + "|".join("---" for _ in header) + "|")
    lines += ["| " + " | ".join(_cell(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def csv_value(value) -> str:
    """A value for a CSV cell: empty for None and NaN, floats with 10 significant digits."""
    if value is None:
        return ""
    if isinstance(value, bool | np.bool_):
        return str(bool(value))
    if isinstance(value, int | np.integer):
        return str(int(value))
    if isinstance(value, float | np.floating):
        value = float(value)
        if math.isnan(value):
            return ""
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return f"{value:.10g}"
    return str(value)


def metrics_rows(runs: list[Run]) -> tuple[list[str], list[list[str]]]:
    """Header and rows of metrics.csv: CSV_COLUMNS, then any further metric of the runs."""
    extra = []
    for run in runs:
        for key in run.result.metrics():
            if key not in CSV_COLUMNS and key not in extra:
                extra.append(key)
    header = [*CSV_COLUMNS, *extra]
    rows = [[csv_value(run.measured.get(k)) for k in header] for run in runs]
    return header, rows


def metrics_markdown(runs: list[Run]) -> str:
    """The metrics as two Markdown tables, one row per experiment."""
    a_head = ["experiment", "kept control", "σ_e [rad² s]", "σ_c [N² s]", "σ_e ε / ψ / θ",
              "max |e| ε / ψ / θ [rad]", "RMS e ε / ψ / θ [rad]", "message"]  # fmt: skip
    estimates = [f"rel. error {ESTIMATE_LABELS[k].split(' =')[0]}" for k in ESTIMATE_LABELS]
    b_head = ["experiment", "settling ε / ψ / θ [s]", "final |e| ε / ψ / θ [rad]", "saturated",
              *estimates]  # fmt: skip

    def triple(m, prefix):
        return " / ".join(fmt(m.get(f"{prefix}_{a}")) for a in AXES)

    a_rows, b_rows = [], []
    for run in runs:
        m = run.measured
        a_rows.append([m["experiment"], fmt(m["success"]), measured(m, "sigma_e"),
                       measured(m, "sigma_c"), triple(m, "sigma_e"), triple(m, "max_abs_e"),
                       triple(m, "rms_e"), m["message"]])  # fmt: skip
        rel = [pct(m.get(f"{k}_rel_error", math.nan)) for k in ESTIMATE_LABELS]
        b_rows.append([m["experiment"], triple(m, "settling"), triple(m, "final_abs_e"),
                       pct(m.get("saturation_fraction")), *rel])  # fmt: skip
    return (
        "Tracking and control effort (σ_e, σ_c of Eq. 15):\n\n"
        + markdown_table(a_head, a_rows)
        + f"\n\nSettling into ±{TOL} rad after each event of the axis (∞: not settled before "
        f"the next event), largest |e| over the last {FINAL_WINDOW:g} s, fraction of samples "
        "with a clipped control signal, and final relative error of each estimate:\n\n"
        + markdown_table(b_head, b_rows)
        + "\n"
    )
