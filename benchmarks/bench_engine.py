"""Speed benchmark of the heli3dof simulation engine (a script, not a test).

    python benchmarks/bench_engine.py [--runs N] [--batch 10000] [--repeat K] [--json]

Times, in one process:

1. our engine on the ``nominal`` preset (20 s closed loop, fs = 100 Hz, 10 RK4 substeps):
   first call (compile or cache load) apart, then warm best-of-K and median of
   ``PRESETS['nominal'].run()``, of the bare ``engine.simulate`` call and of the compiled
   kernel ``kernels.loop`` alone, and the true compile time (a fresh interpreter with an
   empty ``NUMBA_CACHE_DIR``; ``--no-cold`` skips it);
2. the same closed loop through python-control: the plant of Eq. 1 as a ``control.nlsys``,
   integrated by ``control.input_output_response`` over each 10 ms sample with the input held
   (zero-order hold), the controller computed in Python at each sample through
   ``AdaptiveController``'s protocol (``init(dt)``, ``step(t, y, ref_row, state)``) and the
   references from ``scenario.reference.sample(t)``;
3. the same loop with ``scipy.integrate.solve_ivp`` (RK45) between the samples;
4. batch throughput of ``engine.simulate_batch`` over ``--batch`` nominal plants with mass
   factors drawn from a seeded generator, series dropped: ``method="lanes"`` (the default)
   and ``method="scalar"`` in ``--batch-repeat`` interleaved rounds, with their ratio; the
   same on the ``realistic`` preset's extended plant (``--realistic`` runs, its extensions,
   sensors, limits, x0 and disturbances) for each of ``--realistic-controllers``.

Loops 2 and 3 are checked against our trajectory (max |Δangle| over every sample), so the
times compare the same computation. Targets are printed with PASS/MISS; the single-run target
is judged on the best-of-K time (the median is printed beside it), the batch target is the
single-run target spread over all numba threads (threads / 1.5 ms) unless --batch-target.
The load average is printed before and after: other processes on the machine (2 cores) make
every number noisy, the batch most (it needs both cores). Anything calling OpenBLAS in the
run's Python setup (e.g. a ``scipy.linalg.expm`` in ``controller.kernel``) takes milliseconds
instead of microseconds when the other core is busy; the ``outside the loop`` line shows it.
"""

from __future__ import annotations

import argparse
import gc
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

T_TARGET_MS = 1.5  # warm 20 s nominal run
RATIO_TARGET = 300.0  # python-control time / our time
LANES_TARGET = 4.0  # simulate_batch method="lanes" over method="scalar"
LANES_EXTENDED_TARGET = 3.0  # the same on the extended plant (realistic preset), issue 13
AGREEMENT_TOL = 1e-6  # max |Δangle| [rad] for the reference loops to count as the same run


ENV_KEYS = (
    "NUMBA_NUM_THREADS",
    "NUMBA_CACHE_DIR",
    "NUMBA_DISABLE_JIT",
    "NUMBA_THREADING_LAYER",
    "OPENBLAS_NUM_THREADS",
    "OMP_NUM_THREADS",
    "MKL_NUM_THREADS",
)


def _loadavg() -> list[float] | None:
    try:
        return [round(v, 2) for v in os.getloadavg()]
    except OSError:
        return None


def log(*args):
    print(*args, file=sys.stderr, flush=True)


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def versions() -> dict:
    import control
    import numba
    import scipy

    import heli3dof

    return {
        "python": platform.python_version(),
        "numpy": np.__version__,
        "numba": numba.__version__,
        "scipy": scipy.__version__,
        "control": control.__version__,
        "heli3dof": heli3dof.__version__,
        "heli3dof_path": os.path.dirname(heli3dof.__file__),
        "cpu": cpu_model(),
        "os_cpu_count": os.cpu_count(),
        "numba_num_threads": numba.config.NUMBA_NUM_THREADS,
        "platform": platform.platform(),
    }


def timeit(fn, repeat: int, warmup: int = 3) -> dict:
    """Best and median wall time [s] of ``fn()`` over ``repeat`` calls (GC off while timing)."""
    for _ in range(warmup):
        fn()
    gc.collect()
    enabled = gc.isenabled()
    gc.disable()
    try:
        times = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            fn()
            times.append(time.perf_counter() - t0)
    finally:
        if enabled:
            gc.enable()
    return {"best": min(times), "median": statistics.median(times), "repeat": repeat}


