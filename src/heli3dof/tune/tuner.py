"""``tune_gains``: a study from a controller and a sweep file, its winner and the held-out check.

The pieces: ``space`` (what is tuned), ``objective`` (the draws and the cost), ``study`` (the
Optuna study, its trials and workers), ``result`` (the files). The held-out check runs the
base and the tuned configurations on ``holdout_runs`` draws per grid point of the same sweep
with master seed + 1 (or ``holdout_seed``): draws the study never saw.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from ..compiling import keep_interrupts
from ..errors import ConfigError
from ..validate import choice, integer, number
from .objective import Draws, aggregate, tuning_spec
from .options import OBJECTIVES, SAMPLERS, STARTS
from .space import Space, read_space, space_for

if TYPE_CHECKING:
    import pandas as pd

    from ..controllers.base import Controller
from .study import (
    Bar,
    Setup,
    evaluate_params,
    open_study,
    optuna_module,
    per_trial_sampler,
    reclaim,
    run_trials,
    run_workers,
    storage_for,
)

HOLDOUT_SEED_OFFSET = 1


@dataclass
class TuneResult:
    """What ``tune_gains`` found. ``best``: the winning configuration (a controller object);
    ``best_params`` its tuned numbers by path; ``best_value`` and ``default_value``: the
    objective on the tuning draws; ``holdout``: {"default", "tuned"} → kept fraction and σ_e
    quantiles on the held-out draws (None without held-out runs); ``trials``: one row per
    trial (a pandas DataFrame); ``files``: what was written under ``out``."""

    controller: str
    best: Controller
    best_params: dict
    best_value: float
    best_trial: int
    default: Controller
    default_value: float
    holdout: dict | None
    trials: pd.DataFrame
    study: str
    storage: str | None
    space: Space
    objective: str
    penalty: float
    runs: int
    holdout_runs: int
    holdout_seed: int
    seconds: float = 0.0
    files: list = field(default_factory=list)

    def summary(self) -> dict:
        """JSON-ready summary (the CLI's ``--json`` line)."""
        return {
            "controller": self.controller,
            "study": self.study,
            "storage": self.storage,
            "objective": self.objective,
            "penalty": self.penalty,
            "runs": self.runs,
            "trials": int(len(self.trials)),
            "best_trial": self.best_trial,
            "best_value": self.best_value,
            "default_value": self.default_value,
            "best_params": self.best_params,
            "holdout": self.holdout,
            "files": [str(f) for f in self.files],
        }


def _spec(over):
    from ..sweep.spec import SweepSpec, load

    if isinstance(over, SweepSpec):
        return over
    if not isinstance(over, str | os.PathLike):
        raise ConfigError(f"over must be a sweep file or a SweepSpec, got {over!r}")
    return load(over)


def _controller(controller, spec):
    """(name, base configuration): a registry name / ``module:Class`` started from the
    sweep's base controller when it is the same, or a configuration object."""
    from ..controllers import make_controller

    if isinstance(controller, str):
        return controller, make_controller(
            controller, base=spec.base.controller, search=spec.search
        )
    if not hasattr(controller, "step") or not hasattr(controller, "name"):
        raise ConfigError(f"controller must be a name or a controller object, got {controller!r}")
    return controller.name, controller


def default_study_name(name: str, spec, objective: str) -> str:
    from ..io import file_stem

    return file_stem(name, spec.name, objective)


def tune_gains(
    controller,
    over,
    *,
    space=None,
    objective: str = "mean",
    trials: int = 200,
    runs: int = 200,
    holdout_runs: int = 200,
    holdout_seed: int | None = None,
    sampler: str = "cmaes",
    seed: int = 0,
    storage: str | None = None,
    study: str | None = None,
    workers: int = 1,
    sigma_c_weight: float = 0.0,
    lost_penalty: float | None = None,
    start: str = "default",
    out=None,
    progress=None,
    command: str | None = None,
) -> TuneResult:
    """Tune ``controller`` over the draws of the sweep file ``over`` (module docstrings of
    ``heli3dof.tune``, ``.space``, ``.objective`` and this one).

    controller: a registry name, ``module:Class`` or a configuration object (its class's
    space); space: None (derived), a {path: bounds} dict or a space file; objective: one of
    "mean", "cvar90", "worst" of the per-run costs; trials: the study's size (a resumed
    study runs up to it); runs / holdout_runs: draws per grid point for tuning / the
    held-out check (0: none), the latter with master seed ``holdout_seed`` (default: the
    sweep's + 1); sampler "cmaes" | "tpe" seeded by ``seed``; storage: a SQLAlchemy URL
    (default ``sqlite:///out/study.db``, in memory without ``out``); study: its name
    (default controller-sweep-objective); workers: processes on the storage; lost_penalty:
    the cost of a lost run (default: objective.PENALTY_FACTOR × the base's worst kept run);
    start: "default" (trial 0 is the base configuration, CMA-ES starts there) or "center";
    out: folder for study.db, best.toml, trials.parquet, convergence.png and tune.md (None:
    nothing written); progress: a stream for the progress bar (e.g. sys.stderr).
    """
    optuna = optuna_module()
    t_start = time.perf_counter()
    choice(objective, "objective", OBJECTIVES)
    choice(sampler, "sampler", SAMPLERS)
    choice(start, "start", STARTS)
    trials = integer(trials, "trials", minimum=1)
    runs = integer(runs, "runs", minimum=1)
    holdout_runs = integer(holdout_runs, "holdout_runs", minimum=0)
    workers = integer(workers, "workers", minimum=1)
    seed = integer(seed, "seed", minimum=0)
    sigma_c_weight = number(sigma_c_weight, "sigma_c_weight", nonneg=True)
    if lost_penalty is not None:
        lost_penalty = number(lost_penalty, "lost_penalty", positive=True)
    spec = _spec(over)
    name, base = _controller(controller, spec)
    if isinstance(space, str | os.PathLike):
        space = read_space(space)
    if not isinstance(space, Space):
        space = space_for(base, space)
    tspec = tuning_spec(spec, name, runs)
    if out is not None:
        out = Path(out)
        if storage is None:
            out.mkdir(parents=True, exist_ok=True)
            storage = f"sqlite:///{(out / 'study.db').resolve()}"
    if storage is None and workers > 1:
        raise ConfigError("workers > 1 need a storage (an out folder or a storage URL)")
    setup = Setup(
        name=name,
        base=base,
        space=space,
        spec=tspec,
        objective=objective,
        sigma_c_weight=sigma_c_weight,
        trials=trials,
        sampler=sampler,
        seed=seed,
        start=start,
        storage=storage,
        study=study or default_study_name(name, spec, objective),
    )
    store = storage_for(storage)
    sampler_obj = per_trial_sampler(sampler, seed)
    st = open_study(setup, store, sampler_obj, create=True)
    draws = Draws(tspec)
    default_controller = space.build(base, space.defaults())
    stored = st.user_attrs.get("penalty")
    if stored is None:
        penalty = lost_penalty or draws.default_penalty(default_controller, sigma_c_weight)
        st.set_user_attr("penalty", penalty)
        if start == "default":
            st.enqueue_trial(space.defaults(), user_attrs={"default": True})
    else:
        penalty = stored
        if lost_penalty is not None and lost_penalty != stored:
            raise ConfigError(
                f"study {setup.study!r} has lost_penalty {stored!r}, not "
                f"{lost_penalty!r}; give another --study"
            )
    setup.penalty = penalty
    bar = Bar(name, trials, progress, st)
    reclaim(st, setup, draws, bar)
    with keep_interrupts():  # SQLAlchemy's finalisers swallow a Ctrl-C between trials
        if workers == 1:
            run_trials(st, setup, draws, bar)
        else:
            run_workers(setup, st, bar, workers, spec.search)
    bar.close()
    result = _result(setup, st, draws, default_controller, holdout_runs, holdout_seed, spec)
    result.seconds = time.perf_counter() - t_start
    del optuna
    if out is not None:
        from .result import write_outputs

        result.files = write_outputs(result, out, spec, command=command)
    return result


def _trials_frame(study, space: Space):
    import pandas as pd

    rows = []
    for t in study.get_trials(deepcopy=False):
        row = {"number": t.number, "state": t.state.name, "value": t.value}
        row |= {p: t.params.get(p) for p in space.names}
        result = t.user_attrs.get("result", {})
        for key in ("kept", "sigma_e_median", "seconds", "error"):
            row[key] = result.get(key)
        row["worker"] = t.user_attrs.get("worker")
        row["default"] = bool(t.user_attrs.get("default", False))
        row["resumed"] = bool(t.user_attrs.get("resumed", False))
        rows.append(row)
    return pd.DataFrame(rows)


def _result(setup, study, draws, default_controller, holdout_runs, holdout_seed, spec):
    from optuna.trial import TrialState

    complete = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
    if not complete:
        raise ConfigError(f"study {setup.study!r} has no complete trial")
    best = min(complete, key=lambda t: (t.value, t.number))
    best_controller = setup.space.build(setup.base, dict(best.params))
    default_value, _ = evaluate_params(setup, draws, setup.space.defaults())
    hseed = spec.seed + HOLDOUT_SEED_OFFSET if holdout_seed is None else holdout_seed
    holdout = None
    if holdout_runs:
        hdraws = Draws(tuning_spec(spec, setup.name, holdout_runs, seed=hseed))
        holdout = {}
        for key, ctrl in (("default", default_controller), ("tuned", best_controller)):
            ev = hdraws.evaluate(ctrl, sigma_c_weight=setup.sigma_c_weight, penalty=setup.penalty)
            holdout[key] = ev.summary() | {"objective": aggregate(ev.costs, setup.objective)}
    return TuneResult(
        controller=setup.name,
        best=best_controller,
        best_params=dict(best.params),
        best_value=float(best.value),
        best_trial=best.number,
        default=default_controller,
        default_value=default_value,
        holdout=holdout,
        trials=_trials_frame(study, setup.space),
        study=setup.study,
        storage=setup.storage,
        space=setup.space,
        objective=setup.objective,
        penalty=setup.penalty,
        runs=draws.runs,
        holdout_runs=holdout_runs,
        holdout_seed=hseed,
    )
