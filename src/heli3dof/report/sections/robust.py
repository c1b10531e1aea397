"""Section "Robust variant": the options of the robust variant, its targets T1–T5 (ours),
its runs per preset, where its σ_e on mass-x2 comes from, the ablation of its remedies,
the Monte Carlo robustness batch and its Lyapunov diagnostics."""

from __future__ import annotations

import math

from ...analysis.report_numbers import THETA_MATCH, max_or_nan
from ...controllers import make_controller
from ...studies.montecarlo import MC_CONTROLLERS, MC_PRESET, MC_RUNS, MC_SEED
from ...studies.robust import (
    EXCITATION,
    ROBUST,
    ROBUST_CONTROLLER,
    SIGMA_PRESETS,
    THETA_SWING_WINDOW,
    theta_swings,
)
from ..claims import ROBUST_TARGETS, assess_robust
from ..context import ReportContext
from ..judges import HOLDS, ratio
from ..outline import ref
from ..tables import AXES, fmt, fmt_tuple, markdown_table, measured, pct

TITLE = f"Robust variant ({ROBUST_CONTROLLER})"
#: The command that prints the Monte Carlo summary with the full number of draws.
MC_COMMAND = (
    'python -c "from heli3dof.studies.montecarlo import monte_carlo; '
    "from heli3dof.scenario import PAPER_PRESETS; "
    f"print(monte_carlo(PAPER_PRESETS['{MC_PRESET}'], {list(MC_CONTROLLERS)}, "
    f'runs={MC_RUNS}, seed={MC_SEED}).summary())"'
)


def _key_number(target: str, m: dict) -> str:
    """The number that decides a target, short (for the ablation table)."""
    if target == "T1":
        lost = m.get("lost", {})
        return "lost: " + ", ".join(lost) if lost else "all completed"
    if target == "T2":
        return f"worst recovery {fmt(m.get('jump_recovery_worst'))} s"
    if target == "T3":
        return f"settled from {fmt(m.get('ic_settle'))} s"
    if target == "T4":
        return "σ_e " + ", ".join(f"{n} {fmt(m.get(f'sigma_e_{n}'))}" for n in SIGMA_PRESETS)
    conv = m.get("robust_conv_time", math.nan)
    finals = [v for k, v in m.items() if k.startswith("robust_final_rel_")]
    return f"converged from {fmt(conv)} s, final max rel. error {fmt(max_or_nan(finals), 2)}"


def _trend(a: float, b: float) -> str:
    """'rises from a to b' / 'falls from a to b' / 'stays at a'."""
    if a == b:
        return f"stays at {fmt(a)}"
    return f"{'rises' if b > a else 'falls'} from {fmt(a)} to {fmt(b)}"


def _robust_options_text(c) -> str:
    p = make_controller("adaptive")
    return (
        f"`{ROBUST_CONTROLLER}` (`heli3dof.controllers.ROBUST`) keeps the paper's structure — "
        "the inverse-model adaptation and stabilising feedback of Eqs. 7–12 through the "
        "autopilot of Eqs. 5–6 — and adds remedies, each an option that can be switched off "
        f"alone: a **thrust floor** min_v1 = {fmt(c.min_v1, 4)} N on v1 (keeps S = +1, so θ* "
        f"of Eq. 6 never flips sign); a **pitch limit** |θ*| ≤ {fmt(c.pitch_limit, 4)} rad "
        "(u1 then realises v1 alone, u1 = v1/cos θ_max, and the yaw demand gives way); a "
        f"**pause of the adaptation** while a signal is clipped (pause_when_saturated = "
        f"{c.pause_when_saturated}); a **projection** of P̂ onto the box p_min = "
        f"{fmt_tuple(c.p_min)}, p_max = {fmt_tuple(c.p_max)} (Eq. 10 order: the ratios J/L of a "
        "plant whose masses, lengths and inertias are within ±50 % of Table 1, and "
        "−20 ≤ G/L_a ≤ 0, a counterweight-heavy arm that hovers within the ±20 N limit — "
        "generic bounds, never the true plant); a **jerk limit** on the ψ̈_r of the yaw "
        f"feedforward, feedforward_rate_limit = {fmt(c.feedforward_rate_limit, 4)} rad/s³ "
        "(the jumps of ψ̈* at the steps ramp instead of jumping into v2 and θ*; the "
        "adaptation keeps the raw ψ̈_r); and **retuned gains** "
        f"η = {fmt_tuple(c.eta)}, K = {fmt_tuple(c.K)}, Γ = {fmt_tuple(c.gamma)} (paper: η = "
        f"{fmt_tuple(p.eta)}, K = {fmt_tuple(p.K)}, Γ = {fmt_tuple(p.gamma)}), found by a search "
        "against the targets below with u2 chattering penalised, then rounded: K_θ dt < "
        "2 p_min,θ, so the sampled pitch loop is stable for the lightest plausible plant "
        "(the earlier preset's K_θ = 35 drove mass-half into a ±20 N u2 limit cycle). T4 "
        "holds with each gain moved ±2 %; the disturbances run (T1, T2) and T5 do not "
        "(`tests/test_adaptive_robust.py`). Leakage (σ = "
        f"{fmt(c.leakage)}), the pitch-rate limit ({fmt(c.pitch_rate_limit)} rad/s), the "
        f"feedforward low-pass (ω_f = {fmt(c.feedforward_bandwidth)} rad/s) and the "
        f"normalised gradient ({c.normalized_gradient}) exist but are off in the preset; θ* "
        f"derivatives: {c.theta_derivative!r}, as the paper "
        "preset. P̂(0) = " + fmt_tuple(c.p_hat0) + " as in the paper."
    )


