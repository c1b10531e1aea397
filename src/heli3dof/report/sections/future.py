"""Section "The paper's future work": the comparative study of ``studies.study``
(``heli3dof study``), its claims — each a claim, a judge and a verdict, as in ``claims`` — its
rankings with bootstrap intervals and its per-controller rows. ``render_study`` is also the
body of DIR/study.md."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from ..judges import CAVEAT, FAILS, HOLDS, Verdict
from ..tables import fmt, markdown_table

TITLE = "The paper's future work: a comparative study (not in the paper)"

#: The targets of issue 23 for the advanced schemes on nominal.
NOMINAL_SIGMA = 0.05
#: The figure files of the study, by family (written next to study.md).
FIGURES = {f: f"study_{f}.png" for f in ("paper", "lab", "monte-carlo")}


@dataclass(frozen=True)
class StudyClaim:
    """A claim of the study: ``ident``, what it says, how it is decided, its judge and the
    family of units it reads (a claim whose family did not run is not judged)."""

    ident: str
    claim: str
    test: str
    judge: Callable[[object], Verdict]
    family: str
    #: A controller the claim is about (None: the advanced schemes, any of which suffices).
    about: str | None = None


def _advanced(study):
    from ...studies.study import ADVANCED

    return [n for n in ADVANCED if study.entry(n) is not None]


def judge_nominal(study) -> Verdict:
    bad, seen = [], []
    for name in _advanced(study):
        r = study.row("paper", "nominal", name)
        if r is None:
            bad.append(f"{name} not run")
            continue
        seen.append(f"{name} {fmt(r['sigma_e'])}" if r["success"] else f"{name} lost")
        if not (r["success"] and r["sigma_e"] <= NOMINAL_SIGMA):
            bad.append(name)
    if not seen:
        return Verdict(FAILS, "none of the advanced schemes ran: " + ", ".join(bad))
    return Verdict(FAILS if bad else HOLDS, "σ_e: " + ", ".join(seen))


def judge_realistic(study) -> Verdict:
    kept, lost = [], []
    for name in _advanced(study):
        r = study.row("lab", "realistic", name)
        if r is None:
            lost.append(f"{name} not run")
        elif r["success"]:
            kept.append(f"{name} σ_e {fmt(r['sigma_e'])}")
        else:
            lost.append(f"{name}: {r['message']}")
    if not kept and not lost:
        return Verdict(FAILS, "none of the advanced schemes ran")
    return Verdict(FAILS if lost else HOLDS, "; ".join(kept + lost))


def _judge_best(family: str):
    def judge(study) -> Verdict:
        import numpy as np

        from ...studies.study import versus

        ranking = study.rankings.get(family) or []
        names = [r.controller for r in ranking]
        if "adaptive" not in names:
            return Verdict(FAILS, f"not run on {family}")
        at = names.index("adaptive")
        if at == 0:
            return Verdict(HOLDS, f"the paper's controller ranks 1st of {len(names)}")
        rng = np.random.default_rng(np.random.SeedSequence(study.options["seed"],
                                                           spawn_key=(23, 1)))  # fmt: skip
        real: list[str] = []
        unclear: list[str] = []
        for name in names[:at]:
            win, ci, is_real = versus(study.rows, family, name, "adaptive", rng,
                                      study.options["resamples"])  # fmt: skip
            text = f"{name} (wins {fmt(win, 2)} {_ci(ci, 2)})"
            (real if is_real else unclear).append(text)
        where = f"rank {at + 1} of {len(names)}"
        if real:
            return Verdict(FAILS, f"{where}; really better: {', '.join(real)}" + (
                f"; not clearly: {', '.join(unclear)}" if unclear else ""))  # fmt: skip
        return Verdict(CAVEAT, f"{where}, but no difference to those ahead is real: "
                               f"{', '.join(unclear)}")  # fmt: skip

    return judge


STUDY_CLAIMS = (
    StudyClaim(
        "F1", f"backstepping, nmpc and rbf-adaptive keep control on nominal with σ_e ≤ "
        f"{NOMINAL_SIGMA} (the paper's Table 2 level for its controller)",
        "the nominal preset's run of each, registry defaults (or the tuned configuration)",
        judge_nominal, "paper",
    ),
    StudyClaim(
        "F2", "backstepping, nmpc and rbf-adaptive keep control on realistic",
        "the realistic preset's run of each; a lost run's message is its diagnosis",
        judge_realistic, "lab",
    ),
    *(StudyClaim(
        f"F{3 + i}", f"the paper's controller is the best of the schemes on {title}",
        "its place in the family's ranking (kept fraction, then median σ_e(ε+ψ) with lost "
        "= ∞); each one ahead of it is *really* better when the paired bootstrap interval "
        "of its win rate against it excludes ½ (does not hold), else a caveat",
        _judge_best(family), family, "adaptive",
    ) for i, (family, title) in enumerate((
        ("paper", "its own six experiments"), ("lab", "the lab plants"),
        ("monte-carlo", "the ±50 % Monte Carlo"),
    ))),
)  # fmt: skip


def assess(study) -> list[tuple[StudyClaim, Verdict]]:
    """Every study claim whose family was run and ranked (with the controller it is about),
    with its verdict."""
    out = []
    for c in STUDY_CLAIMS:
        ranked = [r.controller for r in study.rankings.get(c.family) or []]
        if ranked and (c.about is None or c.about in ranked):
            out.append((c, c.judge(study)))
    return out


# ----------------------------------------------------------------------------- rendering


def _ci(ci, digits=3) -> str:
    lo, hi = ci
    if math.isnan(lo):
        return "n too small"
    return f"[{fmt(lo, digits)}, {fmt(hi, digits)}]"


def _outcome(row) -> str:
    if row["success"]:
        return fmt(row["sigma_e_eps_psi"])
    if row["error"]:
        return f"– ({row['error']})"
    t = row["t_fail"]
    lost = f"lost at {fmt(t)} s" if math.isfinite(t) else "lost"
    return f"{lost} ({fmt(row['sigma_e_eps_psi'])} partial)"


def ranking_table(study, family: str) -> str:
    head = ["rank", "controller", "units", "kept", "kept 95 %", "median σ_e(ε+ψ)",
            "95 % interval", "median σ_c", "step time [µs]", "wins vs next", "95 %",
            "real?"]  # fmt: skip
    rows = []
    for r in study.rankings.get(family, []):
        rows.append([
            r.rank, r.controller, r.units, f"{r.kept}/{r.units}", _ci(r.kept_ci, 2),
            fmt(r.median), _ci(r.median_ci), fmt(r.sigma_c),
            fmt(1e6 * study.step_time(r.controller)), fmt(r.win_next, 2),
            _ci(r.win_next_ci, 2), {True: "yes", False: "no", None: "–"}[r.real_next],
        ])  # fmt: skip
    return markdown_table(head, rows)


def _unit_table(study, family: str) -> str:
    units = list(dict.fromkeys(r["unit"] for r in study.rows
                               if r["family"] == family and r["unit"] != "-"))  # fmt: skip
    head = ["controller", *units]
    rows = []
    for e in study.entries:
        n = e.name
        if e.error:
            rows.append([f"{n} (not run: {e.error[:60]}…)", *("–" for _ in units)])
            continue
        cells = []
        for u in units:
            row = study.row(family, u, n)
            cells.append("–" if row is None else _outcome(row))
        rows.append([n, *cells])
    return markdown_table(head, rows)


def _mc_summary(study) -> str:
    head = ["controller", "draws", "kept", "median σ_e(ε+ψ), kept draws", "lost draws: first"]
    rows = []
    for e in study.entries:
        mine = [r for r in study.rows if r["family"] == "monte-carlo" and r["controller"] == e.name]
        if not mine:
            continue
        kept = [r["sigma_e_eps_psi"] for r in mine if r["success"]]
        lost = [r for r in mine if not r["success"]]
        first = _outcome(lost[0]) + f" ({lost[0]['unit']})" if lost else "–"
        median = fmt(sorted(kept)[len(kept) // 2]) if kept else "–"
        rows.append([e.name, len(mine), f"{len(kept)}/{len(mine)}", median, first])
    return markdown_table(head, rows)


def render_study(study, figures: dict[str, str] | None = None) -> str:
    """The study as Markdown (the body of study.md and of the report's section)."""
    from ...studies.study import FAMILY_TITLES, MIN_UNITS

    opts = study.options
    lines = [
        "The paper's conclusion: \"a comparative study against various advanced control "
        'schemes can be envisioned". Its introduction names adaptive integral backstepping '
        "(Gao and Fang 2012) and RBF neural-network control (Zou and Zheng 2015; Chen et al. "
        "2016); nonlinear MPC with input limits is the scheme a reader asks about first. Each "
        "runs on the paper's six experiments, on the lab plants and on a Monte Carlo of "
        "±50 % plants (`heli3dof study`; `heli3dof.studies.study`).",
        "",
        "Configurations (the same procedure for every controller: registry defaults unless a "
        "tuned configuration is given with `--tuned DIR`; no tuner ran here unless a row "
        "says *tuned*; the sources of backstepping and RBF control give gains for their own "
        "rigs, not for Table 1, so none are shown beside):",
        "",
    ]
    for e in study.entries:
        how = e.error or (f"{e.source}; {'plain Python' if e.python else 'compiled'}; "
                          f"{e.draws} Monte Carlo draws")  # fmt: skip
        lines.append(f"- `{e.name}`: {how}")
    lines += [
        "",
        f"Monte Carlo: draws 0 … n − 1 of seed {opts.get('seed')} (the same plants for every "
        f"controller), {opts.get('draws')} for the compiled controllers, "
        f"{opts.get('slow_draws')} for the plain-Python ones (a 20 s run of nmpc costs "
        "seconds). Ranking: kept fraction first, then the median of σ_e(ε+ψ) over the "
        "units with a lost run counted as ∞ (a lost run's σ_e is partial), so a lost run "
        "never ranks ahead of a kept one; σ_e of roll and yaw because nmpc and lqr command "
        "no θ* (e_θ ≡ 0). Intervals: percentile bootstrap 95 %, "
        f"{opts.get('resamples')} resamples of the units (fewer than {MIN_UNITS} units: "
        "none); *wins vs next*: the fraction of shared units where it beats the next one "
        "down, *real* when its paired interval excludes ½. Step time: the median wall time "
        "per sample of the single runs, engine included (compile excluded); the machine's "
        "load enters it.",
        "",
        "### Claims",
        "",
        markdown_table(
            ["", "claim", "test", "verdict", "measured"],
            [[c.ident, c.claim, c.test, v.verdict, v.measured] for c, v in assess(study)],
        ),
    ]
    for family in opts.get("families", []):
        lines += ["", f"### Ranking on {FAMILY_TITLES[family]}", "", ranking_table(study, family)]
        if figures and family in figures:
            lines += ["", f"![{family}]({figures[family]})"]
        if family == "monte-carlo":
            lines += ["", _mc_summary(study)]
        else:
            lines += ["", "σ_e(ε+ψ) per unit:", "", _unit_table(study, family)]
    lines += [
        "",
        "PPO: the policy of `examples/train_ppo.py` is not in the study. Its weights come "
        "from a training run (none is shipped) and it runs through torch/stable-baselines3, "
        "which heli3dof does not depend on; a study entry would need the trained weights "
        "exported to numpy. Left out, not lost.",
        "",
        f"The study took {fmt(study.elapsed)} s.",
    ]
    return "\n".join(lines)


def render(ctx) -> str:
    study = getattr(ctx.data, "study", None)
    if study is None:
        return (
            "Not run by `heli3dof reproduce` (it takes minutes): `heli3dof study --out DIR` "
            "runs the comparative study of the paper's future work (adaptive integral "
            "backstepping, nonlinear MPC and RBF neural-network control beside the paper's "
            "controller and ours) and writes DIR/study.md with this section's tables, "
            "claims and figures."
        )
    figures = {f: ctx.figures[f"study_{f}"] for f in FIGURES if f"study_{f}" in ctx.figures}
    return render_study(study, figures)
