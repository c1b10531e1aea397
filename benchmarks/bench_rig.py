"""Controllers at rig rates, and a loopback rig run (a script, not a test).

    python benchmarks/bench_rig.py [--samples 5000] [--rounds 5] [--controllers all] [--no-loop]
                                   [--duration 20] [--realtime-factor 1] [--realtime-priority]
                                   [--figures DIR] [--json]

1. **step**: for each built-in controller, the per-sample cost of its ``step`` as ``heli3dof
   hil`` calls it (``controller.step(t, y, ref, state)`` and ``check_step``, on the
   measurements and references of a ``realistic`` run of that controller), beside its peer,
   the same compiled kernel called directly (``dispatch.controller_step`` with preallocated
   arrays: the floor of any Python caller); p50 and p99 [µs] (each the best of ``--rounds``
   rounds, interleaved across the controllers: other processes only add time) and the
   ratio of the p99s. Target: p99 ≤ 100 µs
   (1 kHz loops possible).
2. **loop**: ``heli3dof rig serve realistic`` and ``heli3dof hil --rig udp://127.0.0.1:PORT
   realistic --controller adaptive-lab --duration 20`` on loopback, in two processes; it
   prints hil's timing (ticks, deadline misses, jitter p50/p99/max, compute p99), success
   and σ_e against the offline ``heli3dof run`` of the same scenario. Targets: success,
   σ_e within 1.5× of offline, deadline misses ≤ 1 %, p99 jitter ≤ 2 ms. With ``--figures
   DIR`` it writes the run's timing figure and its ``heli3dof replay`` figure there.

Other processes on the machine (2 cores shared) make every number noisy: the load average is
printed before and after.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import select
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

STEP_TARGET = 100e-6  # [s], p99
MISS_TARGET = 0.01
JITTER_TARGET = 2e-3  # [s], p99
SIGMA_TARGET = 1.5
ROOT = Path(__file__).resolve().parents[1]


class StepBench:
    """Times one built-in controller's step as hil calls it, and its compiled kernel alone,
    on the measurements and references of a ``realistic`` run of that controller."""

    def __init__(self, name: str, samples: int):
        import dataclasses

        from heli3dof.controllers import make_controller
        from heli3dof.scenario import preset

        self.name, self.samples = name, samples
        self.controller = make_controller(name)
        scenario = dataclasses.replace(preset("realistic"), controller=self.controller,
                                       duration=20.0)  # fmt: skip
        run = scenario.run()
        self.kept_control = run.success
        axes = ("eps", "psi", "theta", "deps", "dpsi", "dtheta")
        self.y = np.column_stack([run.signals[f"y_{c}"] for c in axes])
        self.ref, self.t, self.dt = run.ref, run.t, 1.0 / scenario.fs
        self.times = np.empty(max(samples, 200))  # 200: the warm-up round
        self.step_p = []  # (p50, p99) per round
        self.kernel_p = []
        self.round(warm=True)

    def round(self, warm: bool = False) -> None:
        from heli3dof.controllers.base import check_step

        c, y, ref, t, n = self.controller, self.y, self.ref, self.t, len(self.t)
        samples, clock = (200 if warm else self.samples), time.perf_counter
        times = self.times[:samples]
        state = c.init(self.dt)
        for i in range(samples):
            k = i % n
            if k == 0:
                state = c.init(self.dt)
            yk = y[k].copy()
            start = clock()
            _, _, state, _ = check_step(c, c.step(t[k], yk, ref[k], state), k)
            times[i] = clock() - start
        if not warm:
            self.step_p.append(np.percentile(times, [50, 99]))
        if not hasattr(c, "kernel"):
            return
        from heli3dof.controllers.dispatch import controller_step

        kind, params, memory0 = c.kernel(self.dt)
        memory, signals = memory0.copy(), np.zeros(len(c.signal_names))
        for i in range(samples):
            k = i % n
            if k == 0:
                memory[:] = memory0
            start = clock()
            controller_step(kind, params, memory, y[k], ref[k], signals)
            times[i] = clock() - start
        if not warm:
            self.kernel_p.append(np.percentile(times, [50, 99]))

    def row(self) -> dict:
        """The best round's p50 and p99 [s] (another process only adds time)."""
        best = np.min(self.step_p, axis=0)
        row = {"controller": self.name, "step_p50_s": float(best[0]),
               "step_p99_s": float(best[1]),
               "step_p99_rounds_s": [float(p[1]) for p in self.step_p],
               "kept_control": self.kept_control}  # fmt: skip
        if self.kernel_p:
            kernel = np.min(self.kernel_p, axis=0)
            row["kernel_p50_s"], row["kernel_p99_s"] = float(kernel[0]), float(kernel[1])
            row["ratio_p99"] = row["step_p99_s"] / row["kernel_p99_s"]
        row["status"] = "PASS" if row["step_p99_s"] <= STEP_TARGET else "MISS"
        return row


