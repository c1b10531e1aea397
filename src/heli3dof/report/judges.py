"""Verdicts: each judge decides a claim from measured numbers against the thresholds below,
which the report prints; nothing is tuned or re-run to make a claim hold.

A judge reads its numbers with ``m[key]``: a number that is not measured is an error, not
a silent "does not hold". Three families:

- per experiment, on ``analysis.report_numbers.measure`` of one run;
- on the controller comparison, ``rows``: controller name -> its row of
  ``analysis.report_numbers.comparison_rows`` (the columns of ``studies.compare.COLUMNS`` plus
  the final errors and ``pitch_command``);
- on the robust study, ``studies.robust.robust_numbers`` (targets T1–T5, ours).
"""

from __future__ import annotations

import math
from typing import NamedTuple

from ..analysis.report_numbers import FINAL_WINDOW, IC_SATURATION_WINDOW, PRECISION_SKIP, TOL
from ..studies.robust import EXCITATION, ROBUST_CONTROLLER, SIGMA_PRESETS
from .tables import AXES, ESTIMATE_LABELS, GREEK, fmt, pct

HOLDS, CAVEAT, FAILS = "holds", "holds with a caveat", "does not hold"
#: Verdicts of a claim that is a number to reproduce (Table 2) when ours is outside the band:
#: "not reproduced", with the side ours lies on, so no reader takes a lower σ_e for a worse
#: controller. They rank with FAILS.
LOWER, HIGHER, APART = (f"not reproduced (ours {side})" for side in
                        ("lower", "higher", "lower and higher"))  # fmt: skip
NOT_REPRODUCED = (LOWER, HIGHER, APART)
_RANK = {HOLDS: 0, CAVEAT: 1, FAILS: 2, LOWER: 2, HIGHER: 2, APART: 2}


def not_reproduced(ratios) -> str:
    """The "not reproduced" verdict for ``ratios`` (ours / paper's) outside the band."""
    sides = {r < 1.0 for r in ratios if not math.isnan(r)}
    return (
        FAILS if not sides else LOWER if sides == {True} else HIGHER if sides == {False} else APART
    )


# ----------------------------------------------------------------------------- thresholds

#: Final relative error of every estimate below this: "holds"; below the caveat level:
#: "holds with a caveat"; otherwise "does not hold".
ESTIMATE_HOLDS = 0.10
ESTIMATE_CAVEAT = 0.50
#: Overshoot after a state jump (opposite-sign excursion of the jumped axis's error, as a
#: fraction of the jump) that counts as "significant".
OVERSHOOT = 0.20
#: Horizon of the initial-condition claim [s] (its control signals must saturate within
#: IC_SATURATION_WINDOW).
IC_HORIZON = 3.0
#: High-precision tracking of the sines: the bounds on max |e| after PRECISION_SKIP for
#: "holds" and "holds with a caveat" [rad].
PRECISION_HOLDS = 0.02
PRECISION_CAVEAT = 0.05
#: Table 2 values are matched "with a caveat" when within this factor (never plainly, since
#: the paper's run length and reference amplitudes are unknown).
TABLE2_FACTOR = 2.0
#: Table 2, proposed method.
PAPER_TABLE2 = {"sigma_e": 0.05, "sigma_c": 1.4e4}
#: Table 2 in full: controller (our registry name) -> (σ_e [rad² s], σ_c [N² s]). The
#: paper's "adaptive SMC" is our "smc", the sign version (Fig. 9a shows its chattering).
PAPER_TABLE2_ALL = {"adaptive": (0.05, 1.4e4), "pid": (0.40, 1.4e4), "smc": (0.76, 2.3e4)}
#: "a control effort equal to that of the PID controller": σ_c of PID within ±EFFORT_EQUAL of
#: the proposed method's holds (a caveat when the channels other than the hover-dominated v1,
#: σ_c of v2 + u2, differ by more than TABLE2_FACTOR), within TABLE2_FACTOR a caveat.
EFFORT_EQUAL = 0.25
#: Chattering of the discontinuous SMC: its control variation Σ|Δv1| + |Δv2| + |Δu2| at
#: least CHATTER_HOLDS times the boundary-layer version's holds, CHATTER_CAVEAT times a caveat.
CHATTER_HOLDS = 10.0
CHATTER_CAVEAT = 2.0
#: T2: after each state jump every error back inside ±TOL within this time [s], staying
#: there until the next jump (the end of the run after the last one).
JUMP_RECOVERY = 5.0
#: T3: from ε = ψ = θ = 0.25 rad every error inside ±TOL within this time [s], to the end.
ROBUST_IC_HORIZON = 3.0

