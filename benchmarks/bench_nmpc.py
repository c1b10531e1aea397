"""Per-step cost of the nmpc controller (a script, not a test).

    python benchmarks/bench_nmpc.py [--scenario nominal] [--peer-steps 300] [--json]

Times, in one process:

1. ``NMPCController.step`` (one real-time iteration: the CasADi function with the DAQP QP,
   plus the Python around it) on every sample of a closed-loop run of ``--scenario``
   (default nominal, 20 s): p50 / p99 / max per step, and the whole run through the engine
   (``Scenario.run``) — targets p99 ≤ 2 ms per step and a 20 s run ≤ 5 s;
2. the peer: the same optimal control problem (same model, horizon, weights, bounds) solved
   to convergence at each sample by IPOPT (CasADi ``nlpsol``), warm-started from the
   previous plan, on the first ``--peer-steps`` samples of the same measured trajectory —
   what a "full solve with warm start" costs, and how far the one RTI step's first input
   lies from the converged one;
3. the compiled LQR's step (``KernelController.step`` through the Python protocol) as the
   floor of a step called from Python.

Each NMPC step is timed in wall time and in the thread's CPU time (``time.thread_time``,
which preemption by other processes does not inflate; its resolution is the kernel's tick
accounting, so take its p99 as indicative). The first calls (building the CasADi function)
are excluded. Other processes on the machine
(2 cores, shared) make every number noisy: the load average is printed before and after.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import time

import numpy as np

P99_TARGET = 2e-3
RUN_TARGET = 5.0


def percentiles(times) -> dict:
    t = np.asarray(times)
    return {"p50": float(np.percentile(t, 50)), "p99": float(np.percentile(t, 99)),
            "max": float(t.max()), "n": int(t.size)}  # fmt: skip


def ipopt_peer(controller, dt):
    """A function (U0, p) -> U solving ``nmpc.problem`` of ``controller`` (the same model,
    horizon, weights and bounds) to convergence by IPOPT, warm-started at U0."""
    import casadi as ca

    from heli3dof.controllers.nmpc import problem

    residual, _, a, (lo, hi) = problem(controller, dt)
    n = a.shape[0]
    U, P = ca.SX.sym("U", n), ca.SX.sym("p", 11 + 4 * controller.horizon)
    r, _ = residual(U, P)
    nlp = {"x": U, "p": P, "f": 0.5 * ca.sumsqr(r), "g": ca.mtimes(ca.DM(a), U)}
    solver = ca.nlpsol("peer", "ipopt", nlp, {
        "ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
        "ipopt.warm_start_init_point": "yes", "ipopt.tol": 1e-8,
    })  # fmt: skip

    def solve(u0, p):
        sol = solver(x0=u0, p=p, lbx=-controller.limit, ubx=controller.limit, lbg=lo, ubg=hi)
        return np.asarray(sol["x"]).ravel()

    return solve


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="nominal")
    ap.add_argument("--peer-steps", type=int, default=300)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()

    from heli3dof.controllers import make_controller
    from heli3dof.scenario import PRESETS

    load0 = os.getloadavg()
    scenario = dataclasses.replace(PRESETS[args.scenario], controller=make_controller("nmpc"))
    c, dt = scenario.controller, 1.0 / scenario.fs
    scenario.run()  # warm: build the CasADi function
    t0, c0 = time.perf_counter(), time.process_time()
    result = scenario.run()
    run_time, run_cpu = time.perf_counter() - t0, time.process_time() - c0

    state, steps, cpu = c.init(dt), [], []
    for k in range(result.t.size):
        t1, c1 = time.perf_counter(), time.thread_time()
        _, state, _ = c.step(result.t[k], result.x[k], result.ref[k], state)
        steps.append(time.perf_counter() - t1)
        cpu.append(time.thread_time() - c1)
    ours, ours_cpu = percentiles(steps), percentiles(cpu)

    peer = ipopt_peer(c, dt)
    peer_times, gaps, prev = [], [], None
    state = c.init(dt)
    for k in range(min(args.peer_steps, result.t.size)):
        p = np.concatenate((result.x[k], state.offset, state.applied,
                            c.preview_rows(result.ref[k], dt).ravel()))  # fmt: skip
        u0 = state.plan if prev is None else prev
        t1 = time.perf_counter()
        prev = peer(u0, p)
        peer_times.append(time.perf_counter() - t1)
        _, state, _ = c.step(result.t[k], result.x[k], result.ref[k], state)
        gaps.append(np.abs(prev[:2] - state.plan[:2]).max())
    theirs = percentiles(peer_times)

    lqr = make_controller("lqr")
    ls, lqr_times = lqr.init(dt), []
    for k in range(result.t.size):
        t1 = time.perf_counter()
        _, ls, _ = lqr.step(result.t[k], result.x[k], result.ref[k], ls)
        lqr_times.append(time.perf_counter() - t1)
    floor = percentiles(lqr_times)

    out = {
        "scenario": args.scenario, "load_before": load0, "load_after": os.getloadavg(),
        "nmpc_step": ours, "nmpc_step_cpu": ours_cpu, "nmpc_run_s": run_time,
        "nmpc_run_cpu_s": run_cpu,
        "nmpc_sigma_e": result.metrics()["sigma_e"], "ipopt_step": theirs,
        "rti_vs_converged_u_max_abs_N": float(np.median(gaps)), "lqr_step": floor,
        "ratio_ipopt_over_rti_p50": theirs["p50"] / ours["p50"],
    }  # fmt: skip
    if args.json:
        print(json.dumps(out, indent=1))
        return
    ms = 1e3
    met = {True: "met", False: "missed"}
    print(f"load average before {load0[0]:.2f}, after {out['load_after'][0]:.2f} (2 cores)")
    print(
        f"nmpc RTI step ({ours['n']} samples of {args.scenario}): p50 {ours['p50'] * ms:.3f} "
        f"ms, p99 {ours['p99'] * ms:.3f} ms, max {ours['max'] * ms:.3f} ms "
        f"(target p99 <= {P99_TARGET * ms:g} ms: {met[ours['p99'] <= P99_TARGET]})"
    )
    print(
        f"  the same steps in this thread's CPU time (not inflated by preemption): "
        f"p50 {ours_cpu['p50'] * ms:.3f} ms, p99 {ours_cpu['p99'] * ms:.3f} ms"
    )
    print(
        f"nmpc 20 s run through the engine: {run_time:.2f} s "
        f"(target <= {RUN_TARGET:g} s: {met[run_time <= RUN_TARGET]}), CPU {run_cpu:.2f} s; "
        f"sigma_e {out['nmpc_sigma_e']:.4g}"
    )
    print(
        f"peer IPOPT to convergence, warm-started ({theirs['n']} samples): p50 "
        f"{theirs['p50'] * ms:.3f} ms, p99 {theirs['p99'] * ms:.3f} ms; "
        f"ratio IPOPT / RTI (p50) {out['ratio_ipopt_over_rti_p50']:.1f}x"
    )
    print(
        f"RTI first input vs the converged one: median max |du| "
        f"{out['rti_vs_converged_u_max_abs_N']:.3g} N"
    )
    print(f"floor, compiled LQR step from Python: p50 {floor['p50'] * ms:.4f} ms")


if __name__ == "__main__":
    main()
