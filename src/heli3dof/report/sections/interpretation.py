"""Section "Interpretation choices": every row of docs/design.md's table (what the paper
leaves open) with what the code does, read off the objects that ran, and further choices of
the code."""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING, Any

from ...analysis.report_numbers import FINAL_WINDOW, TOL
from ...controllers import make_controller
from ...controllers.autopilot import SATURATIONS, THETA_DERIVATIVES
from ...studies.paper import COMPARISON_PRESET
from ..context import ReportContext
from ..outline import ref
from ..tables import GREEK, fmt, fmt_tuple, markdown_table

if TYPE_CHECKING:
    from ...studies.paper import Run

TITLE = "Interpretation choices"


def _steps_text(components) -> str:
    parts = []
    for c in components:
        if hasattr(c, "levels"):
            steps = ", ".join(
                f"{lv:g} rad at {t:g} s" for t, lv in zip(c.times, c.levels, strict=True)
            )
            parts.append(f"steps to {steps} through ω_n²/(s+ω_n)², ω_n = {c.omega_n:g} rad/s")
        elif hasattr(c, "amplitude"):
            text = f"{c.amplitude:g} sin({c.frequency:g} t"
            text += f" + {c.phase:g})" if c.phase else ")"
            text += f" + {c.offset:g}" if c.offset else ""
            parts.append(text + " rad")
    return " + ".join(parts) or "zero"


def _reference_text(reference) -> str:
    return f"ε* = {_steps_text(reference.eps)}; ψ* = {_steps_text(reference.psi)}"


def _baselines_text(compared: dict[str, dict] | None) -> str:
    """The 'PID and adaptive SMC' row: what is implemented, its gains, where documented."""

    def config(name):
        if compared and name in compared:
            return compared[name].get("config", {})
        return dataclasses.asdict(make_controller(name))

    pid, smc = config("pid"), config("smc")
    ran = (f"all three are run on the {COMPARISON_PRESET} preset in {ref('comparison')}"
           if compared
           else "the comparison was not run for this report")  # fmt: skip
    return (
        "implemented as our designs through the same autopilot (Eqs. 5–6) and ±20 clipping, "
        "since Li et al. (2015b)'s equations and gains are not in the paper: `pid` — per "
        "axis v = −K_p e − K_i ∫e − K_d •̇ (derivative on the measurement), anti-windup by "
        f"conditional integration, K_p = {fmt_tuple(pid.get('kp', ()))}, K_i = "
        f"{fmt_tuple(pid.get('ki', ()))}, K_d = {fmt_tuple(pid.get('kd', ()))} for (ε, ψ, θ); "
        "`smc` (the paper's adaptive SMC, sign switching) and `smc-boundary` (sat(s/Φ), Φ = "
        f"{fmt_tuple(smc.get('phi', ()))} rad/s) — s = ė + λ e, v = −K s − k̂ sgn(s), adaptive "
        f"switching gain dk̂/dt = γ max(|s| − δ, 0) ≤ k_max, λ = {fmt_tuple(smc.get('lam', ()))}, "
        f"K = {fmt_tuple(smc.get('K', ()))}, γ = {fmt_tuple(smc.get('gamma', ()))}, k_max = "
        f"{fmt_tuple(smc.get('k_max', ()))} N, δ = {fmt_tuple(smc.get('dead_zone', ()))} rad/s; "
        "plus `lqr` with integral action on the linearisation about hover (not in the paper). The "
        "laws and how the gains were chosen are in the module docstrings of "
        f"`heli3dof.controllers.pid`, `.smc`, `.lqr`; {ran}."
    )