# ---------------------------------------------------------------- 1. our engine


_COLD_SNIPPET = """
import json, time
t0 = time.perf_counter()
from heli3dof.scenario import PRESETS
t1 = time.perf_counter()
PRESETS['nominal'].run()
t2 = time.perf_counter()
PRESETS['nominal'].run()
t3 = time.perf_counter()
from heli3dof.sim import engine
s = PRESETS['nominal']
engine.simulate_batch([s.plant] * 8, s.controller, s.reference, duration=s.duration,
                      fs=s.fs, substeps=s.substeps, parallel=True)
t4 = time.perf_counter()
print(json.dumps({"import": t1 - t0, "first_run": t2 - t1, "second_run": t3 - t2,
                  "first_batch": t4 - t3}))
"""


def cold_compile() -> dict:
    """First nominal run in a fresh interpreter with an empty numba cache (true compile), a
    second run, then the first threaded lane batch of 8 nominal runs (its own compile)."""
    with tempfile.TemporaryDirectory(prefix="heli3dof-numba-cache-") as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        out = subprocess.run(
            [sys.executable, "-c", _COLD_SNIPPET], env=env, capture_output=True, text=True,
            check=True,
        )  # fmt: skip
    return json.loads(out.stdout.strip().splitlines()[-1])


def bench_engine(scenario, repeat: int) -> dict:
    from heli3dof.sim import engine

    t0 = time.perf_counter()
    result = scenario.run()
    first = time.perf_counter() - t0
    if not result.success:
        raise SystemExit(f"nominal run failed: {result.message}")

    def bare():
        return engine.simulate(
            scenario.plant, scenario.controller, scenario.reference,
            duration=scenario.duration, fs=scenario.fs, substeps=scenario.substeps,
            x0=scenario.x0,
        )  # fmt: skip

    # The compiled kernel alone, on inputs prepared exactly as simulate() prepares them.
    from heli3dof.sim import kernels

    n = int(round(scenario.duration * scenario.fs)) + 1
    dt = 1.0 / scenario.fs
    kind, cp, cs = scenario.controller.kernel(dt)
    ref = scenario.reference.sample(np.arange(n) * dt)
    record = kernels.Record(np.zeros((n, 6)), np.zeros((n, 2)),
                            np.zeros((n, len(scenario.controller.signal_names))),
                            np.zeros((n, kernels.AUX_SIZE)))  # fmt: skip
    plant = kernels.PlantArgs(scenario.plant.vector(), scenario.extensions.vector())
    disturbance = kernels.Disturbance(*scenario.disturbances.encode(dt))
    sensing = kernels.Sensing(scenario.sensors.vector(dt), scenario.sensors.noise(n, scenario.seed))
    timing = kernels.Timing(dt, scenario.substeps, scenario.limits.vector(dt))
    x0 = np.asarray(scenario.x0, float)

    def kernel():
        control = kernels.Control(kind, cp, cs.copy())
        return kernels.loop_for(kind, scenario.extensions.active)(
            plant, control, x0, ref, disturbance, sensing, timing, record
        )

    # Pieces of simulate() outside the compiled loop.
    signals = result.signals
    true_params = scenario.plant.regressor_params()
    parts = {
        "reference.sample": timeit(lambda: scenario.reference.sample(np.arange(n) * dt), repeat),
        "controller.kernel(dt)": timeit(lambda: scenario.controller.kernel(dt), repeat),
        "controller.lyapunov": timeit(
            lambda: scenario.controller.lyapunov(signals, true_params), repeat
        ),
    }
    same = np.array_equal(bare().x, result.x)
    kernel()
    same = same and np.array_equal(record.x, result.x)
    return {
        "first_call": first,
        "run": timeit(scenario.run, repeat),
        "simulate": timeit(bare, repeat),
        "kernel": timeit(kernel, repeat),
        "outside_loop": parts,
        "paths_identical": bool(same),
        "samples": n,
        "rk4_steps": (n - 1) * scenario.substeps,
    }, result


# ---------------------------------------------------------------- 2./3. reference loops


