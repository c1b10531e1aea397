"""One metric row per run: what every table, CSV and summary of heli3dof reports about it.

``result_row`` is the row of a ``SimResult`` (success, message, time control was lost, every
metric of ``analysis.metrics.run_metrics`` and σ_e of roll and yaw alone); ``batch_columns``
the same quantities as columns over the runs of a ``BatchResult`` (the in-loop metrics).
"""

from __future__ import annotations

import numpy as np

from ..sim.metrics import METRIC_NAMES


def result_row(result, events=(), tol: float = 0.02) -> dict:
    """success, message, t_fail [s or None], the metrics and ``sigma_e_eps_psi``."""
    m = result.metrics(events, tol)
    m["sigma_e_eps_psi"] = m["sigma_e_eps"] + m["sigma_e_psi"]
    return {"success": result.success, "message": result.message, "t_fail": result.t_fail, **m}


def batch_columns(batch) -> dict[str, np.ndarray]:
    """success, message, t_fail [s, NaN if kept], σ_e, σ_c and ``METRIC_NAMES`` per run."""
    m = batch.metrics
    col = {name: m[:, i] for i, name in enumerate(METRIC_NAMES)}
    return {
        "success": batch.success,
        "message": np.array(batch.messages(), dtype=object),
        "t_fail": np.where(batch.success, np.nan, batch.samples * batch.dt),
        "sigma_e": col["sigma_e_eps"] + col["sigma_e_psi"] + col["sigma_e_theta"],
        "sigma_c": col["sigma_c_v1"] + col["sigma_c_v2"] + col["sigma_c_u2"],
        **col,
    }


def partial_note(row: dict) -> str:
    """ "" for a run that kept control; else "partial: lost at 4.13 s": its σ_e and σ_c cover
    only the seconds before the loss and are not comparable with a whole run's."""
    if row.get("success", True):
        return ""
    t = row.get("t_fail")
    when = f" at {t:.3g} s" if t is not None and np.isfinite(t) else ""
    return f"partial: lost{when}"


def measured_cell(row: dict, key: str = "sigma_e", digits: int = 4) -> str:
    """A metric of ``row`` for a table: the number, and for a lost run "(partial: lost at
    4.13 s)" after it."""
    value = row.get(key)
    text = "–" if value is None or not np.isfinite(value) else f"{value:.{digits}g}"
    note = partial_note(row)
    return f"{text} ({note})" if note else text


def kept_first(rows: list[dict]) -> list[dict]:
    """``rows`` with every run that kept control before every run that lost it, otherwise in
    their order (a table never lists a lost run ahead of a kept one)."""
    return sorted(rows, key=lambda r: not r.get("success", True))
