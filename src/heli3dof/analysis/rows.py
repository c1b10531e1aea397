"""One metric row per run: what every table, CSV and summary of heli3dof reports about it.

``result_row`` is the row of a ``SimResult`` (success, message, time control was lost, every
metric of ``analysis.run_metrics.run_metrics`` and σ_e of roll and yaw alone); ``batch_columns``
the same quantities as columns over the runs of a ``BatchResult`` (the in-loop metrics).
"""

from __future__ import annotations

import numpy as np

from ..sim.metric_kernels import METRIC_NAMES

AXES = ("eps", "psi", "theta")


def result_row(result, events=(), tol: float = 0.02) -> dict:
    """success, message, t_fail [s or None], ``tracked`` and ``tracking`` (``tracking``), the
    metrics and ``sigma_e_eps_psi``. A run whose σ_e or σ_c is not finite (NaN recorded
    signals) is never a success, whatever its status."""
    m = result.metrics(events, tol)
    m["sigma_e_eps_psi"] = m["sigma_e_eps"] + m["sigma_e_psi"]
    success, message = result.success, result.message
    if success and not (np.isfinite(m["sigma_e"]) and np.isfinite(m["sigma_c"])):
        success, message = False, f"{message}, but sigma_e or sigma_c is not finite"
    tracked, how = tracking(m, success, tol)
    return {"success": success, "message": message, "t_fail": result.t_fail,
            "tracked": tracked, "tracking": how, **m}  # fmt: skip


def tracking(m: dict, success: bool, tol: float = 0.02) -> tuple[bool, str]:
    """Whether a run tracked, and why: it kept control and, after every reference step and
    state jump (``Scenario.events``), each error (ε, ψ and θ − θ*) came back within ``tol``
    [rad] and stayed there until the next event and the end (``settling_<axis>`` finite)."""
    if not success:
        return False, "did not track: lost control"
    late = [a for a in AXES if not np.isfinite(m[f"settling_{a}"])]
    if late:
        return False, (f"did not track: the {'/'.join(late)} error does not settle within "
                       f"{tol:g} rad after every step")  # fmt: skip
    return True, f"tracked: every error settles within {tol:g} rad after each step"


def batch_columns(batch) -> dict[str, np.ndarray]:
    """success, message, t_fail [s, NaN if kept], σ_e, σ_c and ``METRIC_NAMES`` per run."""
    m = batch.metrics
    col = {name: m[:, i] for i, name in enumerate(METRIC_NAMES)}
    finite = np.isfinite(col["sigma_e_eps"] + col["sigma_e_psi"] + col["sigma_e_theta"])
    finite &= np.isfinite(col["sigma_c_v1"] + col["sigma_c_v2"] + col["sigma_c_u2"])
    return {
        "success": batch.success & finite,  # a NaN σ_e is never a success
        "message": np.array(
            [
                t if ok else f"{t}, but sigma_e or sigma_c is not finite"
                for t, ok in zip(batch.messages(), finite | ~batch.success, strict=True)
            ],
            dtype=object,
        ),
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