def plant_rhs(p):
    """dx/dt of Eq. 1 (τ = 0) in plain Python for the plant vector ``p`` = HeliParams.vector()."""
    g_j, la_je, la_jp, lh_jt = (float(v) for v in p[:4])
    cos, sin = math.cos, math.sin

    def f(x, u1, u2):
        ce = cos(x[0])
        return np.array(
            [x[3], x[4], x[5], g_j * ce + la_je * cos(x[2]) * u1, la_jp * ce * sin(x[2]) * u1,
             lh_jt * u2]
        )  # fmt: skip

    return f


def sampled_loop(scenario, integrate, duration: float) -> tuple[np.ndarray, dict]:
    """The engine's sampled-data loop in Python: controller at each sample (Python protocol),
    references from ``scenario.reference.sample(t)``, plant advanced by ``integrate``."""
    dt = 1.0 / scenario.fs
    n = int(round(duration * scenario.fs)) + 1
    controller = scenario.controller
    state = controller.init(dt)
    x = np.array(scenario.x0, float)
    X = np.zeros((n, 6))
    t_ctrl = t_int = 0.0
    t_start = time.perf_counter()
    for k in range(n):
        t = k * dt
        c0 = time.perf_counter()
        ref_row = scenario.reference.sample(np.array([t]))[0]
        u, state, _signals = controller.step(t, x.copy(), ref_row, state)
        c1 = time.perf_counter()
        t_ctrl += c1 - c0
        X[k] = x
        if k == n - 1:
            break
        x = integrate(t, dt, x, float(u[0]), float(u[1]))
        t_int += time.perf_counter() - c1
    total = time.perf_counter() - t_start
    return X, {"total": total, "controller_and_reference": t_ctrl, "integration": t_int}


def python_control_integrator(scenario, solve_ivp_kwargs):
    import control

    f = plant_rhs(scenario.plant.vector())

    def updfcn(t, x, u, params):
        return f(x, u[0], u[1])

    plant = control.nlsys(updfcn, None, states=6, inputs=2, outputs=6, name="heli3dof")

    def integrate(t, dt, x, u1, u2):
        timepts = np.array([t, t + dt])
        held = np.array([[u1, u1], [u2, u2]])  # equal end values: zero-order hold on [t, t+dt]
        resp = control.input_output_response(
            plant, timepts, held, x, solve_ivp_kwargs=solve_ivp_kwargs
        )
        return resp.states[:, -1]

    return integrate


def solve_ivp_integrator(scenario, solve_ivp_kwargs):
    from scipy.integrate import solve_ivp

    f = plant_rhs(scenario.plant.vector())

    def integrate(t, dt, x, u1, u2):
        sol = solve_ivp(lambda _t, xx: f(xx, u1, u2), (t, t + dt), x, **solve_ivp_kwargs)
        if not sol.success:
            raise RuntimeError(sol.message)
        return sol.y[:, -1]

    return integrate


def bench_reference(scenario, make, kwargs, runs: int, duration: float, ours_x) -> dict:
    integrate = make(scenario, kwargs)
    sampled_loop(scenario, integrate, 2.0 / scenario.fs)  # warm-up: compiles the controller's step
    times, parts, X = [], None, None
    for _ in range(runs):
        gc.collect()
        X, p = sampled_loop(scenario, integrate, duration)
        times.append(p["total"])
        parts = p if parts is None or p["total"] <= min(times) else parts
    n = X.shape[0]
    scale = (ours_x.shape[0] - 1) / (n - 1)  # samples of the full run / samples timed
    dev = float(np.max(np.abs(X[:, :3] - ours_x[:n, :3])))
    return {
        "solver": "RK45",
        "solve_ivp_kwargs": dict(kwargs),
        "duration_simulated": duration,
        "scale_to_full": scale,
        "runs": runs,
        "best": min(times) * scale,
        "median": statistics.median(times) * scale,
        "controller_and_reference_share": parts["controller_and_reference"] / parts["total"],
        "max_abs_dangle": dev,
        "agrees": dev <= AGREEMENT_TOL,
    }


# ---------------------------------------------------------------- 4. batch