#: The paper's three controllers of Table 2 (our registry names) and their names in prose.
PAPER_THREE = ("adaptive", "pid", "smc")
_LABEL = {"adaptive": "proposed", "pid": "PID", "smc": "SMC"}


class Verdict(NamedTuple):
    verdict: str
    measured: str


def worst(verdicts) -> str:
    """The worst of ``verdicts`` (a text when there are none)."""
    verdicts = list(verdicts)
    return max(verdicts, key=_RANK.__getitem__) if verdicts else "no claim in Sec. 4"


def ratio(num, den) -> float:
    """num / den, NaN when den is 0 or either is NaN."""
    num, den = float(num), float(den)
    if den == 0 or math.isnan(num) or math.isnan(den):
        return math.nan
    return num / den


def paper_label(controller: str) -> str:
    """The name of one of the paper's controllers in prose (others: their registry name)."""
    return _LABEL.get(controller, controller)


# ----------------------------------------------------------------------------- experiments


def _lost(m: dict) -> Verdict | None:
    if m["success"]:
        return None
    return Verdict(FAILS, f"lost control: {m['message']}")


def _settling_text(m: dict) -> str:
    parts = [f"{GREEK[a]} {fmt(m[f'settling_{a}'])} s" for a in AXES]
    return "worst settling to 0.02 rad after an event: " + ", ".join(parts)


def _unsettled(m: dict) -> list[str]:
    return [GREEK[a] for a in AXES if not math.isfinite(m[f"settling_{a}"])]


def _graded(value: float, holds_below: float, caveat_below: float, text: str) -> Verdict:
    """Holds below ``holds_below``, a caveat below ``caveat_below``, else does not hold."""
    if value < holds_below:
        return Verdict(HOLDS, text)
    return Verdict(CAVEAT if value < caveat_below else FAILS, text)


def _settled(m: dict, final: float, extra: bool, text: str) -> Verdict:
    """Does not hold unless the final error is within TOL; holds when every event also
    settled and ``extra`` is true; a caveat otherwise."""
    if not final < TOL:
        return Verdict(FAILS, text)
    return Verdict(HOLDS if not _unsettled(m) and extra else CAVEAT, text)


def judge_tracking(m: dict) -> Verdict:
    """Errors converge after each change: every axis settles into ±TOL after each of its
    events before the next (holds); only the final error is within TOL (caveat)."""
    lost = _lost(m)
    if lost:
        return lost
    final = m["final_abs_e"]
    text = f"final max |e| = {fmt(final)} rad; {_settling_text(m)}"
    if not final < TOL:
        return Verdict(FAILS, text)
    unsettled = _unsettled(m)
    if not unsettled:
        return Verdict(HOLDS, text)
    return Verdict(CAVEAT, text + f" (∞: {', '.join(unsettled)} not settled before its next event)")


def judge_estimates(m: dict) -> Verdict:
    """Final relative error of every estimate below ESTIMATE_HOLDS (holds) or
    ESTIMATE_CAVEAT (caveat)."""
    lost = _lost(m)
    if lost:
        return lost
    rel = {k[: -len("_rel_error")]: v for k, v in m.items() if k.endswith("_rel_error")}
    if not rel:
        return Verdict(FAILS, "no estimates recorded")
    text = "final |P̂ − P|/|P|: " + ", ".join(
        f"{ESTIMATE_LABELS.get(k, k).split(' =')[0]} {pct(v)}" for k, v in rel.items()
    )
    return _graded(max(rel.values()), ESTIMATE_HOLDS, ESTIMATE_CAVEAT, text)


