"""Section "Claims": every claim with its test, what we measured and the verdict; the
verdict per experiment; the thresholds; why runs lost control or miss a claim; and Table 2
for the proposed method."""

from __future__ import annotations

import dataclasses

from ...analysis.report_numbers import FINAL_WINDOW, IC_SATURATION_WINDOW, PRECISION_SKIP, TOL
from ...studies.robust import EXCITATION_TOL, ROBUST, ROBUST_CONTROLLER
from ..claims import COMPARISON, COMPARISON_SOURCE
from ..context import ReportContext
from ..diagnose import diagnose_failure, diagnose_miss
from ..judges import (
    CAVEAT,
    CHATTER_CAVEAT,
    CHATTER_HOLDS,
    EFFORT_EQUAL,
    ESTIMATE_CAVEAT,
    ESTIMATE_HOLDS,
    FAILS,
    HOLDS,
    IC_HORIZON,
    JUMP_RECOVERY,
    NOT_REPRODUCED,
    OVERSHOOT,
    PAPER_TABLE2,
    PRECISION_CAVEAT,
    PRECISION_HOLDS,
    ROBUST_IC_HORIZON,
    TABLE2_FACTOR,
    worst,
)
from ..outline import ref
from ..tables import AXES, fmt, markdown_table

# The title names the paper's results section, not a section of this report.
TITLE = "Claims of Section 4 and what we measured"


def experiment_verdicts(ctx: ReportContext) -> list[list]:
    """Rows (experiment, paper figure, kept control, worst verdict of its claims) for every
    experiment run, the comparison and the robust study included."""

    def worst_of(experiment):
        return worst(v.verdict for c, v in ctx.verdicts if c.experiment == experiment)

    rows = [[r.scenario.name, r.scenario.figure, fmt(r.measured["success"]),
             worst_of(r.scenario.name)] for r in ctx.runs]  # fmt: skip
    if ctx.rows:
        kept = all(r["success"] for r in ctx.rows.values())
        rows.append([COMPARISON, COMPARISON_SOURCE, fmt(kept), worst_of(COMPARISON)])
    robust = ctx.data.robust
    if robust is not None:
        rows.append([ROBUST, f"— ({ROBUST_CONTROLLER}, our targets)",
                     fmt(robust.measured["success"]), worst_of(ROBUST)])  # fmt: skip
    return rows


def missed_claims(ctx: ReportContext) -> dict[str, list[int]]:
    """Run name -> the numbers of its claims that do not plainly hold, for the runs that
    kept control and miss at least one."""
    out = {}
    for run in ctx.runs:
        name = run.scenario.name
        missed = [i for i, _, v in ctx.numbered(name) if v.verdict != HOLDS]
        if run.measured["success"] and missed:
            out[name] = missed
    return out


def _thresholds() -> list[str]:
    return [
        f"- settling band ±{TOL} rad on every error (settling 0 s: the error never left the "
        "band; ∞: it did not return into the band before the axis's next event); final error "
        f"= largest |e| over the last {FINAL_WINDOW:g} s, must be < {TOL} rad;",
        f"- estimates: final relative error < {ESTIMATE_HOLDS:.0%} holds, < "
        f"{ESTIMATE_CAVEAT:.0%} holds with a caveat;",
        f"- disturbances: overshoot (opposite-sign excursion of the jumped axis's error) "
        f"< {OVERSHOOT:.0%} of the jump;",
        f"- initial conditions: settled within {IC_HORIZON:g} s; saturation expected in the "
        f"first {IC_SATURATION_WINDOW:g} s and none in the last {FINAL_WINDOW:g} s;",
        f"- sine: max |e| after {PRECISION_SKIP:g} s < {PRECISION_HOLDS} rad holds, < "
        f"{PRECISION_CAVEAT} rad holds with a caveat;",
        f"- Table 2: within a factor {TABLE2_FACTOR:g} holds with a caveat (the setup is "
        "unknown), otherwise not reproduced, with the side ours lies on (ours lower / "
        "higher: a number to reproduce, not a better or worse controller); the same for the "
        "PID/proposed and SMC/proposed ratios;",
        f"- comparison: ranking by σ_e and σ_c of the paper's three controllers (adaptive, "
        f"pid, smc = sign SMC); “equal control effort”: σ_c of PID within ±{EFFORT_EQUAL:.0%} "
        f"of the proposed method's (a caveat when σ_c of v2 + u2 differs by more than a "
        f"factor {TABLE2_FACTOR:g}); errors “to zero”: final |e| < {TOL} rad; chattering: "
        f"control variation of smc ≥ {CHATTER_HOLDS:g}× smc-boundary's (caveat ≥ "
        f"{CHATTER_CAVEAT:g}×); lqr (no θ*) compared on σ_e of ε + ψ;",
        f"- robust targets (ours, {ref('robust')}): T2 recovery within {JUMP_RECOVERY:g} s "
        f"after each jump, T3 within {ROBUST_IC_HORIZON:g} s, T4 σ_e ≤ the paper preset's "
        f"nominal σ_e, T5 every estimate within {EXCITATION_TOL:.0%} from some time on; each "
        "holds or does not hold (no caveat).",
    ]


