"""Numbers computed after a run from what it recorded (never inside the engine): the
Lyapunov functions of Theorem 1, the flat dict of every number the report's verdicts and
tables use (``measure``), and the same for the rows of a controller comparison."""

from __future__ import annotations

import math

import numpy as np

from ..model.disturbances import ANGLE_AXES

#: Settling band for every tracking error [rad].
TOL = 0.02
#: "Final" error: the largest |e| over the last FINAL_WINDOW seconds of a run [s].
FINAL_WINDOW = 1.0
#: Start-up transient ignored by the "late" errors [s] (high-precision tracking of the sines).
PRECISION_SKIP = 5.0
#: Start window in which the saturation of the initial-condition run is measured [s].
IC_SATURATION_WINDOW = 0.2
#: A per-sample change of V counts as an increase above this fraction of max(1, |V|).
LYAPUNOV_REL = 1e-12
#: |e_θ| below this counts as "θ = θ*" for the Lyapunov diagnostics [rad].
THETA_MATCH = 0.01


def lyapunov(result) -> dict[str, np.ndarray]:
    """Theorem 1's Lyapunov functions along ``result`` from its recorded s and P̂, through
    its controller's ``lyapunov(signals, true_params)`` (empty if the controller has none or
    did not record them). The true parameters come from the run's plant (``result.info``):
    this is analysis, the controller never sees them."""
    controller = result.info.controller
    if not hasattr(controller, "lyapunov"):
        return {}
    return controller.lyapunov(result.signals, result.info.true_params)


def max_or_nan(values) -> float:
    """The largest of ``values``, NaN when there are none."""
    values = np.asarray(values, float)
    return float(np.max(values)) if values.size else math.nan


def min_or_nan(values) -> float:
    """The smallest of ``values``, NaN when there are none."""
    values = np.asarray(values, float)
    return float(np.min(values)) if values.size else math.nan


def sign_changes(values) -> int:
    """How often the nonzero samples of ``values`` change sign."""
    values = np.asarray(values)
    signs = np.sign(values[values != 0])
    return int(np.count_nonzero(np.diff(signs))) if signs.size else 0


def final_window(t: np.ndarray) -> np.ndarray:
    """The samples of the last FINAL_WINDOW seconds."""
    return t >= t[-1] - FINAL_WINDOW - 1e-9 if t.size else np.zeros(0, bool)


def _overshoot(scenario, result, events) -> float:
    """Largest opposite-sign excursion of a jumped angle's error after its jump, relative to
    the jump, until that axis's next event (NaN if no angle jump happened within the run)."""
    t, e = result.t, result.errors
    worst = math.nan
    for jump in scenario.disturbances.jumps:
        if jump.axis not in ANGLE_AXES or not t.size or jump.time > t[-1] or jump.value == 0:
            continue
        i = ANGLE_AXES.index(jump.axis)
        later = [v for v in events[jump.axis] if v > jump.time]
        stop = min(later) if later else math.inf
        inside = (t >= jump.time - 1e-9) & (t < stop)
        if not inside.any():
            continue
        excursion = max(0.0, max_or_nan(-math.copysign(1.0, jump.value) * e[inside, i]))
        worst = excursion / abs(jump.value) if math.isnan(worst) else max(worst, excursion)
    return worst


def measure(scenario, result) -> dict:
    """Every number the verdicts and tables use, from one run (a flat dict): the run's
    metrics (σ_e, σ_c of Eq. 15, settling into ±TOL after the scenario's events, ...), the
    final errors (last FINAL_WINDOW s) and late errors (after PRECISION_SKIP s) per axis, the
    saturation at the start and the end, the overshoot after the state jumps, sign changes of
    v1, the largest θ* acceleration, the extremes of u1 and ``lyapunov_stats``."""
    events = scenario.events()
    m: dict = {
        "experiment": scenario.name,
        "figure": scenario.figure,
        "success": bool(result.success),
        "message": result.message,
        "t_fail": result.t_fail,
        "duration": float(scenario.duration),
    }
    m.update(result.metrics(events, tol=TOL))
    t, e, n = result.t, result.errors, result.t.size
    final = final_window(t)
    late = t >= PRECISION_SKIP - 1e-9 if n else np.zeros(0, bool)
    for i, axis in enumerate(ANGLE_AXES):
        m[f"final_abs_e_{axis}"] = max_or_nan(np.abs(e[final, i]))
        m[f"late_max_abs_e_{axis}"] = max_or_nan(np.abs(e[late, i]))
    m["final_abs_e"] = max_or_nan([m[f"final_abs_e_{a}"] for a in ANGLE_AXES])
    m["late_max_abs_e"] = max_or_nan([m[f"late_max_abs_e_{a}"] for a in ANGLE_AXES])
    m["settling"] = max_or_nan([m[f"settling_{a}"] for a in ANGLE_AXES])
    rel = {k[: -len("_rel_error")]: v for k, v in m.items() if k.endswith("_rel_error")}
    m["max_estimate_error"] = max_or_nan(list(rel.values()))
    sat = result.signals.get("saturated", np.zeros(n))
    start = t < IC_SATURATION_WINDOW if n else np.zeros(0, bool)
    m["saturation_start"] = float(np.mean(sat[start])) if start.any() else math.nan
    m["saturation_final"] = float(np.mean(sat[final])) if final.any() else math.nan
    m["overshoot"] = _overshoot(scenario, result, events)
    m["v1_sign_changes"] = sign_changes(result.signals.get("v1", np.zeros(n)))
    m["max_abs_ddtheta_cmd"] = max_or_nan(np.abs(result.signals.get("ddtheta_cmd", np.zeros(0))))
    m["min_u1"] = float(np.min(result.u[:, 0])) if n else math.nan
    m["max_abs_u1"] = max_or_nan(np.abs(result.u[:, 0]))
    m.update(lyapunov_stats(result))
    return m