def judge_disturbance(m: dict) -> Verdict:
    """Errors decay after each jump (settling into ±TOL before the next event, final error
    within TOL) without significant overshoot (< OVERSHOOT of the jump)."""
    lost = _lost(m)
    if lost:
        return lost
    final, over = m["final_abs_e"], m["overshoot"]
    text = f"final max |e| = {fmt(final)} rad; overshoot {pct(over)} of the jump; "
    text += _settling_text(m)
    return _settled(m, final, not over >= OVERSHOOT, text)


def judge_saturation(m: dict) -> Verdict:
    """Control signals reach the ±20 N limits at some sample."""
    lost = _lost(m)
    if lost:
        return lost
    fraction = m["saturation_fraction"]
    text = f"saturated in {pct(fraction)} of the samples"
    return Verdict(HOLDS if fraction > 0 else FAILS, text)


def judge_initial(m: dict) -> Verdict:
    """All angles reach ±TOL of their targets within IC_HORIZON and stay there until each
    next event (holds); only the final error within TOL (caveat)."""
    lost = _lost(m)
    if lost:
        return lost
    final = m["final_abs_e"]
    text = f"final max |e| = {fmt(final)} rad; {_settling_text(m)}"
    return _settled(m, final, m["settling"] <= IC_HORIZON, text)


def judge_initial_saturation(m: dict) -> Verdict:
    """Controls saturate in the first IC_SATURATION_WINDOW s and not in the final window
    (holds); saturate at first and less at the end (caveat)."""
    lost = _lost(m)
    if lost:
        return lost
    start, end = m["saturation_start"], m["saturation_final"]
    text = (
        f"saturated in {pct(start)} of the first {IC_SATURATION_WINDOW:g} s and "
        f"{pct(end)} of the last {FINAL_WINDOW:g} s"
    )
    if start > 0 and end == 0:
        return Verdict(HOLDS, text)
    if start > 0 and end < start:
        return Verdict(CAVEAT, text)
    return Verdict(FAILS, text)


def judge_precision(m: dict) -> Verdict:
    """max |e| after PRECISION_SKIP below PRECISION_HOLDS (holds) or PRECISION_CAVEAT."""
    lost = _lost(m)
    if lost:
        return lost
    late = m["late_max_abs_e"]
    parts = ", ".join(f"{GREEK[a]} {fmt(m[f'late_max_abs_e_{a}'])}" for a in AXES)
    text = f"max |e| after {PRECISION_SKIP:g} s: {parts} rad; σ_e = {fmt(m['sigma_e'])} rad² s"
    return _graded(late, PRECISION_HOLDS, PRECISION_CAVEAT, text)


def judge_table2(m: dict, key: str, paper: float) -> Verdict:
    """Our value of ``key`` within TABLE2_FACTOR of the paper's: "holds with a caveat" (the
    paper's run length and amplitudes are unknown); otherwise "not reproduced (ours lower)"
    or "(ours higher)" ("does not hold" when ours is not a number)."""
    lost = _lost(m)
    if lost:
        return lost
    ours = m[key]
    r = ours / paper
    text = f"ours {fmt(ours)} vs paper {fmt(paper)} (ratio {fmt(r)})"
    if 1.0 / TABLE2_FACTOR <= r <= TABLE2_FACTOR:
        return Verdict(CAVEAT, text)
    return Verdict(not_reproduced([r]), text)


# ----------------------------------------------------------------------------- comparison


def _not_ready(rows: dict, names) -> Verdict | None:
    """FAILS when a controller the claim needs was not run or lost control."""
    missing = [n for n in names if n not in rows]
    if missing:
        return Verdict(FAILS, f"not run: {', '.join(missing)}")
    lost = [f"{n} lost control: {rows[n]['message']}" for n in names if not rows[n]["success"]]
    return Verdict(FAILS, "; ".join(lost)) if lost else None


def _listing(rows: dict, key: str, names=PAPER_THREE) -> str:
    return ", ".join(f"{paper_label(n)} {fmt(rows[n][key])}" for n in names)


