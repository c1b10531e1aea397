"""Section "Lyapunov function": Theorem 1's V along the runs, step by step, against the
three assumptions of its proof that the simulation breaks."""

from __future__ import annotations

import math

from ...analysis.report_numbers import LYAPUNOV_REL, THETA_MATCH
from ..context import ReportContext
from ..judges import ESTIMATE_CAVEAT
from ..tables import fmt, markdown_table, pct

TITLE = "Lyapunov function (Theorem 1)"


def render(ctx: ReportContext) -> str:
    runs, figures = ctx.runs, ctx.figures
    rows = []
    for run in runs:
        m = run.measured
        if "lyap_w_steps" not in m:
            continue
        rows.append([
            m["experiment"], m["lyap_w_steps"], pct(m["lyap_w_decrease_fraction"]),
            pct(m["lyap_w_increase_fraction"]),
            f"{pct(m['lyap_w_increase_in_sat'])} of {m['lyap_w_sat_steps']}",
            pct(m["lyap_w_increase_outside_sat"]),
            f"{pct(m['lyap_w_increase_clean'])} of {m['lyap_w_clean_steps']}",
            pct(m["lyap_w_increase_share_sat"]), pct(m["lyap_increase_fraction"]),
            f"{fmt(m['lyap_w_start'], 4)} → {fmt(m['lyap_w_end'], 4)}",
        ])  # fmt: skip
    head = ["experiment", "steps", "V_w decreases", "V_w increases",
            "increases in saturated steps", "increases in unsaturated steps",
            f"increases, unsaturated and |e_θ| < {THETA_MATCH:g} rad",
            "share of the total rise in saturated steps", "V (printed) increases",
            "V_w first → last"]  # fmt: skip
    text = [
        "Theorem 1 derives V̇ = −K_ε s_ε² − K_ψ s_ψ² − K_θ s_θ² ≤ 0 under three assumptions "
        "the simulation breaks: (i) no saturation (the proof uses the unclipped Eq. 11), "
        "(ii) θ = θ* (only then does the plant realise v1 = cos θ u1 and v2 = cos ε sin θ u1 "
        "as commanded), and (iii) continuous time (here the control is held for 10 ms and "
        "the adaptation is a forward-Euler step). The printed V also drops the inertia "
        "factors of Eq. 14, so we track both V and V_weighted (see Interpretation choices).",
        "",
        "We take the change V(t_(k+1)) − V(t_k) over each sample step, count it as an increase "
        f"above {LYAPUNOV_REL:g}·max(1, |V|), and classify the step by the saturation flag at "
        f"sample k and by whether |e_θ| < {THETA_MATCH:g} rad (θ ≈ θ*). Increases in steps "
        "that are neither saturated nor pitch-mismatched come from assumption (iii): the "
        "sampling, the hold, the Euler step and the finite-difference θ* derivatives (and, "
        "in the disturbance run, from the state jumps themselves).",
        "",
        markdown_table(head, rows) if rows else "No run recorded a Lyapunov function.",
    ]
    nominal = ctx.run("nominal")
    if nominal is not None and "lyap_w_steps" in nominal.measured:
        m = nominal.measured
        text += [
            "",
            f"Along the nominal run V_weighted decreases in {pct(m['lyap_w_decrease_fraction'])}"
            f" of the {m['lyap_w_steps']} steps and rises in "
            f"{pct(m['lyap_w_increase_fraction'])}: in {pct(m['lyap_w_increase_in_sat'])} of "
            f"the {m['lyap_w_sat_steps']} saturated steps and "
            f"{pct(m['lyap_w_increase_outside_sat'])} of the unsaturated ones; θ differs from "
            f"θ* by more than {THETA_MATCH:g} rad in {pct(m['theta_mismatch_fraction'])} of "
            f"the samples. It goes from {fmt(m['lyap_w_start'], 4)} to "
            f"{fmt(m['lyap_w_end'], 4)}; at the end the parameter part ½ Σ P̃ᵀΓ⁻¹P̃ is "
            f"{pct(m.get('lyap_w_param_share_end', math.nan))} of it"
            + (
                " (the estimates end far from their true values, Fig. 5)."
                if m.get("max_estimate_error", 0) >= ESTIMATE_CAVEAT
                else "."
            ),
        ]
        if "lyapunov_nominal" in figures:
            text += ["", f"![Lyapunov functions, nominal run]({figures['lyapunov_nominal']})"]
    return "\n".join(text)
