"""``heli3dof tune CONTROLLER --over SWEEP.toml``: the command line of ``tune_gains``."""

from __future__ import annotations

import json
import sys
from pathlib import Path


def add_parser(sub, parents) -> None:
    """Register ``tune`` on the subparsers ``sub``."""
    from .options import OBJECTIVES, SAMPLERS, STARTS

    p = sub.add_parser(
        "tune",
        parents=parents,
        help="tune a controller's gains over a sweep file's draws (Optuna; extra 'tune')",
    )
    p.add_argument("controller", metavar="CONTROLLER", help="a registry name or module:Class")
    p.add_argument(
        "--over",
        required=True,
        metavar="SWEEP.toml",
        help="the sweep file whose [vary] draws the candidates run on",
    )
    p.add_argument("--space", metavar="SPACE.toml", help="a [space] table of bounds")
    p.add_argument(
        "--objective",
        choices=OBJECTIVES,
        default="mean",
        help="aggregate of the per-run costs (mean)",
    )
    p.add_argument(
        "--sigma-c-weight",
        type=float,
        default=0.0,
        metavar="W",
        help="cost of a run = sigma_e + W sigma_c (0)",
    )
    p.add_argument(
        "--lost-penalty",
        type=float,
        metavar="COST",
        help="cost of a lost run (default: 2 x the base's worst kept run)",
    )
    p.add_argument("--trials", type=int, default=200, metavar="N", help="study size (200)")
    p.add_argument("--runs", type=int, default=200, metavar="R", help="tuning draws (200)")
    p.add_argument(
        "--holdout-runs",
        type=int,
        default=200,
        metavar="H",
        help="held-out draws, master seed + 1 (200; 0: no check)",
    )
    p.add_argument("--sampler", choices=SAMPLERS, default="cmaes", help="cmaes (default) or tpe")
    p.add_argument("--seed", type=int, default=0, help="sampler seed (0)")
    p.add_argument(
        "--start",
        choices=STARTS,
        default="default",
        help="trial 0 = the base configuration (default) or the space's center",
    )
    p.add_argument("--storage", metavar="URL", help="SQLAlchemy URL (sqlite:///DIR/study.db)")
    p.add_argument("--study", metavar="NAME", help="study name (controller-sweep-objective)")
    p.add_argument("--workers", type=int, default=1, metavar="W", help="parallel processes (1)")
    p.add_argument("--out", metavar="DIR", help="output folder (tunes/<controller>-<sweep>/)")
    p.add_argument("--json", action="store_true", help="last stdout line: one JSON object")
    p.add_argument("--quiet", action="store_true", help="no progress bar on stderr")
    p.set_defaults(func=handle)


def _sweep(path, overrides):
    """The sweep file ``path`` with ``--set`` overrides applied to its base scenario."""
    import dataclasses

    from ..scenario.paths import override
    from ..sweep.spec import load

    spec = load(path)
    return dataclasses.replace(spec, base=override(spec.base, overrides)) if overrides else spec


def handle(args) -> int:
    from ..io import file_stem, jsonable
    from .result import holdout_lines
    from .tuner import tune_gains

    spec = _sweep(args.over, args.set or ())
    out = Path(args.out or Path("tunes") / file_stem(args.controller, spec.name))
    argv = sys.argv[1:] if getattr(args, "argv", None) is None else args.argv
    try:
        result = tune_gains(
            args.controller, spec, space=args.space, objective=args.objective,
            trials=args.trials, runs=args.runs, holdout_runs=args.holdout_runs,
            sampler=args.sampler, seed=args.seed, storage=args.storage, study=args.study,
            workers=args.workers, sigma_c_weight=args.sigma_c_weight,
            lost_penalty=args.lost_penalty, start=args.start, out=out,
            progress=None if args.quiet else sys.stderr,
            command=" ".join(["heli3dof", *argv]),
        )  # fmt: skip
    except KeyboardInterrupt:
        print("\nheli3dof: interrupted; rerun the same command to resume the study",
              file=sys.stderr)  # fmt: skip
        return 130
    if args.json:
        print(json.dumps(jsonable(result.summary())))
        return 0
    print(
        f"{result.controller}: best trial {result.best_trial} of {len(result.trials)}, "
        f"objective {result.best_value:.4g} (base {result.default_value:.4g})"
    )
    for path, value in result.best_params.items():
        print(f"  {path} = {value:.6g}")
    for line in holdout_lines(result):
        print(line)
    for f in result.files:
        print(f"wrote {f}")
    return 0
