"""``heli3dof study``: the comparative study of ``studies.study``, written to --out as
study.csv (one row per unit and controller), rankings.csv, study.md (the report section's
body, ``sections.future``) and one figure per family; ``add_parser`` registers the command."""

from __future__ import annotations

import csv
import dataclasses
import io
import math
import sys
from pathlib import Path

import numpy as np

from ..io import atomic_write
from ..studies.study import (
    COLUMNS,
    FAMILY_TITLES,
    STUDY_CONTROLLERS,
    Study,
    load_tuned,
    run_study,
)

RANKING_COLUMNS = (
    "family", "rank", "controller", "units", "kept", "kept_ci_low", "kept_ci_high", "median",
    "median_ci_low", "median_ci_high", "sigma_c", "win_next", "win_next_ci_low",
    "win_next_ci_high", "real_next",
)  # fmt: skip


def _csv(columns, rows) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue()


def ranking_rows(study: Study) -> list[dict]:
    out = []
    for family, ranking in study.rankings.items():
        for r in ranking:
            d = dataclasses.asdict(r)
            for key in ("kept_ci", "median_ci", "win_next_ci"):
                d[f"{key}_low"], d[f"{key}_high"] = d.pop(key)
            d["family"] = family
            out.append(d)
    return out


def family_figure(study: Study, family: str):
    """Per controller (ranking order, best on top): σ_e(ε+ψ) of each unit (dots; lost units
    as crosses at the right edge), the median and its 95 % interval (bar)."""
    from ..plots import new_figure

    ranking = study.rankings[family]
    fig = new_figure(7.0, 0.45 * len(ranking) + 1.4)
    ax = fig.add_subplot()
    finite = [r["sigma_e_eps_psi"] for r in study.rows if r["family"] == family
              and r["success"] and math.isfinite(r["sigma_e_eps_psi"])
              and r["sigma_e_eps_psi"] > 0]  # fmt: skip
    lo = min(finite, default=1e-3) / 2
    hi = max(finite, default=1.0) * 4
    for y, r in enumerate(reversed(ranking)):
        rows = [x for x in study.rows if x["family"] == family and x["controller"] == r.controller
                and x["unit"] != "-"]  # fmt: skip
        kept = np.array([x["sigma_e_eps_psi"] for x in rows if x["success"]])
        kept = np.clip(kept, lo, hi)
        lost = sum(not x["success"] for x in rows)
        jitter = np.linspace(-0.15, 0.15, kept.size) if kept.size > 1 else np.zeros(kept.size)
        ax.plot(kept, y + jitter, ".", color="C0", alpha=0.5, ms=4)
        if lost:
            ax.plot([hi] * lost, y + np.linspace(-0.15, 0.15, lost), "x", color="C3", ms=5)
        med = min(r.median, hi)
        ax.plot([med], [y], "|", color="k", ms=14, mew=2)
        a, b = r.median_ci
        if math.isfinite(a):
            ax.plot([max(a, lo), min(b, hi)], [y, y], "-", color="k", lw=1.5)
    ax.set_yticks(range(len(ranking)))
    ax.set_yticklabels([f"{r.rank}. {r.controller} ({r.kept}/{r.units})"
                        for r in reversed(ranking)])  # fmt: skip
    ax.set_xscale("log")
    ax.set_xlim(lo, hi * 1.3)
    ax.set_xlabel("σ_e(ε+ψ) [rad² s]   (×: lost control; bar: median, 95 % interval)")
    ax.set_title(f"Comparative study: {FAMILY_TITLES[family]}")
    return fig


def write_study(study: Study, out_dir, *, figures: bool = True) -> list[Path]:
    """Write study.csv, rankings.csv, study.md and study_<family>.png into ``out_dir``."""
    from ..plots import save_png
    from .sections.future import FIGURES, TITLE, render_study

    out = Path(out_dir)
    paths = []
    drawn = {}
    if figures:
        for family in study.rankings:
            if study.rankings[family]:
                paths.append(save_png(family_figure(study, family), out / FIGURES[family]))
                drawn[family] = FIGURES[family]
    texts = (
        ("study.csv", _csv(COLUMNS, study.rows)),
        ("rankings.csv", _csv(RANKING_COLUMNS, ranking_rows(study))),
        ("study.md", f"# {TITLE}\n\n{render_study(study, drawn)}\n"),
    )
    for name, text in texts:
        with atomic_write(out / name) as fh:
            fh.write(text)
        paths.append(out / name)
    return paths


def _study(args) -> int:
    from ..errors import ConfigError

    names = STUDY_CONTROLLERS
    if args.controllers is not None:
        names = tuple(n.strip() for n in args.controllers.split(",") if n.strip())
        if not names:
            raise ConfigError("--controllers needs at least one name")
    tuned = load_tuned(args.tuned) if args.tuned else None
    progress = None if args.quiet else (lambda m: print(m, file=sys.stderr))
    study = run_study(names, draws=args.draws, slow_draws=args.slow_draws, seed=args.seed,
                      tuned=tuned, progress=progress)  # fmt: skip
    from .sections.future import assess

    for claim, verdict in assess(study):
        print(f"{claim.ident} {verdict.verdict}: {verdict.measured}")
    for family, ranking in study.rankings.items():
        order = ", ".join(f"{r.controller} ({r.kept}/{r.units})" for r in ranking)
        print(f"{family}: {order}")
    for path in write_study(study, Path(args.out)):
        print(f"wrote {path}")
    return 0


def add_parser(sub, parents=()) -> None:
    """Register ``heli3dof study`` on the subparsers ``sub``."""
    from ..studies.montecarlo import MC_SEED
    from ..studies.study import DRAWS, SLOW_DRAWS

    p = sub.add_parser(
        "study", parents=list(parents),
        help="the paper's future work: every controller on the paper's experiments, the lab "
             "plants and a Monte Carlo, ranked with bootstrap intervals",
    )  # fmt: skip
    p.add_argument("--out", metavar="DIR", default="study", help="output folder (study/)")
    p.add_argument("--controllers", metavar="A,B,...",
                   help=f"controllers (default: {','.join(STUDY_CONTROLLERS)})")  # fmt: skip
    p.add_argument("--draws", type=int, default=DRAWS,
                   help=f"Monte Carlo draws of the compiled controllers ({DRAWS})")  # fmt: skip
    p.add_argument("--slow-draws", type=int, default=SLOW_DRAWS,
                   help=f"Monte Carlo draws of the plain-Python ones ({SLOW_DRAWS})")  # fmt: skip
    p.add_argument("--seed", type=int, default=MC_SEED, help=f"Monte Carlo seed ({MC_SEED})")
    p.add_argument("--tuned", metavar="DIR",
                   help="tuned configurations: DIR/*/best.toml (heli3dof tune's) and "
                        "DIR/<controller>.toml (default: registry defaults)")  # fmt: skip
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=_study)