def lyapunov_stats(result) -> dict:
    """Per-sample changes of V_weighted (and V) split by saturation and by θ ≈ θ*.

    The step from sample k to k + 1 is driven by the inputs held from sample k, so it is
    classified by the saturation flag and |e_θ| at sample k.
    """
    s = result.signals | lyapunov(result)
    if "V_weighted" not in s or result.t.size < 2:
        return {}
    sat = s.get("saturated", np.zeros(result.t.size))[:-1] > 0.5
    match = np.abs(result.errors[:-1, 2]) < THETA_MATCH
    out: dict[str, float] = {}
    for key, name in (("V_weighted", "lyap_w"), ("V", "lyap")):
        v = s[key]
        dv = np.diff(v)
        up = dv > LYAPUNOV_REL * np.maximum(1.0, np.abs(v[:-1]))
        out[f"{name}_steps"] = int(dv.size)
        out[f"{name}_decrease_fraction"] = float(np.mean(dv < 0))
        out[f"{name}_increase_fraction"] = float(np.mean(up))
        out[f"{name}_sat_steps"] = int(np.count_nonzero(sat))
        out[f"{name}_increase_in_sat"] = float(np.mean(up[sat])) if sat.any() else math.nan
        out[f"{name}_increase_outside_sat"] = float(np.mean(up[~sat])) if (~sat).any() else 0.0
        clean = ~sat & match
        out[f"{name}_clean_steps"] = int(np.count_nonzero(clean))
        out[f"{name}_increase_clean"] = float(np.mean(up[clean])) if clean.any() else math.nan
        total = float(np.sum(dv[up]))
        out[f"{name}_increase_share_sat"] = (
            float(np.sum(dv[up & sat]) / total) if total > 0 else math.nan
        )
        out[f"{name}_start"] = float(v[0])
        out[f"{name}_end"] = float(v[-1])
    s_sq = 0.5 * sum(s[k][-1] ** 2 for k in ("s_eps", "s_psi", "s_theta") if k in s)
    if "V" in s and s["V_weighted"][-1] > 0:
        out["lyap_w_param_share_end"] = float((s["V"][-1] - s_sq) / s["V_weighted"][-1])
    out["theta_mismatch_fraction"] = float(np.mean(~match))
    return out


def comparison_rows(comparison, scenario: str) -> dict[str, dict]:
    """Controller -> its row of ``comparison`` (a ``studies.compare.Comparison``) on
    ``scenario``, with what the comparison's verdicts and tables read off the result added:
    final errors (largest |e| over the last FINAL_WINDOW s), total variations of θ* and θ
    [rad], sign changes and minimum of v1, the mean effort rate of the final window, the run
    length [s], the controller configuration, and whether the controller commands a pitch
    θ* (``pitch_command``: its class attribute of that name, True when it has none)."""
    out = {}
    for row in comparison.rows:
        if row["scenario"] != scenario:
            continue
        result = comparison.results[(scenario, row["controller"])]
        t, e, n = result.t, result.errors, result.t.size
        final = final_window(t)
        r = dict(row)
        for i, axis in enumerate(ANGLE_AXES):
            r[f"final_abs_e_{axis}"] = max_or_nan(np.abs(e[final, i]))
        r["final_abs_e"] = max_or_nan([r[f"final_abs_e_{a}"] for a in ANGLE_AXES])
        theta_star = result.signals.get("theta_star", np.zeros(n))
        r["theta_star_variation"] = float(np.abs(np.diff(theta_star)).sum())
        r["theta_variation"] = float(np.abs(np.diff(result.x[:, 2])).sum()) if n else 0.0
        r["theta_range"] = (min_or_nan(result.x[:, 2]), max_or_nan(result.x[:, 2]))
        v1 = result.signals.get("v1", np.zeros(n))
        r["v1_sign_changes"] = sign_changes(v1)
        r["min_v1"] = min_or_nan(v1)
        v2 = result.signals.get("v2", np.zeros(n))
        power = v1**2 + v2**2 + result.u[:, 1] ** 2 if n else np.zeros(0)
        r["final_effort_rate"] = float(np.mean(power[final])) if final.any() else math.nan
        r["duration"] = result.info.duration
        r["config"] = result.info.controller_config
        r["pitch_command"] = bool(getattr(result.info.controller, "pitch_command", True))
        out[row["controller"]] = r
    return out