def comparison_key(row: dict) -> str:
    """The σ_e a controller is compared on: its σ_e, or σ_e of ε + ψ when it commands no
    pitch θ* (e_θ ≡ 0)."""
    return "sigma_e" if row["pitch_command"] else "sigma_e_eps_psi"


def judge_lowest_tracking(rows: dict) -> Verdict:
    """The proposed method has the lowest σ_e of the paper's three (else: does not hold); a
    caveat when one of our further baselines is as low or lower on the comparable metric
    (σ_e, or σ_e of ε + ψ for a controller without θ*)."""
    bad = _not_ready(rows, PAPER_THREE)
    if bad:
        return bad
    a = rows["adaptive"]
    text = "σ_e: " + _listing(rows, "sigma_e")
    if not a["sigma_e"] < min(rows["pid"]["sigma_e"], rows["smc"]["sigma_e"]):
        return Verdict(FAILS, text)
    beaten = []
    for name, row in rows.items():
        if name in PAPER_THREE:
            continue
        if not row["success"]:
            text += f"; {name} lost control"
            continue
        key = comparison_key(row)
        label = "σ_e (ε+ψ)" if key == "sigma_e_eps_psi" else "σ_e"
        text += f"; {name} {label} {fmt(row[key])} (proposed {fmt(a[key])})"
        if not row[key] > a[key]:
            beaten.append(name)
    if beaten:
        return Verdict(CAVEAT, text + f" — as low or lower: {', '.join(beaten)}")
    return Verdict(HOLDS, text)


def judge_equal_effort(rows: dict) -> Verdict:
    """σ_c of PID within ±EFFORT_EQUAL of the proposed method's (holds, a caveat when σ_c of
    v2 + u2 differs by more than TABLE2_FACTOR); within TABLE2_FACTOR (caveat)."""
    bad = _not_ready(rows, ("adaptive", "pid"))
    if bad:
        return bad
    a, p = rows["adaptive"], rows["pid"]
    total = ratio(p["sigma_c"], a["sigma_c"])
    rest_a = a["sigma_c_v2"] + a["sigma_c_u2"]
    rest_p = p["sigma_c_v2"] + p["sigma_c_u2"]
    rest = ratio(rest_p, rest_a)
    text = (
        f"σ_c: proposed {fmt(a['sigma_c'])}, PID {fmt(p['sigma_c'])} (PID/proposed "
        f"{fmt(total)}); of v2 + u2 alone: {fmt(rest_a)} and {fmt(rest_p)} (ratio {fmt(rest)})"
    )
    if abs(total - 1.0) <= EFFORT_EQUAL:
        if 1.0 / TABLE2_FACTOR <= rest <= TABLE2_FACTOR:
            return Verdict(HOLDS, text)
        return Verdict(CAVEAT, text + " — equal totals, set by the hover thrust in v1")
    if 1.0 / TABLE2_FACTOR <= total <= TABLE2_FACTOR:
        return Verdict(CAVEAT, text)
    return Verdict(FAILS, text)


def judge_highest_smc_tracking(rows: dict) -> Verdict:
    """The SMC has the highest σ_e of the paper's three and also the highest σ_e of ε + ψ
    (holds); the highest σ_e only, i.e. through its pitch error e_θ (caveat)."""
    bad = _not_ready(rows, PAPER_THREE)
    if bad:
        return bad
    s = rows["smc"]
    text = "σ_e: " + _listing(rows, "sigma_e") + "; σ_e (ε+ψ): "
    text += _listing(rows, "sigma_e_eps_psi")
    if not s["sigma_e"] > max(rows["adaptive"]["sigma_e"], rows["pid"]["sigma_e"]):
        return Verdict(FAILS, text)
    others = max(rows["adaptive"]["sigma_e_eps_psi"], rows["pid"]["sigma_e_eps_psi"])
    if s["sigma_e_eps_psi"] > others:
        return Verdict(HOLDS, text)
    share = ratio(s["sigma_e_theta"], s["sigma_e"])
    return Verdict(CAVEAT, text + f" — highest through e_θ ({pct(share)} of its σ_e)")