def interpretation_rows(
    runs: list[Run], compared: dict[str, dict] | None = None
) -> list[list[str]]:
    """docs/design.md's table, row by row, with what the code actually does (read off the objects);
    ``compared``: the comparison rows (``comparison_rows``), if the comparison was run."""
    by_name = {r.scenario.name: r for r in runs}
    base = by_name.get("nominal", runs[0])
    sc, p = base.scenario, base.scenario.plant
    c = sc.controller
    cfg: dict[str, Any] = {}
    if dataclasses.is_dataclass(c) and not isinstance(c, type):
        cfg = dataclasses.asdict(c)
    fs, dt = float(sc.fs), 1.0 / float(sc.fs)

    def across(key, fn=max, unit=""):
        values = [(r.scenario.name, r.measured.get(key, math.nan)) for r in runs]
        text = ", ".join(f"{n} {fmt(v)}{unit}" for n, v in values)
        return text, fn(v for _, v in values)

    def preset_text(name, fn):
        run = by_name.get(name)
        return fn(run.scenario) if run else f"(preset {name!r} not in this reproduction)"

    ddtheta, _ = across("max_abs_ddtheta_cmd", unit=" rad/s²")
    flips, _ = across("v1_sign_changes")
    u1_text, u1_max = across("max_abs_u1", unit=" N")
    min_u1, _ = across("min_u1", unit=" N")

    def mass_text(s):
        ratios = {}
        for field in dataclasses.fields(p):
            r = getattr(s.plant, field.name) / getattr(p, field.name)
            if not math.isclose(r, 1.0):
                ratios[field.name] = r
        same = [f.name for f in dataclasses.fields(p) if f.name not in ratios]
        scaled = ", ".join(f"{k} ×{v:g}" for k, v in ratios.items())
        ptrue = s.plant.regressor_params() / p.regressor_params()
        return (
            f"{s.name}: {scaled}; unchanged: {', '.join(same)}; hence G and the true P of "
            f"Eq. 10 scale by {', '.join(f'{v:g}' for v in ptrue)}"
        )

    def jumps_text(s):
        jumps = s.disturbances.jumps
        text = "; ".join(f"{j.value:+g} rad on {GREEK.get(j.axis, j.axis)} at {j.time:g} s"
                         for j in jumps)  # fmt: skip
        return (
            f"state jumps {text or '(none)'}, added to the true state at the first sample at or "
            "after the time, before the controller reads it (options: InputTorque, "
            "MeasurementOffset)"
        )

    def ic_text(s):
        return (
            f"x0 = {list(s.x0)} [ε, ψ, θ, ε̇, ψ̇, θ̇], run for {s.duration:g} s with the nominal "
            f"reference ({_reference_text(s.reference)}), so the first steps fall inside the run"
        )

    def sine_text(s):
        return (
            f"{_reference_text(s.reference)}; the paper's 'rad/s' taken as the angular "
            f"frequency ω in sin(ω t); run for {s.duration:g} s"
        )

    G, hover = p.G, p.hover_thrust
    limits = sc.limits
    rows = [
        ["sign of G", "Eq. 1a as printed, G = g(M_h L_a − M_w L_w) from Table 1 (negative)",
         f"G = {p.g:g}·({p.M_h:g}·{p.L_a:g} − {p.M_w:g}·{p.L_w:g}) = {G:.4g} N m, used with the "
         f"sign of Eq. 1a, J_ε ε̈ = G cos ε + L_a cos θ u1. With G < 0 the gravity torque "
         f"G cos ε = −{-G:.4g} cos ε N m pulls the rotor end of the arm down, so hovering at "
         f"ε = θ = 0 needs an upward thrust u1 = −G/L_a = {hover:.4g} N, and the true "
         f"P_ε,2 = G/L_a = {G / p.L_a:.4g} N. A free-body balance with Table 1's heavier "
         f"counterweight (M_w L_w > M_h L_a) would give the opposite torque (the counterweight "
         f"would lift the rotor end and hover would need −{hover:.4g} N): Eq. 1a as printed "
         f"behaves like an arm whose rotor side is the heavier one, the usual laboratory "
         f"situation."],
        ["g", "9.81 in the plant (Table 1); the controller never uses g",
         f"plant g = {p.g:g} m/s² (Sec. 4.1 says 9.8; only the plant uses g). The controller "
         f"has no g or mass parameter: it learns G/L_a as P̂_ε,2."],
        ["θ*′ and θ*″ for θ_r″", "backward differences of θ* between samples",
         f"theta_derivative = {cfg.get('theta_derivative', '?')!r} (options "
         f"{', '.join(THETA_DERIVATIVES)}): θ̇*_k = (θ*_k − θ*_(k−1))/Δt and "
         f"θ̈*_k = (θ̇*_k − θ̇*_(k−1))/Δt with Δt = {dt:g} s, both zero at the first sample; "
         f"the pitch loop tracks θ*_k itself. Largest |θ̈*| fed to the pitch loop: {ddtheta}."],
        ["θ* when cos ε·v1 = 0", "±π/2 with the sign of v2, 0 when v2 = 0",
         "as docs/design.md says (autopilot.thrust_and_pitch). θ* = atan(v2/(cos ε v1)) is "
         "atan, not atan2: "
         "when v1 changes sign while v2 ≠ 0, θ* changes sign, a jump of up to π when |v1| is "
         f"small against |v2|. Sign changes of v1: "
         f"{flips}. cos ε = 0 cannot occur: |ε| > {limits.max_roll:.4g} rad ends a run."],
        ["S when v1 = 0", "0 (Eq. 5)",
         "u1 = 0 when v1 = 0, else u1 = sgn(v1)·√(v1² + v2²/cos²ε): u1 < 0 (rotors pushing "
         f"down) whenever v1 < 0. Smallest u1: {min_u1}."],
        ["saturation ±20", "clip v1, v2 and u2 (the signals of Fig. 6e)",
         f"saturation = {cfg.get('saturation', '?')!r} (options {', '.join(SATURATIONS)}), "
         f"limit = {fmt(cfg.get('limit'))} N: v1 and v2 clipped before Eqs. 5–6, u2 after "
         "Eq. 11c; the 'saturated' signal is 1 when any of the three was clipped. u1 itself is "
         f"not clipped: largest |u1| {u1_text} (max {fmt(u1_max)} N)."],
        ["adaptation law in discrete time", "forward Euler at the controller rate, P̂(0) = 0",
         f"P̂_(k+1) = P̂_k − Δt Γ Υ_k s_k at fs = {fs:g} Hz, the control at sample k uses P̂_k; "
         f"P̂(0) = {list(cfg.get('p_hat0', []))}, Γ = {list(cfg.get('gamma', []))}; no "
         "projection, dead zone or leakage."],
        ["plant integration", "RK4, 10 substeps per 10 ms sample",
         f"RK4 with {sc.substeps} substeps per sample (h = {1000 * dt / sc.substeps:g} ms), "
         "u1 and u2 held between samples (zero-order hold); states recorded at the samples."],
        ["reference amplitudes and times (Fig. 3)",
         "our choice of steps through ω_n²/(s+ω_n)², ω_n = 2 rad/s",
         "`heli3dof.scenario.presets.PAPER_REFERENCE`: "
         f"{_reference_text(sc.reference)}; {sc.duration:g} s runs "
         "(the paper gives neither amplitudes nor times)."],
        ['"step disturbance of 1 rad" (Sec. 4.2.2)',
         "state jump of +1 rad: yaw at 4 s, pitch at 9 s, roll at 14 s",
         preset_text("disturbances", jumps_text)],
        ['"mass changed by a factor"', "M_h, M_w and the three inertias scaled together",
         "; ".join(preset_text(n, mass_text) for n in ("mass-x2", "mass-half"))
         + ". The controller is unchanged (P̂(0) = 0)."],
        ["initial conditions", "ε = ψ = θ = 0.25 rad, shown over 3 s",
         preset_text("initial-conditions", ic_text)],
        ["sine references", "0.33 rad/s yaw and 0.5 rad/s roll, our amplitudes",
         preset_text("sine", sine_text)],
        ["σ_e", "includes e_θ = θ − θ*, integrated on the plant grid",
         "σ_e = ∫(e_ε² + e_ψ² + e_θ²) dt with e_θ = θ − θ* (θ* of Eq. 6 at each sample), by "
         f"the trapezoid rule on the controller's sample grid (Δt = {dt:g} s): the engine "
         "records states only at the samples, not on the RK4 substep grid. "
         "σ_c = Σ Δt (v1² + v2² + u2²) of the clipped, held signals (exact for the hold)."],
        ["PID and adaptive SMC", "our designs through the same autopilot",
         _baselines_text(compared)],
        ["(not in the table) controller gains", "Sec. 4.1",
         f"η = {list(cfg.get('eta', []))}, K = {list(cfg.get('K', []))} for (ε, ψ, θ), "
         f"Γ = {list(cfg.get('gamma', []))} for (P_ε,1, P_ε,2, P_ψ, P_θ), fs = {fs:g} Hz."],
        ["(not in the table) lost control", "—",
         f"a run stops with success = False when |ε| > {limits.max_roll:.4g} rad, "
         f"|θ| > {limits.max_pitch:.4g} rad, a rate exceeds {limits.max_rate:g} rad/s, a "
         f"tracking error |e_ε|, |e_ψ| or |e_θ| (e_θ against θ*) exceeds "
         f"{limits.max_error:.4g} rad, the arm rests on a joint stop for more than "
         f"{limits.max_stop_time:g} s or a value becomes non-finite (sim.engine.Limits); its "
         "arrays end there. A pitch error beyond π/2 means the decoupling of Eqs. 5–6 no "
         "longer holds: the autopilot controllers (the paper preset, PID, SMC) reach it when "
         "v1 changes sign, S = sgn v1 flips θ* between ±π/2 and θ cannot follow."],
        ["(not in the table) settling and final error", "—",
         f"settling time of an axis: longest time from one of its events until |e| stays "
         f"within ±{TOL} rad up to its next event (∞ if never); events: ε the ε* steps, ψ the "
         "ψ* steps, θ all steps, each axis also every state jump (Scenario.events()). Final "
         f"error: largest |e| over the last {FINAL_WINDOW:g} s."],
        ["(not in the table) Lyapunov function", "—",
         "V as printed, ½(Σ s² + Σ P̃ᵀΓ⁻¹P̃), and V_weighted with s² weighted by J_ε/L_a, "
         "J_ψ/L_a, J_θ/L_h (the form whose derivative is −Σ K s² for Eq. 1), both from the "
         "recorded s and P̂ and the true P (diagnostic only, never used for control)."],
    ]  # fmt: skip
    return rows


def render(ctx: ReportContext) -> str:
    return (
        "Every row of the table in docs/design.md (what the paper leaves open), with what the "
        "code does; the "
        "last rows are further choices made in the code.\n\n"
        + markdown_table(
            ["open point", "docs/design.md (paper preset)", "as implemented"],
            interpretation_rows(ctx.runs, ctx.rows),
        )
    )