def bench_batch(
    scenario, N: int, repeat: int, seed: int, controller_name=None, lab: bool = False
) -> dict:
    """Both ``simulate_batch`` methods on the same plants, timed in interleaved rounds (lanes,
    then scalar, ``repeat`` times) so a change of load hits both; the top-level figures are
    the default method's (lanes). ``controller_name``: a registry controller instead of the
    scenario's; ``lab``: with the scenario's extensions, sensors, limits, x0 and
    disturbances (the extended plant)."""
    import numba

    from heli3dof.controllers.registry import make_controller
    from heli3dof.sim import engine, lanes

    controller = scenario.controller if controller_name is None else make_controller(
        controller_name)  # fmt: skip
    kw = dict(duration=scenario.duration, fs=scenario.fs, substeps=scenario.substeps)
    if lab:
        kw |= dict(x0=scenario.x0, disturbances=scenario.disturbances, limits=scenario.limits,
                   extensions=scenario.extensions, sensors=scenario.sensors)  # fmt: skip
    factors = np.random.default_rng(seed).uniform(0.5, 2.0, N)
    plants = [scenario.plant.with_mass_factor(float(f)) for f in factors]
    # First call (compile or cache load) on two plants, keeping the series to check that the
    # parallel batch path reproduces single runs bit for bit.
    first, identical = {}, True
    for method in engine.METHODS:
        t0 = time.perf_counter()
        small = engine.simulate_batch(plants[:2], controller, scenario.reference,
                                      keep_series=True, method=method, **kw)  # fmt: skip
        first[method] = time.perf_counter() - t0
        identical &= all(
            np.array_equal(
                small.x[i, : small.samples[i]],
                engine.simulate(plants[i], controller, scenario.reference, **kw).x,
            )
            for i in range(2)
        )
    times = {m: [] for m in engine.METHODS}
    cpu = {m: [] for m in engine.METHODS}  # the process's CPU seconds (all threads)
    res = {}
    for _ in range(repeat):
        for method in engine.METHODS:
            gc.collect()
            t0, c0 = time.perf_counter(), time.process_time()
            res[method] = engine.simulate_batch(plants, controller, scenario.reference,
                                                method=method, **kw)  # fmt: skip
            times[method].append(time.perf_counter() - t0)
            cpu[method].append(time.process_time() - c0)
    same = all(
        np.array_equal(getattr(res["lanes"], k), getattr(res["scalar"], k))
        for k in ("status", "samples", "metrics")
    )
    per = {
        m: {"best": min(t), "median": statistics.median(t), "runs_per_s": N / min(t),
            "runs_per_s_median": N / statistics.median(t)}
        for m, t in times.items()
    }  # fmt: skip
    round_ratios = [s / l for s, l in zip(times["scalar"], times["lanes"], strict=True)]
    cpu_ratios = [s / l for s, l in zip(cpu["scalar"], cpu["lanes"], strict=True)]
    best = per["lanes"]["best"]
    return {
        "scenario": scenario.name,
        "controller": controller_name or "preset's",
        "mean_samples": float(res["lanes"].samples.mean()),
        "N": N,
        "mass_factor_range": [0.5, 2.0],
        "seed": seed,
        "first_call_2_runs": first["lanes"],
        "first_call_2_runs_scalar": first["scalar"],
        "repeat": repeat,
        "best": best,
        "median": per["lanes"]["median"],
        "runs_per_s": N / best,
        "per_run_wall": best / N,
        "per_run_core": best * numba.get_num_threads() / N,
        "succeeded": int(res["lanes"].success.sum()),
        "matches_single_runs": bool(identical),
        "methods": per,
        "lanes_block": lanes.LANES,
        "lanes_over_scalar": per["scalar"]["best"] / best,
        "lanes_over_scalar_median_round": statistics.median(round_ratios),
        "lanes_over_scalar_cpu": min(cpu["scalar"]) / min(cpu["lanes"]),
        "lanes_over_scalar_cpu_median_round": statistics.median(cpu_ratios),
        "lanes_equal_scalar": bool(same),
        "threading_layer": numba.threading_layer(),
        "threads": numba.get_num_threads(),
    }


# ---------------------------------------------------------------- report


def fmt_t(seconds: float) -> str:
    if seconds < 1e-3:
        return f"{seconds * 1e6:8.1f} µs"
    if seconds < 1.0:
        return f"{seconds * 1e3:8.3f} ms"
    return f"{seconds:8.3f} s "


def mark(ok: bool) -> str:
    return "PASS" if ok else "MISS"


