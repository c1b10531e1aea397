"""The Optuna study: storage, a seeded sampler per trial, workers, resume and the held-out check.

A study lives in an Optuna RDB storage: SQLite ``DIR/study.db`` under ``out`` by default,
or any SQLAlchemy URL (PostgreSQL for several machines; optuna-dashboard reads either).
Its user attributes record what it tunes (controller, draws, space, objective, penalty);
opening it with other settings is a ``ConfigError``, and rerunning the same command resumes
it: trials already complete are kept, and a trial left RUNNING by a process that died (same
host, its process gone: e.g. SIGKILL mid-trial) is evaluated again *as the same trial* with
its stored parameters, so every trial ends complete exactly once.

The sampler (CMA-ES or TPE) is rebuilt for each trial with a seed drawn from (seed, trial
number): a trial's parameters depend only on the seed, its number and the trials complete
before it, so with one worker an interrupted and resumed study proposes what an
uninterrupted one does. ``workers`` > 1 runs that many processes on the storage (each
with the cores shared out among them); they share the trial budget exactly (a trial asked past it is
marked failed, "over budget", and never evaluated).

Unless ``start = "center"``, trial 0 is the base configuration (enqueued), so the best is
never worse than the base on the tuning draws.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import pickle
import socket
import sys
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, cast

import numpy as np

from ..errors import ConfigError
from ..sweep.store import process_alive
from .objective import Draws, aggregate
from .space import Space

if TYPE_CHECKING:
    from ..controllers.base import Controller
    from ..sweep.spec import SweepSpec

#: Seconds after which a RUNNING trial with no recorded worker counts as abandoned.
UNCLAIMED_AFTER = 60.0


def optuna_module():
    try:
        import optuna
    except ImportError:
        raise ConfigError(
            "heli3dof tune needs Optuna: pip install 'heli3dof[tune]' (optuna, cmaes)"
        ) from None
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna


# ---------------------------------------------------------------- the sampler


def trial_seed(seed: int, number: int) -> int:
    """The sampler seed of trial ``number`` of a study seeded ``seed``."""
    return int(np.random.SeedSequence([seed, number]).generate_state(1)[0])


def make_sampler(name: str, seed: int):
    """An Optuna sampler: "cmaes" (its mean starts at the space's center: the base
    configuration for a derived space, whose log ranges are centred on it) or "tpe"
    (multivariate, 10 random startup trials)."""
    optuna = optuna_module()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        if name == "tpe":
            return optuna.samplers.TPESampler(seed=seed, multivariate=True, n_startup_trials=10)
        try:
            import cmaes  # noqa: F401
        except ImportError:
            raise ConfigError(
                "the cmaes sampler needs the cmaes package: pip install 'heli3dof[tune]' "
                "(or --sampler tpe)"
            ) from None
        return optuna.samplers.CmaEsSampler(seed=seed, warn_independent_sampling=False)


def per_trial_sampler(name: str, seed: int):
    """A sampler that delegates to ``make_sampler(name, trial_seed(seed, n))`` for
    trial n (module docstring), and records each trial's worker (host:pid) when the trial is
    created."""
    optuna_module()  # Optuna installed (else a ConfigError naming the extra)
    from optuna.samplers import BaseSampler

    class PerTrialSampler(BaseSampler):
        def __init__(self):
            self._number: int | None = None
            self._inner: BaseSampler | None = None

        def _for(self, trial):
            if trial.number != self._number:
                self._number = trial.number
                self._inner = make_sampler(name, trial_seed(seed, trial.number))
            return self._inner

        def infer_relative_search_space(self, study, trial):
            return self._for(trial).infer_relative_search_space(study, trial)

        def sample_relative(self, study, trial, search_space):
            return self._for(trial).sample_relative(study, trial, search_space)

        def sample_independent(self, study, trial, param_name, param_distribution):
            return self._for(trial).sample_independent(study, trial, param_name, param_distribution)

        def before_trial(self, study, trial):
            # the trial's owner, recorded as soon as it exists (before its parameters)
            study._storage.set_trial_user_attr(trial._trial_id, "worker", _worker_id())
            self._for(trial).before_trial(study, trial)

        def after_trial(self, study, trial, state, values):
            self._for(trial).after_trial(study, trial, state, values)

    return PerTrialSampler()


# ---------------------------------------------------------------- configuration


@dataclass
class Setup:
    """Everything a worker needs (picklable): the tuning spec, controller, space and study."""

    name: str
    base: Controller
    space: Space
    spec: SweepSpec
    objective: str
    sigma_c_weight: float
    trials: int
    sampler: str
    seed: int
    start: str
    storage: str | None
    study: str
    penalty: float | None = None
    #: numba threads per worker process (None: numba's default, all cores).
    threads: int | None = None

    def identity(self) -> dict:
        """The study attributes a resumed study must match."""
        return {
            "controller": self.name,
            "draws": self.spec.digest(),
            "space": self.space.describe(),
            "objective": self.objective,
            "sigma_c_weight": self.sigma_c_weight,
            "start": self.start,
        }


def _sqlite_pragmas(dbapi_connection, _record) -> None:
    """WAL journal, fsync at checkpoints: a commit survives the process being killed (not a
    power cut) and costs no fsync, which dominates an SQLite study's time otherwise."""
    cursor = dbapi_connection.cursor()
    cursor.execute("PRAGMA journal_mode=WAL")
    cursor.execute("PRAGMA synchronous=NORMAL")
    cursor.close()