def effort_scale(sc) -> tuple[float, float, float]:
    """(limit [N], bound 3·limit²·T [N² s], hover cost (G/L_a)² [N²]) of a scenario."""
    c = sc.controller
    is_config = dataclasses.is_dataclass(c) and not isinstance(c, type)
    cfg = dataclasses.asdict(c) if is_config else {}
    limit = float(cfg.get("limit", 20.0))
    return limit, 3 * limit**2 * sc.duration, sc.plant.hover_thrust**2


def hover_text(sc) -> str:
    """Why an absolute σ_c cannot be matched: the bound from the limits and the hover cost."""
    limit, bound, hover = effort_scale(sc)
    return (
        f"With |v1|, |v2|, |u2| ≤ {limit:g} N, σ_c ≤ 3·{limit:g}²·T = {fmt(bound, 4)} N² s for "
        f"T = {sc.duration:g} s, and holding the hover alone costs v1² = (G/L_a)² = "
        f"{hover:.3g} N² per second, {fmt(hover * sc.duration, 3)} N² s over the run."
    )


def _table2(ctx: ReportContext) -> str:
    nominal = ctx.run("nominal")
    if nominal is None:
        return "The nominal preset was not run."
    m, sc = nominal.measured, nominal.scenario
    hover = effort_scale(sc)[2]
    rows = [
        ["σ_e [rad² s]", fmt(PAPER_TABLE2["sigma_e"]), fmt(m.get("sigma_e"), 4),
         " + ".join(fmt(m.get(f"sigma_e_{a}")) for a in AXES) + " (ε + ψ + θ)"],
        ["σ_c [N² s]", fmt(PAPER_TABLE2["sigma_c"]), fmt(m.get("sigma_c"), 4),
         " + ".join(fmt(m.get(f"sigma_c_{k}")) for k in ("v1", "v2", "u2")) + " (v1 + v2 + u2)"],
    ]  # fmt: skip
    return "\n".join(
        [
            markdown_table(["metric", "paper, proposed method", "ours, nominal", "parts"], rows),
            "",
            f"The paper states neither the run length nor the reference amplitudes behind "
            f"Table 2, so only the order of magnitude can be compared. Our nominal run lasts "
            f"{sc.duration:g} s. {hover_text(sc)} The paper's 1.4×10⁴ therefore implies either "
            f"a far longer run (≈ {PAPER_TABLE2['sigma_c'] / hover:.0f} s of hovering) or "
            f"control signals near their limits for most of {sc.duration:g} s. The PID and SMC "
            f"columns of Table 2 are in {ref('comparison')}.",
        ]
    )


def render(ctx: ReportContext) -> str:
    verdicts = ctx.verdicts
    claim_rows = [[i, c.experiment, c.source, f"“{c.quote}”", c.test, v.measured,
                   f"**{v.verdict}**"] for i, c, v in ctx.numbered()]  # fmt: skip
    counts = {k: sum(v.verdict == k for _, v in verdicts) for k in (HOLDS, CAVEAT, FAILS)}
    counts["apart"] = sum(v.verdict in NOT_REPRODUCED for _, v in verdicts)
    lines = [
        "The verdicts are decided by code (`heli3dof.report.judges.judge_*`) from the numbers "
        "in the *measured* column, against the thresholds listed below the table. Nothing was "
        "tuned to make a claim hold: the presets follow the paper, with the interpretation "
        f"choices of {ref('interpretation')} of this report. A run that lost control fails "
        "every claim made on it.",
        "",
        markdown_table(["#", "experiment", "source", "paper", "test", "measured", "verdict"],
                       claim_rows),
        "",
        "Verdict per experiment (the worst of its claims):",
        "",
        markdown_table(["experiment", "paper figure", "kept control", "verdict"],
                       experiment_verdicts(ctx)),
        "",
        f"Of {len(verdicts)} claims: {counts[HOLDS]} hold, {counts[CAVEAT]} hold with a caveat, "
        f"{counts[FAILS]} do not hold, {counts['apart']} are numbers not reproduced.",
        "",
        "Thresholds:",
        "",
        *_thresholds(),
        "",
        "### Runs that lost control",
        "",
    ]  # fmt: skip
    failed = [r for r in ctx.runs if not r.measured["success"]]
    for run in failed:
        lines.append(diagnose_failure(run.scenario, run.result))
        fig = ctx.figures.get(run.scenario.name)
        if fig:
            lines += ["", f"![{run.scenario.name}: lost control]({fig})"]
        lines.append("")
    if not failed:
        lines += ["None: every run kept control.", ""]
    lines += [
        "### Runs that kept control but miss a claim",
        "",
        "What the recorded signals show in each such run (the figure of the experiment is in "
        f"{ref('figures')}); read with the claim's measured column above.",
        "",
    ]
    for name, missed in missed_claims(ctx).items():
        missing = ctx.run(name)
        if missing is not None:  # missed_claims names runs of ctx
            lines.append(f"- {diagnose_miss(missing.scenario, missing.result, missed)}")
    lines += ["", "### Table 2 (proposed method)", "", _table2(ctx)]
    return "\n".join(lines)