def judge_highest_smc_effort(rows: dict) -> Verdict:
    """The SMC has the highest σ_c of the paper's three."""
    bad = _not_ready(rows, PAPER_THREE)
    if bad:
        return bad
    text = "σ_c: " + _listing(rows, "sigma_c")
    s = rows["smc"]["sigma_c"]
    highest = s > max(rows["adaptive"]["sigma_c"], rows["pid"]["sigma_c"])
    return Verdict(HOLDS if highest else FAILS, text)


def _final_errors(row: dict) -> str:
    return ", ".join(f"{GREEK[x]} {fmt(row[f'final_abs_e_{x}'])}" for x in AXES)


def judge_errors_to_zero(rows: dict) -> Verdict:
    """The proposed method's final max |e| (last FINAL_WINDOW s, every axis) below TOL."""
    bad = _not_ready(rows, ("adaptive",))
    if bad:
        return bad
    a = rows["adaptive"]
    text = f"proposed, final |e|: {_final_errors(a)} rad"
    return Verdict(HOLDS if a["final_abs_e"] < TOL else FAILS, text)


def judge_smc_residual(rows: dict) -> Verdict:
    """The SMC does not bring its errors to zero: its final |e_ε| or |e_ψ| at least TOL
    (holds); only its pitch error e_θ (against a chattering θ*) at least TOL (caveat)."""
    bad = _not_ready(rows, ("smc",))
    if bad:
        return bad
    s = rows["smc"]
    text = f"SMC, final |e|: {_final_errors(s)} rad"
    if max(s["final_abs_e_eps"], s["final_abs_e_psi"]) >= TOL:
        return Verdict(HOLDS, text)
    if s["final_abs_e_theta"] >= TOL:
        return Verdict(CAVEAT, text + f" — ε and ψ within ±{TOL} rad, only e_θ is not")
    return Verdict(FAILS, text)


def judge_chattering(rows: dict) -> Verdict:
    """Control variation of the sign SMC at least CHATTER_HOLDS (holds) or CHATTER_CAVEAT
    (caveat) times that of the boundary-layer SMC."""
    bad = _not_ready(rows, ("smc", "smc-boundary"))
    if bad:
        return bad
    sign, layer = rows["smc"]["control_variation"], rows["smc-boundary"]["control_variation"]
    r = ratio(sign, layer)
    text = (
        f"Σ|Δv1| + |Δv2| + |Δu2|: smc {fmt(sign)} N, smc-boundary {fmt(layer)} N (ratio {fmt(r)})"
    )
    if "adaptive" in rows:
        text += f", proposed {fmt(rows['adaptive']['control_variation'])} N"
    if r >= CHATTER_HOLDS:
        return Verdict(HOLDS, text)
    if r >= CHATTER_CAVEAT:
        return Verdict(CAVEAT, text)
    return Verdict(FAILS, text)


def paper_ratios(key: str) -> dict[str, float]:
    """Table 2's PID/proposed and SMC/proposed ratios of ``key`` ("sigma_e" or "sigma_c")."""
    i = ("sigma_e", "sigma_c").index(key)
    base = PAPER_TABLE2_ALL["adaptive"][i]
    return {n: PAPER_TABLE2_ALL[n][i] / base for n in ("pid", "smc")}


def judge_table2_ratios(rows: dict, key: str) -> Verdict:
    """Our PID/proposed and SMC/proposed ratios of ``key`` both within TABLE2_FACTOR of the
    paper's: "holds with a caveat" (the setups differ); otherwise "not reproduced" with the side
    of the ratios outside the band."""
    bad = _not_ready(rows, PAPER_THREE)
    if bad:
        return bad
    paper = paper_ratios(key)
    ours = {n: ratio(rows[n][key], rows["adaptive"][key]) for n in paper}
    text = "; ".join(f"{paper_label(n)}/proposed ours {fmt(ours[n])} vs paper {fmt(paper[n])}"
                     for n in paper)  # fmt: skip
    within = {n: 1.0 / TABLE2_FACTOR <= ours[n] / paper[n] <= TABLE2_FACTOR for n in paper}
    if all(within.values()):
        return Verdict(CAVEAT, text)
    return Verdict(not_reproduced(ours[n] / paper[n] for n in paper if not within[n]), text)


