"""Tuning speed: one trial of R draws on lanes, and Optuna's share of a study's time.

Run from the repository root (needs the ``tune`` extra)::

    python benchmarks/bench_tune.py [--runs 200] [--trials 30] [--repeat 3] [--json]

1. One trial: a candidate on ``--runs`` draws of examples/sweep-lab.toml and of
   examples/sweep-montecarlo.toml (20 s runs, 2001 samples), for pid, lqr and
   adaptive-robust, through ``tune.objective.Draws.evaluate`` (the draws prepared once,
   then one lane batch per trial). Peer: ``heli3dof sweep``'s ``run_chunk`` of the same
   runs (draws and scenarios built again, as a tuner without common random numbers would).
   Best of ``--repeat``, after a warm-up; wall and CPU time (this process's threads).
2. Optuna's overhead: a CMA-ES study of ``--trials`` trials of pid over the Monte Carlo
   sweep on SQLite (a fresh file; ``--storage memory``: Optuna's in-memory storage, which
   heli3dof tune does not offer, to show what the storage costs; the first 2 trials, which
   import the sampler, untimed),
   wall time of the loop against the sum of the trials' objective evaluations; the rest
   (ask, tell, the sampler, SQLite, the trial records) is Optuna's.

CPU time is printed beside wall time: on this shared machine (load ~10 on 2 cores) wall
time is several times the CPU time. Printed with PASS/MISS against the issue's targets:
one trial of 200 draws ≤ 0.5 s on 2 cores; Optuna ≤ 10 % of the study's time.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SWEEPS = {"lab": ROOT / "examples" / "sweep-lab.toml",
          "montecarlo": ROOT / "examples" / "sweep-montecarlo.toml"}  # fmt: skip
CONTROLLERS = ("pid", "lqr", "adaptive-robust")


def log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def timed(fn, repeat: int) -> tuple[float, float]:
    """(best wall, its CPU) seconds of ``fn()`` over ``repeat`` calls."""
    best = (float("inf"), 0.0)
    for _ in range(repeat):
        w, c = time.perf_counter(), time.process_time()
        fn()
        best = min(best, (time.perf_counter() - w, time.process_time() - c))
    return best


def one_trial(runs: int, repeat: int) -> list[dict]:
    from heli3dof.sweep.chunk import run_chunk
    from heli3dof.sweep.spec import load
    from heli3dof.tune.objective import Draws, tuning_spec

    rows = []
    for sweep, path in SWEEPS.items():
        spec = load(path)
        for name in CONTROLLERS:
            tspec = tuning_spec(spec, name, runs)
            draws = Draws(tspec)
            ctrl = tspec.controller(name)
            trial = functools.partial(draws.evaluate, ctrl, sigma_c_weight=0.0, penalty=1.0)
            peer = functools.partial(run_chunk, tspec, 0, tspec.total_runs)
            trial(), peer()  # warm-up: compile or cache load
            (w, c), (pw, pc) = timed(trial, repeat), timed(peer, repeat)
            rows.append({"sweep": sweep, "controller": name, "runs": draws.runs,
                         "trial_s": w, "trial_cpu_s": c, "sweep_chunk_s": pw,
                         "sweep_chunk_cpu_s": pc, "ratio": pw / w})  # fmt: skip
            log(f"{sweep:<10} {name:<16} trial {w:.3f} s (cpu {c:.2f})  run_chunk {pw:.3f} s  "
                f"x{pw / w:.2f}")  # fmt: skip
    return rows


def overhead(runs: int, trials: int, storage: str = "sqlite") -> dict:
    from heli3dof.sweep.spec import load
    from heli3dof.tune import study as st
    from heli3dof.tune.objective import Draws, tuning_spec
    from heli3dof.tune.space import space_for

    spec = load(SWEEPS["montecarlo"])
    tspec = tuning_spec(spec, "pid", runs)
    base = tspec.controller("pid")
    with tempfile.TemporaryDirectory() as tmp:
        setup = st.Setup(
            name="pid", base=base, space=space_for(base), spec=tspec, objective="mean",
            sigma_c_weight=0.0, trials=trials, sampler="cmaes", seed=0, start="center",
            storage=f"sqlite:///{Path(tmp) / 'study.db'}" if storage == "sqlite" else None,
            study="bench", penalty=1.0,
        )  # fmt: skip
        sampler = st.per_trial_sampler("cmaes", 0)
        study = st.open_study(setup, st.storage_for(setup.storage), sampler, create=True)
        draws = Draws(tspec)
        spent, spent_cpu = [], []
        evaluate = draws.evaluate

        def measured(*a, **k):
            t, c = time.perf_counter(), time.process_time()
            out = evaluate(*a, **k)
            spent.append(time.perf_counter() - t)
            spent_cpu.append(time.process_time() - c)
            return out

        draws.evaluate = measured
        st.run_trials(study, dataclasses.replace(setup, trials=2), draws)  # warm-up: imports
        spent.clear(), spent_cpu.clear()
        t, c = time.perf_counter(), time.process_time()
        st.run_trials(study, setup, draws)
        wall, cpu = time.perf_counter() - t, time.process_time() - c
    share = 1.0 - sum(spent) / wall
    optuna_cpu = cpu - sum(spent_cpu)
    log(f"{storage} study of {trials} trials x {runs} draws: {wall:.2f} s, "
        f"objective {sum(spent):.2f} s, Optuna {100 * share:.1f} % of the wall time; "
        f"CPU: objective {sum(spent_cpu):.2f} s, "
        f"Optuna {optuna_cpu:.2f} s ({1000 * optuna_cpu / trials:.0f} ms per trial)")  # fmt: skip
    return {"storage": storage, "trials": trials, "runs": runs, "wall_s": wall,
            "objective_s": sum(spent), "optuna_share": share, "objective_cpu_s": sum(spent_cpu),
            "optuna_cpu_s": optuna_cpu}  # fmt: skip


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--trials", type=int, default=30)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument(
        "--storage",
        choices=("sqlite", "memory"),
        default="sqlite",
        help="the study's storage: SQLite as heli3dof tune, or Optuna's in-memory",
    )
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    log(f"cores {os.cpu_count()}, load {os.getloadavg()[0]:.1f}")
    trials = one_trial(args.runs, args.repeat)
    study = overhead(args.runs, args.trials, args.storage)
    worst = max(r["trial_s"] for r in trials)
    verdict = {
        "one_trial_200_draws_le_0.5s": args.runs != 200 or worst <= 0.5,
        "optuna_le_10pct": study["optuna_share"] <= 0.10,
    }
    print(f"one trial of {args.runs} draws: worst {worst:.3f} s "
          f"({'PASS' if worst <= 0.5 else 'MISS'} vs 0.5 s for 200 draws)")  # fmt: skip
    print(f"Optuna's share of a study ({args.storage}): {100 * study['optuna_share']:.1f} % "
          f"({'PASS' if verdict['optuna_le_10pct'] else 'MISS'} vs 10 %)")  # fmt: skip
    if args.json:
        print(json.dumps({"trials": trials, "study": study, "verdict": verdict,
                          "load": os.getloadavg()[0]}))  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
