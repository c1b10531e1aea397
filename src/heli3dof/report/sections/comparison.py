"""Section "Comparison": the paper's Fig. 9 / Table 2 comparison with PID and adaptive SMC
(our designs, declared as ours), our further baselines, Table 2 beside our numbers, the
ratios, the verdicts and what explains them."""

from __future__ import annotations

from ...analysis.report_numbers import FINAL_WINDOW
from ...model.params import PLANT_PRESETS
from ...scenario import PRESETS
from ...studies.paper import COMPARISON_PRESET
from ..claims import COMPARISON
from ..context import ReportContext
from ..judges import (
    EFFORT_EQUAL,
    PAPER_TABLE2,
    PAPER_TABLE2_ALL,
    PAPER_THREE,
    paper_label,
    paper_ratios,
    ratio,
)
from ..outline import ref
from ..tables import fmt, fmt_tuple, markdown_table, measured, pct
from .claims import effort_scale, hover_text
from .figures import COMPARISON_FIGURE

TITLE = "Comparison with PID and adaptive SMC (Fig. 9, Table 2)"
#: Column titles of Table 2 for our controllers (the others are not in the paper).
PAPER_COLUMNS = {"adaptive": "proposed method", "pid": "PID control", "smc": "adaptive SMC"}


def _laws(rows: dict[str, dict], plant) -> list[str]:
    """One line per controller of the comparison: its law and the gains it ran with."""
    out = []
    for name, row in rows.items():
        c = row.get("config", {})
        if name == "adaptive":
            out.append(
                "- **adaptive** (the paper's, Eqs. 7–12): s = ė + η e, v = Υᵀ P̂ − K s, "
                f"dP̂/dt = −Γ Υ s (forward Euler), P̂(0) = {fmt_tuple(c.get('p_hat0', ()))}; "
                f"η = {fmt_tuple(c.get('eta', ()))}, K = {fmt_tuple(c.get('K', ()))} for "
                f"(ε, ψ, θ), Γ = {fmt_tuple(c.get('gamma', ()))} (Sec. 4.1)."
            )
        elif name == "pid":
            d = ("•̇ (derivative on the measurement)" if c.get("derivative") == "measurement"
                 else "ė (derivative on the error)")  # fmt: skip
            out.append(
                f"- **pid** (ours): v = −K_p e − K_i ∫e dt − K_d {d}, anti-windup by "
                "conditional integration (an integrator holds while its output is clipped and "
                f"the error pushes it further into the limit); K_p = {fmt_tuple(c.get('kp', ()))}, "
                f"K_i = {fmt_tuple(c.get('ki', ()))}, K_d = {fmt_tuple(c.get('kd', ()))} for "
                "(ε, ψ, θ)."
            )
        elif name in ("smc", "smc-boundary"):
            sign = c.get("switching") == "sign"
            switch = "sgn(s)" if sign else f"sat(s/Φ), Φ = {fmt_tuple(c.get('phi', ()))} rad/s"
            role = ", the boundary-layer variant the paper suggests"
            if name == "smc":
                role = ", the paper's adaptive SMC: the discontinuous law, as Fig. 9a chatters"
            out.append(
                f"- **{name}** (ours{role}): s = ė + λ e, v = −K s − k̂ {switch}, "
                "dk̂/dt = γ·max(|s| − δ, 0) with 0 ≤ k̂ ≤ k_max (adaptive switching gain), "
                f"k̂(0) = 0; λ = {fmt_tuple(c.get('lam', ()))}, K = {fmt_tuple(c.get('K', ()))}, "
                f"γ = {fmt_tuple(c.get('gamma', ()))}, k_max = {fmt_tuple(c.get('k_max', ()))} N, "
                f"δ = {fmt_tuple(c.get('dead_zone', ()))} rad/s for (ε, ψ, θ)."
            )
        elif name == "lqr":
            model = c.get("model", "?")
            same = model in PLANT_PRESETS and PLANT_PRESETS[model] == plant
            knows = (" — the simulated plant's own parameters, so the LQR knows the model the "
                     "adaptive controller has to learn" if same else "")  # fmt: skip
            out.append(
                "- **lqr** (ours, not in the paper; the Quanser lab manual's design): "
                "[u1 − u1₀, u2] = −K z with z = [e_ε, e_ψ, θ, ė_ε, ė_ψ, θ̇, ∫e_ε, ∫e_ψ], "
                "K from the Riccati equation of the linearisation about hover (u1₀ = −G/L_a) "
                f"of the model preset {model!r}{knows}; Q = diag{fmt_tuple(c.get('q', ()))}, "
                f"R = diag{fmt_tuple(c.get('r', ()))}, u1 and u2 clipped at ±"
                f"{fmt(c.get('limit'))} N with the integrators held meanwhile. It sets u1, "
                "u2 directly and has no θ* (e_θ ≡ 0), so it is compared on σ_e of ε + ψ."
            )
        else:
            out.append(f"- **{name}**: configuration {c}.")
    return out