# ----------------------------------------------------------------------------- robust targets


def _lost_targets(m: dict, names) -> Verdict | None:
    lost = [f"{n} lost control ({m['lost'][n]})" for n in names if n in m["lost"]]
    return Verdict(FAILS, "; ".join(lost)) if lost else None


def judge_robust_complete(m: dict) -> Verdict:
    """T1: every run of the robust variant keeps control."""
    runs = [*m["presets"], *([EXCITATION] if m["excitation_run"] else [])]
    if not runs:
        return Verdict(FAILS, "not run")
    lost = m["lost"]
    if lost:
        return Verdict(FAILS, "lost control: " + "; ".join(f"{n} ({v})" for n, v in lost.items()))
    return Verdict(HOLDS, f"all {len(runs)} runs completed ({', '.join(runs)})")


def judge_robust_jumps(m: dict) -> Verdict:
    """T2: after each state jump every error back inside ±TOL within JUMP_RECOVERY s and
    staying there until the next jump."""
    bad = _lost_targets(m, ("disturbances",))
    if bad:
        return bad
    rec = m["jump_recoveries"]
    if not rec:
        return Verdict(FAILS, "no state jump measured")
    text = (
        "recovery into ±0.02 rad after the jump at "
        + "; ".join(
            f"{t0:g} s: " + ", ".join(f"{GREEK[a]} {fmt(r)}" for t, a, r in rec if t == t0)
            for t0 in sorted({t for t, _, _ in rec})
        )
        + f" s (worst {fmt(m['jump_recovery_worst'])} s)"
    )
    return Verdict(HOLDS if m["jump_recovery_worst"] <= JUMP_RECOVERY else FAILS, text)


def judge_robust_initial(m: dict) -> Verdict:
    """T3: from the initial errors every error inside ±TOL within ROBUST_IC_HORIZON s and
    staying there to the end of the run."""
    bad = _lost_targets(m, ("initial-conditions",))
    if bad:
        return bad
    settle = m["ic_settle"]
    text = f"all errors within ±{TOL} rad from {fmt(settle)} s on"
    ok = settle <= ROBUST_IC_HORIZON and settle < m["ic_duration"]
    return Verdict(HOLDS if ok else FAILS, text)


def judge_robust_sigma(m: dict) -> Verdict:
    """T4: σ_e of each SIGMA_PRESETS run no worse than the paper preset's nominal σ_e."""
    bad = _lost_targets(m, SIGMA_PRESETS)
    if bad:
        return bad
    bound = m["paper_sigma_e"]
    values = {n: m[f"sigma_e_{n}"] for n in SIGMA_PRESETS}
    text = ", ".join(f"{n} {fmt(v)}" for n, v in values.items())
    text += f" rad² s vs paper preset's nominal {fmt(bound)}"
    missed = [n for n, v in values.items() if not v <= bound]
    if missed:
        return Verdict(FAILS, text + f" — worse: {', '.join(missed)}")
    return Verdict(HOLDS, text)


def judge_robust_estimates(m: dict) -> Verdict:
    """T5: on the excitation preset all four estimates within EXCITATION_TOL of their true
    values from some time on (to the end of the run); the paper preset's time is reported."""
    if not m["excitation_run"]:
        return Verdict(FAILS, "excitation preset not run")
    bad = _lost_targets(m, (EXCITATION,))
    if bad:
        return bad

    def side(prefix, label):
        finals = ", ".join(fmt(v, 2) for k, v in m.items()
                           if k.startswith(f"{prefix}_final_rel_"))  # fmt: skip
        conv = m[f"{prefix}_conv_time"]
        when = f"from {fmt(conv)} s" if math.isfinite(conv) else "never"
        return f"{label}: {when} (final relative errors {finals})"

    text = side("robust", ROBUST_CONTROLLER)
    if m["paper_excitation_run"]:
        text += "; " + side("paper", "paper preset")
    return Verdict(HOLDS if math.isfinite(m["robust_conv_time"]) else FAILS, text)