def render(ctx: ReportContext) -> str:
    study, figures, numbered = ctx.data.robust, ctx.figures, ctx.numbered(ROBUST)
    if study is None:
        return "The robust variant was not run for this report."
    m, c = study.measured, study.controller
    text = [
        _robust_options_text(c),
        "",
        f"It is run on every preset of `PAPER_PRESETS` and on the 120 s `{EXCITATION}` "
        "preset (persistently exciting sums of sines, not in the paper), where the paper "
        "preset is run as well. The five targets are ours, not claims of the paper; they are "
        "judged by code (`heli3dof.report.judges.judge_robust_*`) and are also in the claims "
        f"table of {ref('claims')} (experiment `{ROBUST}`). T4's bound is the paper preset's "
        f"own nominal σ_e from {ref('claims')} ({fmt(m.get('paper_sigma_e'), 4)} rad² s).",
        "",
        "### Targets",
        "",
        markdown_table(["#", "target", "test", "measured", "verdict"],
               [[i, c_.quote, c_.test, v.measured, f"**{v.verdict}**"]
                for i, c_, v in numbered]),
        "",
    ]  # fmt: skip
    rows = []
    for name, run in study.runs.items():
        rm = run.measured
        rows.append([name, fmt(rm["success"]), measured(rm, "sigma_e"),
                     " / ".join(fmt(rm.get(f"sigma_e_{a}")) for a in AXES),
                     fmt(rm.get("sigma_c"), 4), fmt(rm.get("final_abs_e")),
                     pct(rm.get("saturation_fraction"))])  # fmt: skip
    text += [
        f"Per preset ({ROBUST_CONTROLLER}):",
        "",
        markdown_table(["preset", "kept control", "σ_e [rad² s]", "σ_e ε / ψ / θ", "σ_c [N² s]",
                "final max |e| [rad]", "saturated"], rows),
        "",
    ]  # fmt: skip
    probe = study.probe
    if probe:
        base = next((p for p in probe if p["robust"]), probe[0])
        by = {p["label"]: p for p in probe}
        off = by.get("no feedforward jerk limit", base)
        share_psi = ratio(base["sigma_e_psi"], base["sigma_e"])
        share_th = ratio(base["sigma_e_theta"], base["sigma_e"])
        nominal = study.runs.get("nominal")
        nom_swing = (theta_swings(nominal.result, nominal.scenario.reference.step_times("psi"))
                     if nominal else [])  # fmt: skip
        prow = [[p["label"], fmt(p["gamma_psi"], 4), fmt(p["success"]), measured(p, "sigma_e"),
                 " / ".join(fmt(p[f"sigma_e_{a}"]) for a in AXES),
                 f"{fmt(p['P_psi_at_step'])} of {fmt(p['P_psi_true'])}",
                 ", ".join(fmt(s, 2) for s in p["swings"])] for p in probe]  # fmt: skip
        text += [
            "### mass-x2: where σ_e comes from",
            "",
            "The step references pass through ω_n²/(s+ω_n)², whose second derivative jumps at "
            "each step; the feedforward ψ̈_r P̂_ψ of v2 then jumps, and so does θ* of Eq. 6 "
            "(e_θ = θ − θ* is scored against that raw θ*). The robust variant passes ψ̈_r of "
            "the feedforward through a jerk limit (the adaptation keeps the raw ψ̈_r). "
            "Measured on mass-x2: without "
            f"the jerk limit σ_e {_trend(base['sigma_e'], off['sigma_e'])} (ψ part "
            f"{_trend(base['sigma_e_psi'], off['sigma_e_psi'])}, θ part "
            f"{_trend(base['sigma_e_theta'], off['sigma_e_theta'])}) and the largest θ* swing "
            f"within {THETA_SWING_WINDOW:g} s of a ψ* step "
            f"{_trend(max_or_nan(base['swings']), max_or_nan(off['swings']))} rad (the range of "
            "θ* in that window does not tell a jump from a ramp); with it, "
            f"{pct(share_psi)} of σ_e is yaw and {pct(share_th)} pitch, and P̂_ψ is "
            f"{fmt(base['P_psi_at_step'])} of the true {fmt(base['P_psi_true'])} at the "
            f"{fmt(base['step_time'])} s ψ* step. On the nominal run θ* swings by "
            f"{', '.join(fmt(s, 2) for s in nom_swing)} rad after the ψ* steps. The Γ_ψ rows "
            "change the yaw adaptation gain alone.",
            "",
            markdown_table(["variant on mass-x2", "Γ_ψ", "kept control", "σ_e mass-x2",
                            "σ_e ε / ψ / θ",
                            f"P̂_ψ at the {fmt(base['step_time'])} s ψ* step (true)",
                            f"θ* swing after each ψ* step [rad], {THETA_SWING_WINDOW:g} s"], prow),
            "",
        ]  # fmt: skip
    arow = []
    for ablation in study.ablation:
        am, verdicts = ablation.measured, assess_robust(ablation.measured)
        gains = {k: fmt_tuple(v) for k, v in ablation.overrides.items() if isinstance(v, tuple)}
        change = ablation.change.format(**gains)
        failed = [f"{t} ({_key_number(t, am)})" for t, v in verdicts if v.verdict != HOLDS]
        arow.append([ablation.label, change,
                     *(("✓" if v.verdict == HOLDS else "✗") for _, v in verdicts),
                     "; ".join(failed) or "none"])  # fmt: skip
    text += [
        "### Ablation: one remedy back to the paper's value",
        "",
        f"Each row is `dataclasses.replace(make_controller('{ROBUST_CONTROLLER}'), …)` with one "
        "remedy set back to the paper's value, run on the six presets and the excitation "
        "preset and judged by the same code (✓ holds, ✗ does not hold):",
        "",
        markdown_table(["remedy removed", "change", *(t for t, *_ in ROBUST_TARGETS),
                "targets that then fail (key number)"], arow),
        "",
    ]  # fmt: skip
    text += ["### Monte Carlo robustness", ""]
    if study.monte_carlo is None:
        text += ["Not run for this report.", ""]
    else:
        mrow = [[r["controller"], r["runs"], pct(r["success_rate"]),
                 *(fmt(r.get(f"sigma_e_q{q}"), 3) for q in (50, 90, 99))]
                for r in study.monte_carlo]  # fmt: skip
        fewer = (f" **This report runs {study.mc_runs} draws, not {MC_RUNS}**, to keep "
                 "`heli3dof reproduce` short." if study.mc_runs != MC_RUNS else "")  # fmt: skip
        text += [
            f"`heli3dof.studies.montecarlo.monte_carlo` on the `{MC_PRESET}` preset, "
            f"{study.mc_runs} draws, seed "
            f"**{MC_SEED}**: every mass, length and inertia of the plant scaled independently "
            "by U(0.5, 1.5) and the initial angles drawn from U(−0.25, 0.25) rad; the same "
            "plants and initial states for every controller; σ_e quantiles over the runs that "
            f"kept control.{fewer} Command:",
            "",
            f"    {MC_COMMAND}",
            "",
            markdown_table(["controller", "runs", "kept control", "σ_e 50 %", "σ_e 90 %",
                            "σ_e 99 %"], mrow),
            "",
        ]  # fmt: skip
    lrow = []
    for name, a in study.assumptions.items():
        lm = study.runs[name].measured
        lrow.append([name, lm.get("lyap_w_steps"), pct(lm.get("lyap_w_decrease_fraction")),
                     pct(lm.get("lyap_w_increase_fraction")),
                     pct(lm.get("lyap_w_increase_clean")),
                     pct(a["saturated"]), pct(a["projection"]), pct(a["pitch_limit"]),
                     pct(lm.get("theta_mismatch_fraction")), pct(a["any"])])  # fmt: skip
    text += [
        "### Lyapunov function",
        "",
        f"The same V_weighted as in {ref('lyapunov')} (signal `V_weighted`, with the robust "
        "variant's "
        "Γ), step by step. Theorem 1 assumes no saturation, θ = θ*, continuous time, and — "
        "for the robust variant — nothing that changes the control law or the adaptation: "
        "the projection (P̂ on a bound of the box) and the pitch limit (|θ*| at θ_max) "
        "break the assumptions as the saturation does.",
        "",
        markdown_table(["run", "steps", "V_w decreases", "V_w increases",
                f"increases, unsaturated and |e_θ| < {THETA_MATCH:g} rad", "saturated",
                "P̂ on a projection bound", "|θ*| at the pitch limit",
                f"|e_θ| ≥ {THETA_MATCH:g} rad", "any of sat./proj./limit"], lrow),
        "",
    ]  # fmt: skip
    if "robust_disturbances" in figures:
        text += [f"![{ROBUST_CONTROLLER} on the disturbances preset]"
                 f"({figures['robust_disturbances']})"]  # fmt: skip
    return "\n".join(text).rstrip()
