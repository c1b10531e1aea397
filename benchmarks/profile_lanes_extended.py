"""Where the lane batch's time goes on the extended plant (a script, not a test).

    python benchmarks/profile_lanes_extended.py [--runs 2000] [--controllers preset,adaptive-lab]

For each controller on the ``realistic`` preset (mass factors U(0.5, 2), seeds 0…N-1, one
thread): both ``simulate_batch`` methods with the preset's 10 RK4 substeps and with 1, best
of 2 (the difference is the cost of 9 substeps, the rest the per-sample work: sensors,
controller, bookkeeping), and the lane utilisation — the samples the runs recorded over the
lane-samples their blocks ran (a block of 16 lanes runs until its last run ends).
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=2000)
    ap.add_argument("--controllers", default="preset,adaptive-lab")
    ap.add_argument("--seed", type=int, default=20240601)
    args = ap.parse_args(argv)

    from heli3dof.controllers.registry import make_controller
    from heli3dof.scenario.presets import PRESETS
    from heli3dof.sim import lanes
    from heli3dof.sim.engine import simulate_batch

    s, N = PRESETS["realistic"], args.runs
    factors = np.random.default_rng(args.seed).uniform(0.5, 2.0, N)
    plants = [s.plant.with_mass_factor(float(f)) for f in factors]
    kw = dict(duration=s.duration, fs=s.fs, x0=s.x0, disturbances=s.disturbances,
              limits=s.limits, extensions=s.extensions, sensors=s.sensors,
              seeds=list(range(N)), parallel=False)  # fmt: skip
    for name in args.controllers.split(","):
        c = s.controller if name == "preset" else make_controller(name)
        times = {}
        for substeps in (s.substeps, 1):
            for method in ("lanes", "scalar"):
                best = np.inf
                for _ in range(3):  # the first call compiles or loads the cache
                    t0 = time.perf_counter()
                    r = simulate_batch(plants, c, s.reference, substeps=substeps, method=method,
                                       **kw)  # fmt: skip
                    best = min(best, time.perf_counter() - t0)
                times[method, substeps] = best
                if (method, substeps) == ("lanes", s.substeps):
                    res = r
        pad = (-N) % lanes.LANES
        blocks = np.concatenate([res.samples, np.zeros(pad, int)]).reshape(-1, lanes.LANES)
        use = blocks.sum() / (lanes.LANES * blocks.max(axis=1)).sum()
        print(f"{name}: {int(res.success.sum())}/{N} kept control, mean {res.samples.mean():.0f} "
              f"samples per run, lane utilisation {use:.3f}")  # fmt: skip
        for method in ("lanes", "scalar"):
            full, one = times[method, s.substeps], times[method, 1]
            print(f"  {method:<6} {s.substeps} substeps {full:.3f} s, 1 substep {one:.3f} s, "
                  f"{s.substeps - 1} substeps {full - one:.3f} s")  # fmt: skip
        ratio = times["scalar", s.substeps] / times["lanes", s.substeps]
        print(f"  lanes / scalar {ratio:.2f}x (serial)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