def render(ctx: ReportContext) -> str:
    rows, numbered = ctx.rows, ctx.numbered(COMPARISON)
    if not rows:
        return "The comparison was not run (no baseline numbers in this report)."
    run = ctx.run(COMPARISON_PRESET)
    sc = run.scenario if run else PRESETS[COMPARISON_PRESET]
    names = list(rows)
    text = [
        f"The `{COMPARISON_PRESET}` preset ({sc.duration:g} s, the reference of "
        f"{ref('interpretation')}) is run once with each of "
        f"{', '.join(f'`{n}`' for n in names)} (`heli3dof.studies.compare.run_comparison`; "
        "every metric in `compare.csv` and `compare.md`, the Fig. 9 panels in "
        f"`{COMPARISON_FIGURE}`, {ref('figures')}). The paper compares with “a "
        "conventional PID controller and the adaptive sliding-mode controller (SMC) presented "
        "in Li et al. (2015b)” but prints neither their equations nor their gains. **The PID "
        "gains and the SMC law and its gains are therefore ours**, not Li et al.'s; the "
        "module docstrings of `heli3dof.controllers.pid`, `.smc` and `.lqr` state each law "
        "and how its gains were chosen: PID's roll gains are the paper's feedback part "
        "(K_p = K_ε η_ε) with an integrator for the hover thrust, its yaw and pitch gains come "
        "from a grid as a design that keeps control in all six presets; the SMC uses the "
        "paper's surfaces and linear gains (slower yaw surface λ_ψ = 3) with switching-gain "
        "bounds from a small grid, the best σ_e of the boundary-layer designs that keep "
        "control in all six presets, and the sign version shares those gains. PID and SMC act "
        "through the same autopilot (Eqs. 5–6) and the same ±20 clipping of v1, v2, u2 as the "
        "proposed controller.",
        "",
        "Laws per axis • ∈ {ε, ψ, θ}, e = • − •* (the pitch axis against the command θ_c "
        "built from θ* of Eq. 6), as run:",
        "",
        *_laws(rows, sc.plant),
        "",
        "### Table 2 beside ours",
        "",
    ]
    head = ["controller", "Table 2 column", "σ_e paper", "σ_e ours", "σ_e ours, ε+ψ",
            "σ_e ours, θ", "σ_c paper", "σ_c ours", "σ_c ours, v2+u2",
            "control variation [N]", "final max |e| [rad]", "kept control"]  # fmt: skip
    table = []
    for name, r in rows.items():
        paper = PAPER_TABLE2_ALL.get(name, (None, None))
        table.append([
            name, PAPER_COLUMNS.get(name, "— (ours)"), fmt(paper[0]), measured(r, "sigma_e"),
            measured(r, "sigma_e_eps_psi"), measured(r, "sigma_e_theta"), fmt(paper[1]),
            measured(r, "sigma_c"), fmt(r["sigma_c_v2"] + r["sigma_c_u2"], 4),
            fmt(r["control_variation"], 4), fmt(r["final_abs_e"]),
            "yes" if r["success"] else f"no: {r['message']}",
        ])  # fmt: skip
    text += [markdown_table(head, table), "", "Ratios to the proposed method:", ""]
    base = rows.get("adaptive")
    ratio_rows = []
    for key, label in (("sigma_e", "σ_e"), ("sigma_c", "σ_c")):
        paper_ratio = paper_ratios(key)
        for name in names:
            if name == "adaptive" or base is None:
                continue
            ours = ratio(rows[name][key], base[key])
            eps_psi = ratio(rows[name]["sigma_e_eps_psi"], base["sigma_e_eps_psi"])
            ratio_rows.append([
                f"{label} {name}/adaptive", fmt(paper_ratio.get(name)),
                "– (no θ*)" if key == "sigma_e" and not rows[name]["pitch_command"] else fmt(ours),
                fmt(eps_psi) if key == "sigma_e" else "–",
            ])  # fmt: skip
    text += [markdown_table(["ratio", "paper", "ours", "ours on σ_e of ε+ψ"], ratio_rows), ""]
    text += [
        "### Verdicts",
        "",
        "Claims of Sec. 4.2.5 and Table 2, decided by code from the numbers above (also in "
        f"the claims table of {ref('claims')}, same numbers):",
        "",
        markdown_table(
            ["#", "paper", "test", "measured", "verdict"],
            [[i, f"“{c.quote}”", c.test, v.measured, f"**{v.verdict}**"] for i, c, v in numbered],
        ),
        "",
    ]
    notes = []
    s, a = rows.get("smc"), rows.get("adaptive")
    if s and a and s["success"]:
        share = ratio(s["sigma_e_theta"], s["sigma_e"])
        lo, hi = s["theta_range"]
        notes.append(
            f"The sign SMC's σ_e is {pct(share)} pitch error e_θ = θ − θ*. Its switching term "
            f"drives v1 across zero {s['v1_sign_changes']} times (down to {fmt(s['min_v1'])} N, "
            f"against the {fmt(sc.plant.hover_thrust)} N hover thrust; proposed: "
            f"{a['v1_sign_changes']} times), and θ* = atan(v2/(cos ε·v1)) — an atan, not atan2 "
            f"({ref('interpretation')}) — flips sign with v1: θ* travels "
            f"{fmt(s['theta_star_variation'])} rad in total against "
            f"{fmt(s['theta_variation'])} rad of θ (proposed: {fmt(a['theta_star_variation'])} "
            f"and {fmt(a['theta_variation'])}). The pitch loop, clipped in "
            f"{pct(s['saturation_fraction'])} of the samples, swings θ over "
            f"[{fmt(lo)}, {fmt(hi)}] rad chasing it. On roll and yaw alone its σ_e is "
            f"{fmt(ratio(s['sigma_e_eps_psi'], a['sigma_e_eps_psi']))}× the proposed "
            f"method's (paper, full σ_e: {fmt(paper_ratios('sigma_e')['smc'])}×). Our SMC is "
            "not Li et al.'s, so neither number tests their controller."
        )
    p = rows.get("pid")
    if p and a and p["success"] and a["success"]:
        back = ratio(a["sigma_c"], p["sigma_c"])
        notes.append(
            f"σ_c is dominated by v1, which must carry the hover thrust: v1 gives "
            f"{pct(ratio(a['sigma_c_v1'], a['sigma_c']))} of the proposed method's σ_c and "
            f"{pct(ratio(p['sigma_c_v1'], p['sigma_c']))} of PID's. The ±{EFFORT_EQUAL:.0%} "
            f"test reads PID/proposed; read the other way (proposed/PID = "
            f"{fmt(back)}) the same numbers are "
            f"{'inside' if abs(back - 1) <= EFFORT_EQUAL else 'outside'} the band."
        )
    if a and all(n in rows for n in PAPER_THREE):
        rate = {n: rows[n]["sigma_c"] / rows[n]["duration"] for n in PAPER_THREE}
        need = {n: PAPER_TABLE2_ALL[n][1] / rate[n] for n in PAPER_THREE}
        hover = effort_scale(sc)[2]
        notes.append(
            f"Absolute σ_c cannot match, as for the proposed method in {ref('claims')}: the paper "
            f"gives no run length and no reference amplitudes. {hover_text(sc)} At our average "
            "rates σ_c/T, reaching the paper's values would take runs of "
            + ", ".join(
                f"{fmt(need[n])} s ({paper_label(n)}, {fmt(rate[n])} N²/s)" for n in PAPER_THREE
            )  # fmt: skip
            + f" (hovering alone: {fmt(PAPER_TABLE2['sigma_c'] / hover)} s for 1.4×10⁴). The "
            "lengths disagree, so no single run length of this reference reproduces the σ_c "
            "row. Over the last "
            f"{FINAL_WINDOW:g} s the integrand v1² + v2² + u2² averages "
            + ", ".join(
                f"{fmt(rows[n]['final_effort_rate'])} N² ({paper_label(n)})" for n in PAPER_THREE
            )  # fmt: skip
            + ": quiet time added to the run pushes PID/proposed towards the ratio of those "
            "rates (the paper's 1.0 if both only hover) and SMC/proposed towards "
            f"{fmt(ratio(rows['smc']['final_effort_rate'], a['final_effort_rate']))} (paper "
            f"{fmt(paper_ratios('sigma_c')['smc'])}). σ_e does not scale with T: it accrues "
            "after reference changes and, for the proposed method, shrinks as P̂ converges."
        )
    for note in notes:
        text += [note, ""]
    return "\n".join(text).rstrip()