def bench_steps(names, samples: int, rounds: int) -> list[dict]:
    """Every controller's ``StepBench``, the rounds interleaved (round 1 of each, then round
    2, …) so that a busy spell of the machine does not fall on one controller alone."""
    benches = [StepBench(name, samples) for name in names]
    for _ in range(rounds):
        for bench in benches:
            bench.round()
    return [b.row() for b in benches]


def _cli(*args):
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    return [sys.executable, "-m", "heli3dof.cli", *args], env


def bench_loop(duration: float, factor: float, realtime: bool, figures: Path | None) -> dict:
    """One serve + hil run on loopback (module docstring)."""
    import dataclasses

    from heli3dof.controllers import make_controller
    from heli3dof.scenario import preset

    out = Path(tempfile.mkdtemp(prefix="bench-rig-"))
    if hasattr(os, "sched_setscheduler"):  # the children set their own (not this process's)
        os.sched_setaffinity(0, range(os.cpu_count() or 1))
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    rt = ["--realtime-priority"] if realtime else []
    cmd, env = _cli("rig", "serve", "realistic", "--port", "0", "--realtime-factor",
                    str(factor), "--log", str(out / "rig.jsonl"), *rt)  # fmt: skip
    rig = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                           text=True)  # fmt: skip
    try:
        port, end = None, time.monotonic() + 120
        while port is None and time.monotonic() < end and rig.poll() is None:
            if select.select([rig.stdout], [], [], 1.0)[0]:
                found = re.search(r"udp://127\.0\.0\.1:(\d+)", rig.stdout.readline())
                port = int(found.group(1)) if found else None
        if port is None:
            raise SystemExit(f"rig serve did not start: {rig.stderr.read() if rig.poll() else ''}")
        cmd, env = _cli("hil", "--rig", f"udp://127.0.0.1:{port}", "realistic", "--controller",
                        "adaptive-lab", "--duration", str(duration), "--out", str(out / "run"),
                        "--json", *rt)  # fmt: skip
        done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600)
    finally:
        rig.terminate()
        try:
            rig.wait(10)
        except subprocess.TimeoutExpired:
            rig.kill()
            rig.wait()
        rig.stdout.close()
        rig.stderr.close()
    if done.returncode not in (0, 3):
        raise SystemExit(f"hil failed ({done.returncode}): {done.stderr}")
    summary = json.loads(done.stdout)
    scenario = dataclasses.replace(preset("realistic"), controller=make_controller("adaptive-lab"),
                                   duration=duration)  # fmt: skip
    offline = scenario.run().metrics()["sigma_e"]
    timing = summary["timing"]
    row = {
        "command": f"heli3dof rig serve realistic --realtime-factor {factor:g}"
                   f"{' --realtime-priority' if realtime else ''} & heli3dof hil --rig "
                   f"udp://127.0.0.1:PORT realistic --controller adaptive-lab --duration "
                   f"{duration:g}{' --realtime-priority' if realtime else ''}",
        "success": summary["success"], "message": summary["message"],
        "sigma_e": summary["sigma_e"], "sigma_e_offline": offline,
        "sigma_e_ratio": summary["sigma_e"] / offline, **timing,
        "realtime_lines": [line for line in done.stderr.splitlines() if "real-time" in line],
    }  # fmt: skip
    row["targets"] = [
        ("success", row["success"] is True),
        (f"σ_e within {SIGMA_TARGET}× of offline", 1 / SIGMA_TARGET <= row["sigma_e_ratio"]
         <= SIGMA_TARGET),
        (f"deadline misses ≤ {MISS_TARGET:.0%}", timing["deadline_miss_fraction"] <= MISS_TARGET),
        (f"p99 jitter ≤ {JITTER_TARGET * 1e3:g} ms", timing["jitter_p99_s"] <= JITTER_TARGET),
    ]  # fmt: skip
    if figures is not None:
        figures.mkdir(parents=True, exist_ok=True)
        run_dir = out / "run"
        subprocess.run(_cli("replay", str(run_dir))[0], env=_cli()[1], check=True,
                       capture_output=True)  # fmt: skip
        for name in ("realistic-adaptive-lab-timing.png", "realistic-adaptive-lab-replay.png"):
            shutil.copy(run_dir / name, figures / f"rig-{name.split('-')[-1]}")
        row["figures"] = [str(figures / "rig-timing.png"), str(figures / "rig-replay.png")]
    shutil.rmtree(out, ignore_errors=True)
    return row


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--samples", type=int, default=5000, help="timed steps per controller")
    p.add_argument("--rounds", type=int, default=5, help="rounds per controller (best kept)")
    p.add_argument("--controllers", default="all", help="comma-separated names (all built-in)")
    p.add_argument("--no-loop", action="store_true", help="skip the serve + hil run")
    p.add_argument("--duration", type=float, default=20.0, help="rig seconds of the loop run")
    p.add_argument("--realtime-factor", type=float, default=1.0, help="R of rig serve (1)")
    p.add_argument("--realtime-priority", action="store_true",
                   help="SCHED_FIFO for this process and both of the loop run")  # fmt: skip
    p.add_argument("--figures", type=Path, help="write the loop run's figures here")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    args = p.parse_args(argv)
    from heli3dof.controllers.registry import CONTROLLERS

    names = list(CONTROLLERS) if args.controllers == "all" else args.controllers.split(",")
    load = [os.getloadavg()]
    notes = []
    if args.realtime_priority:  # this process too: the step timings then show our code
        from heli3dof.rig.realtime import realtime_setup

        notes = realtime_setup(priority=40, cpu=0)
    steps = bench_steps(names, args.samples, args.rounds)
    loop = None if args.no_loop else bench_loop(args.duration, args.realtime_factor,
                                                args.realtime_priority, args.figures)  # fmt: skip
    load.append(os.getloadavg())
    report = {"load_before": load[0], "load_after": load[1], "realtime": notes, "steps": steps,
              "loop": loop}  # fmt: skip
    if args.json:
        print(json.dumps(report))
        return report
    print(f"load average before {load[0][0]:.2f}, after {load[1][0]:.2f} (2 cores shared)")
    for line in notes:
        print(line)
    print(f"{'controller':<22} {'step p50':>9} {'step p99':>9} {'kernel p99':>10} {'ratio':>6}")
    for r in steps:
        kernel = f"{r['kernel_p99_s'] * 1e6:8.1f}µs" if "kernel_p99_s" in r else "         -"
        ratio = f"{r['ratio_p99']:6.2f}" if "ratio_p99" in r else "     -"
        print(
            f"{r['controller']:<22} {r['step_p50_s'] * 1e6:7.1f}µs {r['step_p99_s'] * 1e6:7.1f}"
            f"µs {kernel} {ratio}  {r['status']} (p99 ≤ {STEP_TARGET * 1e6:g} µs)"
        )
    if loop:
        print(loop["command"])
        for line in loop["realtime_lines"]:
            print(f"  {line}")
        print(
            f"  {loop['message']}: sigma_e {loop['sigma_e']:.4g} (offline "
            f"{loop['sigma_e_offline']:.4g}, ratio {loop['sigma_e_ratio']:.3f})"
        )
        print(
            f"  {loop['ticks']} ticks, {loop['deadline_misses']} deadline misses "
            f"({100 * loop['deadline_miss_fraction']:.2f} %), {loop['samples_skipped']} samples "
            f"skipped; jitter p50 {loop['jitter_p50_s'] * 1e3:.3f} ms, p99 "
            f"{loop['jitter_p99_s'] * 1e3:.3f} ms, max {loop['jitter_max_s'] * 1e3:.3f} ms; "
            f"compute p99 {loop['compute_p99_s'] * 1e6:.0f} µs"
        )
        for what, ok in loop["targets"]:
            print(f"  {'PASS' if ok else 'MISS'}  {what}")
        for f in loop.get("figures", []):
            print(f"  wrote {f}")
    return report


if __name__ == "__main__":
    main()