def batch_lines(b: dict) -> list[str]:
    """The report's lines of one ``bench_batch`` result."""
    lines = [
        "",
        f"batch: engine.simulate_batch, N = {b['N']} {b['scenario']} plants (mass factor "
        f"U{tuple(b['mass_factor_range'])}, seed {b['seed']}), controller {b['controller']}, "
        f"series dropped, {b['threads']} threads ({b['threading_layer']}), best of "
        f"{b['repeat']}",
        f"  wall {b['best']:.3f} s (median {b['median']:.3f} s) -> {b['runs_per_s']:.0f} "
        f"runs/s, {b['per_run_wall'] * 1e3:.3f} ms per run wall, "
        f"{b['per_run_core'] * 1e3:.3f} ms per run per core",
        f"  {b['succeeded']}/{b['N']} runs kept control (mean {b['mean_samples']:.0f} samples "
        f"per run); first call (2 runs, compile or cache load) {b['first_call_2_runs']:.2f} s; "
        f"batch series == single runs: {b['matches_single_runs']}",
    ]
    for m, label in (("lanes", f"lanes (blocks of {b['lanes_block']})"),
                     ("scalar", "scalar (one run per loop)")):  # fmt: skip
        r = b["methods"][m]
        lines.append(
            f"  method={m:<7} {label:<26} best {r['best']:.3f} s -> {r['runs_per_s']:6.0f} "
            f"runs/s; median {r['median']:.3f} s -> {r['runs_per_s_median']:6.0f} runs/s"
        )
    lines.append(
        f"  lanes / scalar throughput: {b['lanes_over_scalar']:.2f}x on the best times, "
        f"{b['lanes_over_scalar_median_round']:.2f}x median of the {b['repeat']} "
        f"interleaved rounds; lanes == scalar bit for bit: {b['lanes_equal_scalar']}; "
        f"first call scalar {b['first_call_2_runs_scalar']:.2f} s"
    )
    lines.append(
        f"  on CPU time (all threads; what other processes on the cores change least): "
        f"{b['lanes_over_scalar_cpu']:.2f}x best, {b['lanes_over_scalar_cpu_median_round']:.2f}x "
        f"median round"
    )
    return lines


def report(out: dict) -> str:
    v, e = out["versions"], out["engine"]
    dur = out["duration"]
    lines = [
        f"heli3dof engine benchmark — preset 'nominal': {dur:g} s, fs = {out['fs']:g} Hz, "
        f"{out['substeps']} RK4 substeps ({e['samples']} samples, {e['rk4_steps']} RK4 steps)",
        f"python {v['python']}  numpy {v['numpy']}  numba {v['numba']}  scipy {v['scipy']}  "
        f"control {v['control']}  heli3dof {v['heli3dof']} ({v['heli3dof_path']})",
        f"CPU: {v['cpu']}  os.cpu_count() = {v['os_cpu_count']}  "
        f"NUMBA_NUM_THREADS = {v['numba_num_threads']}",
        f"load average (1, 5, 15 min) before {out['load_average_before']}, after "
        f"{out['load_average_after']}" + (f"; env {out['env']}" if out["env"] else ""),
        "",
        f"first call of scenario.run() in this process (compile or cache load): "
        f"{fmt_t(e['first_call']).strip()}",
    ]
    if "cold" in out:
        c = out["cold"]
        lines.append(
            f"cold compile (fresh interpreter, empty NUMBA_CACHE_DIR): first run "
            f"{fmt_t(c['first_run']).strip()}, next run {fmt_t(c['second_run']).strip()}, "
            f"import {fmt_t(c['import']).strip()}; then the first threaded lane batch (8 runs) "
            f"{fmt_t(c['first_batch']).strip()}"
        )
    lines += [
        f"engine paths (run / simulate / _loop) give identical trajectories: "
        f"{e['paths_identical']}",
        "",
        f"{'case (one 20 s closed-loop run)':<60} {'best':>11} {'median':>11} "
        f"{'real-time':>10} {'time/ours':>9}",
        "-" * 105,
    ]
    ours = e["run"]["best"]

    def row(name, best, median, ratio=True):
        rt = dur / best
        r = f"{best / ours:9.1f}" if ratio else f"{'':>9}"
        lines.append(f"{name:<60} {fmt_t(best)} {fmt_t(median)} {rt:9.0f}x {r}")

    K = e["run"]["repeat"]
    row(f"ours: PRESETS['nominal'].run(), warm, K={K}", ours, e["run"]["median"], False)
    row(f"ours: engine.simulate(...), warm, K={K}", e["simulate"]["best"], e["simulate"]["median"])
    row(f"ours: kernels.loop (compiled kernel only), K={K}", e["kernel"]["best"],
        e["kernel"]["median"])  # fmt: skip
    lines.append(
        "  outside the loop: "
        + ", ".join(
            f"{k} {fmt_t(v['best']).strip()} (median {fmt_t(v['median']).strip()})"
            for k, v in e["outside_loop"].items()
        )
    )
    for key, label in (("python_control", "python-control nlsys + input_output_response"),
                       ("solve_ivp", "scipy solve_ivp")):  # fmt: skip
        for case in out.get(key, []):
            tol = ",".join(f"{k}={v:g}" for k, v in case["solve_ivp_kwargs"].items()) or "default"
            n = case["runs"]
            row(f"{label}, RK45 {tol}, N={n}", case["best"], case["median"])
    lines.append("")
    for key, label in (("python_control", "python-control"), ("solve_ivp", "solve_ivp")):
        for case in out.get(key, []):
            tol = ",".join(f"{k}={v:g}" for k, v in case["solve_ivp_kwargs"].items()) or "default"
            how = (
                f"full {case['duration_simulated']:g} s"
                if case["scale_to_full"] == 1.0
                else f"{case['duration_simulated']:g} s scaled ×{case['scale_to_full']:.2f}"
            )
            lines.append(
                f"{label:<14} RK45 rtol/atol {tol:<20} {how}, {case['runs']} run(s): "
                f"max |Δangle| vs ours = {case['max_abs_dangle']:.2e} rad "
                f"({'same run' if case['agrees'] else 'DIFFERS'} at {AGREEMENT_TOL:g}); "
                f"controller+reference = {100 * case['controller_and_reference_share']:.0f}% "
                f"of its time"
            )
    for b in ([out["batch"]] if "batch" in out else []) + out.get("batch_realistic", []):
        lines += batch_lines(b)
    lines += ["", "targets:"]
    for t in out["targets"]:
        lines.append(f"  [{t['status']}] {t['name']}: {t['value']}  (target {t['target']})")
    return "\n".join(lines)


