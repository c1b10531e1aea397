"""Lanes over scalar batch on CPU seconds, in one process (a script, not a test).

    N=2000 R=3 PAR=0 S=nominal python benchmarks/bench_lanes_cpu.py
    N=2000 R=3 PAR=0 S=realistic python benchmarks/bench_lanes_cpu.py   # its controller
    C=adaptive-lab S=realistic python benchmarks/bench_lanes_cpu.py      # a registry controller

``simulate_batch`` over N plants of the preset S (mass factors U(0.5, 2), the seed of
``bench_engine.py``, series dropped; on ``realistic`` its extensions, sensors, limits, x0 and
disturbances), ``method="lanes"`` and ``"scalar"`` alternated R times, serial unless PAR=1,
timed by ``time.process_time()`` (the process's CPU seconds, which other processes on the
cores change least). Prints the best times, their ratio, the median of the per-round ratios,
whether both methods gave the same status, samples and metrics bit for bit, and the load.
"""

import gc
import os
import statistics
import sys
import time

import numpy as np

from heli3dof.controllers.registry import make_controller
from heli3dof.scenario.presets import PRESETS
from heli3dof.sim import engine

N, R = int(os.environ.get("N", 2000)), int(os.environ.get("R", 3))
name, ctl = os.environ.get("S", "nominal"), os.environ.get("C", "")
par = os.environ.get("PAR", "0") == "1"
s = PRESETS[name]
c = make_controller(ctl) if ctl else s.controller
kw = dict(duration=s.duration, fs=s.fs, substeps=int(os.environ.get("SUB", s.substeps)),
          parallel=par)  # fmt: skip
if name != "nominal":
    kw |= dict(x0=s.x0, disturbances=s.disturbances, limits=s.limits, extensions=s.extensions,
               sensors=s.sensors)  # fmt: skip
f = np.random.default_rng(20240601).uniform(0.5, 2.0, N)
plants = [s.plant.with_mass_factor(float(x)) for x in f]
for m in ("lanes", "scalar"):  # compile or load the cache
    t = time.process_time()
    engine.simulate_batch(plants[:2], c, s.reference, method=m, **kw)
    print("first", m, round(time.process_time() - t, 2), file=sys.stderr)
T, res = {"lanes": [], "scalar": []}, {}
for _ in range(R):
    for m in ("lanes", "scalar"):
        gc.collect()
        t = time.process_time()
        res[m] = engine.simulate_batch(plants, c, s.reference, method=m, **kw)
        T[m].append(time.process_time() - t)
same = all(np.array_equal(getattr(res["lanes"], k), getattr(res["scalar"], k))
           for k in ("status", "samples", "metrics"))  # fmt: skip
rounds = [b / a for a, b in zip(T["lanes"], T["scalar"], strict=True)]
print(f"{name} {ctl or 'preset'} N={N} par={par} lanes best {min(T['lanes']):.3f}s scalar best "
      f"{min(T['scalar']):.3f}s ratio best {min(T['scalar']) / min(T['lanes']):.2f} median-round "
      f"{statistics.median(rounds):.2f} rounds {[round(x, 2) for x in rounds]} same={same} "
      f"load={os.getloadavg()[0]:.2f}")  # fmt: skip
