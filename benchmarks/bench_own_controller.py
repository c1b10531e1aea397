"""Own controllers at compiled speed: the example PD's Python step, its compiled step and the
built-in ``pid`` on the same batch (a script, not a test).

    python benchmarks/bench_own_controller.py [--runs 200] [--python-runs 40] [--repeat 3]
        [--cold] [--json]

Run from the repository root (``examples.my_controller`` is imported from there). Times, in
one process, ``--runs`` runs of the ``nominal`` preset (20 s at 100 Hz, 10 RK4 substeps) with
plant mass factors drawn from U(0.5, 2) by a seeded generator:

1. ``examples.my_controller:PD`` on its plain-Python ``step``, as a sweep runs it: one
   ``simulate(..., python=True)`` per run (``--python-runs`` of them, the rate scaled);
2. the same PD on its ``compiled(dt)`` step: one threaded ``simulate_batch`` of all runs;
3. the built-in ``pid`` in the same ``simulate_batch``.

The compile or cache load (and the compiled step's check against the Python one) is done
before the timing. ``--cold`` also times what a new compiled step costs: a copy of the example
with a fresh comment (so a new kind, compiled anew) is run twice in fresh interpreters, each
timing its first ``heli3dof.run("nominal")`` (the check and the single-run loop) and its first
threaded ``simulate_batch`` (the parallel lane batch); the second loads them from the cache.

Each rate is the best of ``--repeat`` rounds, interleaved so a change of load hits all three;
the script prints runs/s and the ratios, and checks that the compiled PD gives the Python PD's
σ_e (it is the same arithmetic: bit for bit).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


COLD = """
import json, os, sys, time
sys.path.insert(0, sys.argv[1])
import heli3dof
from heli3dof.scenario import PRESETS
from probe_pd import PD
s = PRESETS["nominal"]
t0 = time.perf_counter()
heli3dof.run("nominal", controller=PD())
t1 = time.perf_counter()
heli3dof.simulate_batch([s.plant] * 4, PD(), s.reference, duration=s.duration, x0=s.x0)
t2 = time.perf_counter()
print(json.dumps({"run_s": t1 - t0, "batch_s": t2 - t1, "load": os.getloadavg()[0]}))
"""


def cold() -> list[dict]:
    """First run and first batch [s] of a new compiled step, in two fresh interpreters."""
    text = (ROOT / "examples" / "my_controller.py").read_text()
    with tempfile.TemporaryDirectory() as folder:
        probe = Path(folder) / "probe_pd.py"
        probe.write_text(f"{text}\n# a new step for the cold-compile probe: {time.time_ns()}\n")
        env = {**os.environ, "HELI3DOF_COMPILE_NOTICE": "0"}
        return [
            json.loads(
                subprocess.run(
                    [sys.executable, "-c", COLD, folder],
                    env=env,
                    text=True,
                    capture_output=True,
                    check=True,
                ).stdout
            )  # fmt: skip
            for _ in range(2)
        ]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=200, help="runs of the batch")
    ap.add_argument("--python-runs", type=int, default=40, help="runs timed on the Python step")
    ap.add_argument("--repeat", type=int, default=3, help="interleaved rounds; best is kept")
    ap.add_argument("--cold", action="store_true", help="also time a new step's compiles")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    sys.path.insert(0, str(ROOT))
    import numba

    from examples.my_controller import PD
    from heli3dof.analysis.rows import batch_columns, result_row
    from heli3dof.controllers import make_controller
    from heli3dof.model.params import HeliParams
    from heli3dof.scenario import PRESETS
    from heli3dof.sim.engine import simulate, simulate_batch

    s = PRESETS["nominal"]
    rng = np.random.default_rng(np.random.SeedSequence(26))
    factors = np.exp(rng.uniform(np.log(0.5), np.log(2.0), args.runs))
    plants = [HeliParams().with_mass_factor(f) for f in factors]
    common = dict(duration=s.duration, fs=s.fs, substeps=s.substeps, x0=s.x0,
                  disturbances=s.disturbances, limits=s.limits)  # fmt: skip
    pd, pid = PD(), make_controller("pid")

    def batch(controller):
        return simulate_batch(plants, controller, s.reference, **common, parallel=True)

    def python(count):
        return [simulate(p, pd, s.reference, **common, python=True) for p in plants[:count]]

    load_before = os.getloadavg()[0]
    warm = time.perf_counter()
    compiled_batch, _, _ = batch(pd), batch(pid), python(1)
    warm = time.perf_counter() - warm
    best = {"python": np.inf, "compiled": np.inf, "pid": np.inf}
    count = min(args.python_runs, args.runs)
    for _ in range(args.repeat):
        for name, job in (("python", lambda: python(count)), ("compiled", lambda: batch(pd)),
                          ("pid", lambda: batch(pid))):  # fmt: skip
            t0 = time.perf_counter()
            out = job()
            best[name] = min(best[name], time.perf_counter() - t0)
            if name == "python":
                python_runs = out
    rates = {"python": count / best["python"], "compiled": args.runs / best["compiled"],
             "pid": args.runs / best["pid"]}  # fmt: skip
    sigma_python = np.array([result_row(r)["sigma_e"] for r in python_runs])
    sigma_compiled = batch_columns(compiled_batch)["sigma_e"][:count]
    out = {
        "runs": args.runs, "python_runs": count, "threads": numba.get_num_threads(),
        "warmup_s": warm, "best_s": best, "runs_per_s": rates,
        "compiled_over_python": rates["compiled"] / rates["python"],
        "compiled_over_pid": rates["compiled"] / rates["pid"],
        "sigma_e_identical": bool(np.array_equal(sigma_python, sigma_compiled)),
        "max_sigma_e_difference": float(np.max(np.abs(sigma_python - sigma_compiled))),
        "load_before": load_before, "load_after": os.getloadavg()[0],
        "cold": cold() if args.cold else None,
    }  # fmt: skip
    if args.json:
        print(json.dumps(out, indent=1))
        return 0
    load = f"load {load_before:.2f} -> {out['load_after']:.2f}"
    print(f"nominal, 20 s runs, {args.runs} plants (mass factor U(0.5, 2)); "
          f"{out['threads']} numba threads; {load}")  # fmt: skip
    print(f"  warm-up (compile or cache load, check): {warm:.1f} s")
    labels = {"python": f"own PD, Python step ({count} x simulate(python=True))",
              "compiled": "own PD, compiled step (simulate_batch, threaded)",
              "pid": "built-in pid (simulate_batch, threaded)"}  # fmt: skip
    for name, label in labels.items():
        print(f"  {label:58s} {rates[name]:9.1f} runs/s")
    print(
        f"  compiled PD / Python PD: {out['compiled_over_python']:.1f}x; "
        f"compiled PD / built-in pid: {out['compiled_over_pid']:.2f}x"
    )
    same = "bit for bit" if out["sigma_e_identical"] else "NOT identical"
    print(
        f"  σ_e of the compiled PD vs the Python PD on {count} runs: {same} "
        f"(max |Δ| {out['max_sigma_e_difference']:.3g})"
    )
    for label, probe in zip(("new step", "next process"), out["cold"] or (), strict=False):
        print(f"  {label}: first run {probe['run_s']:.1f} s, first threaded batch "
              f"{probe['batch_s']:.1f} s (load {probe['load']:.2f})")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