def targets(out: dict, batch_target: float) -> list[dict]:
    e = out["engine"]
    best, med = e["run"]["best"], e["run"]["median"]
    res = [
        {
            "name": "warm 20 s nominal run, best-of-K",
            "value": f"{best * 1e3:.3f} ms (median {med * 1e3:.3f} ms)",
            "target": f"<= {T_TARGET_MS} ms",
            "status": mark(best * 1e3 <= T_TARGET_MS),
        }
    ]
    for case in out.get("python_control", []):
        ratio = case["best"] / best
        tol = ",".join(f"{k}={v:g}" for k, v in case["solve_ivp_kwargs"].items()) or "default"
        ok = ratio >= RATIO_TARGET and case["agrees"]
        res.append(
            {
                "name": f"speed-up over python-control (RK45 {tol}, same run)",
                "value": f"{ratio:.0f}x",
                "target": f">= {RATIO_TARGET:g}x",
                "status": mark(ok),
            }
        )
    if "batch" in out:
        rps = out["batch"]["runs_per_s"]
        res.append(
            {
                "name": f"batch throughput ({out['batch']['N']} runs)",
                "value": f"{rps:.0f} runs/s",
                "target": f">= {batch_target:.0f} runs/s",
                "status": mark(rps >= batch_target),
            }
        )
        ratio = out["batch"]["lanes_over_scalar_median_round"]
        res.append(
            {
                "name": "lanes over scalar batch throughput (median round)",
                "value": f"{ratio:.2f}x",
                "target": f">= {LANES_TARGET:g}x",
                "status": mark(ratio >= LANES_TARGET and out["batch"]["lanes_equal_scalar"]),
            }
        )
    for b in out.get("batch_realistic", []):
        ratio = b["lanes_over_scalar_median_round"]
        res.append(
            {
                "name": f"lanes over scalar on {b['scenario']}, controller {b['controller']} "
                f"({b['succeeded']}/{b['N']} kept control; median round)",
                "value": f"{ratio:.2f}x",
                "target": f">= {LANES_EXTENDED_TARGET:g}x",
                "status": mark(ratio >= LANES_EXTENDED_TARGET and b["lanes_equal_scalar"]),
            }
        )
    return res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--repeat",
        type=int,
        default=200,
        metavar="K",
        help="timed repetitions of the warm single run (best-of-K, median)",
    )
    ap.add_argument(
        "--runs",
        type=int,
        default=1,
        metavar="N",
        help="timed repetitions of each python-control / solve_ivp loop",
    )
    ap.add_argument(
        "--batch",
        type=int,
        default=10000,
        metavar="N",
        help="plants in the batch benchmark (0 skips it)",
    )
    ap.add_argument(
        "--batch-repeat", type=int, default=1, metavar="R", help="timed repetitions of the batch"
    )
    ap.add_argument(
        "--realistic",
        type=int,
        default=2000,
        metavar="N",
        help="plants in the batch benchmark on the realistic preset (extended plant; 0 skips)",
    )
    ap.add_argument(
        "--realistic-controllers",
        default="preset,adaptive-lab",
        metavar="NAMES",
        help="controllers of the realistic batch: 'preset' (the scenario's) or registry names",
    )
    ap.add_argument(
        "--ref-duration",
        type=float,
        default=None,
        metavar="S",
        help="simulate only S seconds in the python-control / solve_ivp loops and "
        "scale their times to the full run (default: the full run)",
    )
    ap.add_argument(
        "--tight",
        action="store_true",
        help="also time the reference loops at rtol=1e-9, atol=1e-12",
    )
    ap.add_argument(
        "--no-reference", action="store_true", help="skip the python-control and solve_ivp loops"
    )
    ap.add_argument(
        "--no-cold",
        action="store_true",
        help="skip the compile-time measurement (subprocess, empty numba cache)",
    )
    ap.add_argument(
        "--batch-target",
        type=float,
        default=None,
        metavar="R",
        help="batch throughput target [runs/s] (default: numba threads / 1.5 ms)",
    )
    ap.add_argument("--seed", type=int, default=20240601)
    ap.add_argument(
        "--json",
        action="store_true",
        help="print one JSON object with all numbers instead of the table",
    )
    args = ap.parse_args(argv)

    from heli3dof.scenario import PRESETS

    scenario = PRESETS["nominal"]
    out = {
        "versions": versions(),
        "duration": scenario.duration,
        "fs": scenario.fs,
        "substeps": scenario.substeps,
        "load_average_before": _loadavg(),
        "env": {k: os.environ[k] for k in ENV_KEYS if k in os.environ},
    }
    log("1/4 engine single run ...")
    out["engine"], ours = bench_engine(scenario, args.repeat)
    if not args.no_cold:
        log("    compile time: fresh interpreter, empty numba cache ...")
        out["cold"] = cold_compile()

    if not args.no_reference:
        duration = scenario.duration if args.ref_duration is None else args.ref_duration
        duration = min(max(duration, 2.0 / scenario.fs), scenario.duration)
        tolerances = [{}] + ([{"rtol": 1e-9, "atol": 1e-12}] if args.tight else [])
        for key, make, label in (
            ("python_control", python_control_integrator, "2/4 python-control"),
            ("solve_ivp", solve_ivp_integrator, "3/4 solve_ivp"),
        ):
            out[key] = []
            for kw in tolerances:
                log(f"{label} loop {kw or '(default tolerances)'} ...")
                out[key].append(bench_reference(scenario, make, kw, args.runs, duration, ours.x))
        ref_best = out["engine"]["run"]["best"]
        for key in ("python_control", "solve_ivp"):
            for case in out[key]:
                case["ratio_to_ours"] = case["best"] / ref_best

    if args.batch > 0:
        log(f"4/4 batch of {args.batch} ...")
        out["batch"] = bench_batch(scenario, args.batch, args.batch_repeat, args.seed)

    if args.realistic > 0:
        lab = PRESETS["realistic"]
        out["batch_realistic"] = []
        for name in args.realistic_controllers.split(","):
            log(f"4/4 batch of {args.realistic} on realistic, controller {name} ...")
            out["batch_realistic"].append(bench_batch(
                lab, args.realistic, args.batch_repeat, args.seed,
                None if name == "preset" else name, lab=True))  # fmt: skip

    out["load_average_after"] = _loadavg()
    batch_target = args.batch_target
    if batch_target is None:
        batch_target = out["versions"]["numba_num_threads"] / (T_TARGET_MS * 1e-3)
    out["targets"] = targets(out, batch_target)
    if args.json:
        print(json.dumps(out, indent=None, default=float))
    else:
        print(report(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