def storage_for(url: str | None):
    optuna = optuna_module()
    if url is None:
        return optuna.storages.InMemoryStorage()
    kwargs = {}
    if url.startswith("sqlite"):
        kwargs = {"connect_args": {"timeout": 60}}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            storage = optuna.storages.RDBStorage(url, engine_kwargs=kwargs)
    except Exception as exc:  # sqlalchemy's errors: a bad URL, an unwritable file
        detail = str(exc).splitlines()[0][:200]
        raise ConfigError(f"cannot open the study storage {url!r}: {detail}") from None
    if url.startswith("sqlite"):
        import sqlalchemy

        sqlalchemy.event.listen(storage.engine, "connect", _sqlite_pragmas)
        storage.engine.dispose()  # connections made from now on get the pragmas
    return storage


def open_study(setup: Setup, storage, sampler=None, create: bool = False):
    """The study of ``setup`` in ``storage`` (created with ``create``), its settings checked."""
    optuna = optuna_module()
    if create:
        try:
            study = optuna.create_study(
                storage=storage,
                study_name=setup.study,
                direction="minimize",
                sampler=sampler,
                load_if_exists=True,
            )
        except Exception as exc:
            detail = str(exc).splitlines()[0][:200]
            raise ConfigError(
                f"cannot create study {setup.study!r} in {setup.storage!r}: {detail}"
            ) from None
    else:
        study = optuna.load_study(study_name=setup.study, storage=storage, sampler=sampler)
    attrs = study.user_attrs
    if create and "controller" not in attrs:
        if study.trials:
            raise ConfigError(
                f"study {setup.study!r} in {setup.storage!r} was not made by "
                f"heli3dof tune; give another --study"
            )
        for key, value in setup.identity().items():
            study.set_user_attr(key, value)
        return study
    mine = setup.identity()
    for key, value in mine.items():
        if attrs.get(key) != value:
            was = attrs.get(key)
            shown = "other draws (sweep file, runs or seed)" if key == "draws" else repr(was)
            now = "these" if key == "draws" else repr(value)
            raise ConfigError(
                f"study {setup.study!r} in {setup.storage!r} tunes {key} {shown}, not {now}; "
                f"give another --study (or --out), or the same settings to resume it"
            )
    return study


# ---------------------------------------------------------------- trials


def _worker_id() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def _abandoned(trial) -> bool:
    """Whether a RUNNING trial's process is gone (module docstring)."""
    worker = trial.user_attrs.get("worker")
    if worker is None:
        start = trial.datetime_start
        return start is not None and time.time() - start.timestamp() > UNCLAIMED_AFTER
    host, _, pid = worker.rpartition(":")
    return host == socket.gethostname() and pid.isdigit() and not process_alive(int(pid))


def _counted(study) -> list:
    from optuna.trial import TrialState

    states = (TrialState.COMPLETE, TrialState.RUNNING)  # an enqueued (WAITING) one is asked next
    return study.get_trials(deepcopy=False, states=states)


def evaluate_params(setup: Setup, draws: Draws, params: dict):
    """(value, Evaluation) of the configuration with ``params``."""
    penalty = cast(float, setup.penalty)  # tune_gains sets it before the first trial
    try:
        controller = setup.space.build(setup.base, params)
    except ConfigError as exc:
        n = draws.runs
        from .objective import Evaluation

        nan = np.full(n, math.nan)
        ev = Evaluation(np.zeros(n, bool), nan, nan.copy(), np.full(n, penalty), str(exc))
    else:
        ev = draws.evaluate(controller, sigma_c_weight=setup.sigma_c_weight, penalty=penalty)
    return aggregate(ev.costs, setup.objective), ev


def _finish(
    study, trial_id: int, number: int, setup: Setup, draws: Draws, params: dict, t0: float
) -> float:
    """Evaluate trial ``number`` and tell its value (returned); its results go into one user
    attribute, ``result``, so a trial costs Optuna few writes."""
    value, ev = evaluate_params(setup, draws, params)
    result = {"kept": ev.kept, "sigma_e_median": ev.quantile(0.5),
              "seconds": time.perf_counter() - t0}  # fmt: skip
    if ev.error:
        result["error"] = ev.error[:500]
    result = {k: (None if v != v else v) for k, v in result.items()}
    study._storage.set_trial_user_attr(trial_id, "result", result)
    study.tell(number, value)
    return value


