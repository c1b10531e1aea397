"""Why a run misses its claims, read off its recorded signals: when and how a run lost
control (``diagnose_failure``), and what the signals of a run that kept control show
where a claim does not hold (``diagnose_miss``). Markdown, one paragraph per run."""

from __future__ import annotations

import numpy as np

from ..analysis.report_numbers import FINAL_WINDOW, final_window, sign_changes
from ..model.params import REGRESSOR_NAMES
from ..sim.result import SimResult
from .tables import AXES, ESTIMATE_LABELS, GREEK, fmt, pct


def _event_list(scenario) -> list[tuple[float, str]]:
    """(time, description) of the reference steps and state jumps of a scenario."""
    out = []
    for axis in ("eps", "psi"):
        for component in getattr(scenario.reference, axis):
            if not hasattr(component, "levels"):
                continue
            for t, level in zip(component.times, component.levels, strict=True):
                out.append((float(t), f"the {GREEK[axis]}* step to {level:g} rad"))
    for j in scenario.disturbances.jumps:
        unit = "rad" if j.axis in AXES else "rad/s"
        out.append((float(j.time), f"the {j.value:+g} {unit} jump of {GREEK.get(j.axis, j.axis)}"))
    return sorted(out)


def diagnose_failure(scenario, result: SimResult, *, window: float = 0.5) -> str:
    """Markdown: when and why a run lost control, from its recorded signals."""
    if result.success:
        return f"**{scenario.name}** kept control."
    t_fail = result.t_fail if result.t_fail is not None else float("nan")
    lines = [f"**{scenario.name}** lost control: {result.message}."]
    before = [(t, what) for t, what in _event_list(scenario) if t <= t_fail]
    if before:
        t_ev, what = before[-1]
        lines.append(
            f"The last event before was {what} at {t_ev:g} s ({t_fail - t_ev:.2f} s earlier)."
        )
    t, s = result.t, result.signals
    if t.size:
        inside = t >= t_fail - window
        parts = []
        if "saturated" in s:
            parts.append(f"a control signal was clipped in {pct(np.mean(s['saturated'][inside]))}")
        if "theta_star" in s:
            ts = s["theta_star"][inside]
            parts.append(
                f"θ* ranged over [{fmt(ts.min())}, {fmt(ts.max())}] rad and changed sign "
                f"{sign_changes(ts)} times"
            )
        if "ddtheta_cmd" in s:
            parts.append(
                f"the θ* acceleration fed to the pitch loop reached "
                f"{fmt(np.max(np.abs(s['ddtheta_cmd'][inside])))} rad/s²"
            )
        if "v1" in s and "v2" in s:
            parts.append(
                f"|v1| ≤ {fmt(np.max(np.abs(s['v1'][inside])))} N while "
                f"|v2| reached {fmt(np.max(np.abs(s['v2'][inside])))} N"
            )
        names, true = REGRESSOR_NAMES, result.info.true_params
        if "P_theta" in s and "P_theta" in names:
            p_true = true[list(names).index("P_theta")]
            parts.append(f"P̂_θ was {fmt(s['P_theta'][-1])} (true {fmt(p_true)})")
        if parts:
            lines.append(f"In the last {window:g} s before: " + "; ".join(parts) + ".")
        lines.append(
            f"Largest |θ| recorded: {fmt(np.max(np.abs(result.x[:, 2])))} rad, "
            f"|ε|: {fmt(np.max(np.abs(result.x[:, 0])))} rad."
        )
    return " ".join(lines)


def diagnose_miss(scenario, result: SimResult, missed: list[int]) -> str:
    """Markdown: what the signals of a run that kept control show where claims ``missed``
    (their numbers in the claims table) do not hold: saturation, sign flips of v1 and θ*, the θ*
    acceleration fed to the pitch loop, the estimates against their true values, and the
    errors at the end."""
    s, t = result.signals, result.t
    label = "claim" if len(missed) == 1 else "claims"
    lines = [f"**{scenario.name}** ({label} {', '.join(map(str, missed))}):"]
    parts = []
    if "saturated" in s and np.any(s["saturated"]):
        first = t[np.argmax(s["saturated"] != 0)]
        parts.append(f"a control signal was clipped in {pct(np.mean(s['saturated']))} of the "
                     f"samples (first at {first:.2f} s)")  # fmt: skip
    if "v1" in s:
        parts.append(f"v1 changed sign {sign_changes(s['v1'])} times (each flips S of Eq. 5)")
    if "theta_star" in s:
        parts.append(f"θ* changed sign {sign_changes(s['theta_star'])} times")
    if "ddtheta_cmd" in s:
        parts.append(f"the θ* acceleration fed to the pitch loop reached "
                     f"{fmt(np.max(np.abs(s['ddtheta_cmd'])))} rad/s²")  # fmt: skip
    names, true = REGRESSOR_NAMES, result.info.true_params
    estimates = [
        f"{ESTIMATE_LABELS.get(n, n).split(' =')[0]} {fmt(s[n][-1])} (true {fmt(v)}, "
        f"largest |P̂| {fmt(np.max(np.abs(s[n])))})"
        for n, v in zip(names, true, strict=True) if n in s
    ]  # fmt: skip
    if estimates:
        parts.append("at the end " + ", ".join(estimates))
    final = np.max(np.abs(result.errors[final_window(t)]), axis=0)
    parts.append(
        f"in the last {FINAL_WINDOW:g} s max |e| was "
        + ", ".join(f"{GREEK[a]} {fmt(v)}" for a, v in zip(AXES, final, strict=True))
        + " rad"
    )
    return " ".join(lines) + " " + "; ".join(parts) + "."