def reclaim(study, setup: Setup, draws: Draws, progress=None) -> int:
    """Evaluate every abandoned RUNNING trial again with its stored parameters (or fail it
    if its parameters were never stored); returns how many were completed."""
    from optuna.trial import TrialState

    done = 0
    for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        if not _abandoned(t):
            continue
        tid = t._trial_id
        study._storage.set_trial_user_attr(tid, "worker", _worker_id())
        if set(t.params) != set(setup.space.names):
            study._storage.set_trial_user_attr(tid, "reason", "abandoned before its parameters")
            study.tell(t.number, state=TrialState.FAIL)
            continue
        study._storage.set_trial_user_attr(tid, "resumed", True)
        value = _finish(study, tid, t.number, setup, draws, dict(t.params), time.perf_counter())
        done += 1
        if progress:
            progress.told(t.number, value)
    return done


def run_trials(study, setup: Setup, draws: Draws, progress=None) -> None:
    """Ask, evaluate and tell trials until the study holds ``setup.trials`` (module
    docstring). One read of the trial list per trial: after the ask, the trial's rank among
    the counted trials says whether it is within the budget (several workers may ask at
    once: a trial past the budget is failed, "over budget", unevaluated)."""
    from optuna.trial import TrialState

    distributions = setup.space.distributions()
    if len(_counted(study)) >= setup.trials:
        return
    while True:
        trial = study.ask(distributions)  # the sampler records the worker (before_trial)
        counted = _counted(study)
        rank = sum(t.number < trial.number for t in counted)
        if rank >= setup.trials:
            study._storage.set_trial_user_attr(trial._trial_id, "reason", "over budget")
            study.tell(trial, state=TrialState.FAIL)
            return
        value = _finish(study, trial._trial_id, trial.number, setup, draws, dict(trial.params),
                        time.perf_counter())  # fmt: skip
        if progress:
            progress.told(trial.number, value)
        if len(counted) >= setup.trials:
            return


def _worker_main(blob: bytes, search: tuple) -> None:
    """A worker process: the same loop on the shared storage, single-threaded batches."""
    sys.path.extend(str(Path(f).resolve()) for f in (".", *search))
    setup = pickle.loads(blob)
    if setup.threads:
        import numba

        numba.set_num_threads(setup.threads)  # the cached parallel kernels, fewer threads
    storage = storage_for(setup.storage)
    sampler = per_trial_sampler(setup.sampler, setup.seed)
    study = open_study(setup, storage, sampler)
    run_trials(study, setup, Draws(setup.spec))


class Bar:
    """One ``\\r`` line on a stream: trials complete of the budget, the best so far, the
    time per trial. ``told`` after each trial of this process; ``poll`` reads the study."""

    def __init__(self, label: str, total: int, stream, study=None):
        self.label, self.total, self.stream = label, total, stream
        self.t0, self.new, self.done = time.perf_counter(), 0, 0
        self.best: tuple[int, float] | None = None
        if study is not None:
            self.poll(study, draw=False)
            self.new = 0

    def told(self, number: int, value: float) -> None:
        self.done, self.new = self.done + 1, self.new + 1
        if self.best is None or value < self.best[1]:
            self.best = (number, value)
        self.draw()

    def poll(self, study, draw: bool = True) -> None:
        from optuna.trial import TrialState

        done = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
        self.new += len(done) - self.done
        self.done = len(done)
        if done:
            t = min(done, key=lambda t: (t.value, t.number))
            self.best = (t.number, t.value)
        if draw:
            self.draw()

    def draw(self) -> None:
        if self.stream is None:
            return
        width = 24
        fill = int(width * min(self.done, self.total) / max(1, self.total))
        rate = (time.perf_counter() - self.t0) / max(1, self.new)
        best = f"best {self.best[1]:.4g} (trial {self.best[0]})" if self.best else "best -"
        self.stream.write(f"\rtune {self.label} [{'#' * fill}{'.' * (width - fill)}] "
                          f"{self.done}/{self.total}  {best}  {rate:.2f} s/trial   ")  # fmt: skip
        self.stream.flush()

    def close(self) -> None:
        if self.stream is not None:
            self.draw()
            self.stream.write("\n")
            self.stream.flush()


def run_workers(setup: Setup, study, bar, workers: int, search: tuple) -> None:
    import multiprocessing

    ctx = multiprocessing.get_context("spawn")
    threads = max(1, (os.cpu_count() or 1) // workers)
    blob = pickle.dumps(dataclasses.replace(setup, threads=threads))
    procs = [ctx.Process(target=_worker_main, args=(blob, search)) for _ in range(workers)]
    for p in procs:
        p.start()
    try:
        while any(p.is_alive() for p in procs):
            bar.poll(study)
            time.sleep(0.5)
    finally:
        for p in procs:
            with contextlib.suppress(Exception):
                p.join(timeout=0 if p.is_alive() else None)
    failed = [p.exitcode for p in procs if p.exitcode]
    if failed:
        raise ConfigError(f"{len(failed)} tuning worker(s) failed (exit codes {failed})")
