"""Trust, second round (issue 25): the newer surfaces (``--set``, user controllers, the Python
API, gym, interop, sweeps) under hostile input. Each class of bad input is refused in one line
naming the value and what is valid (CLI exit 2, Python ``ConfigError``) or handled right."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from heli3dof.controllers import make_controller
from heli3dof.model.params import HeliParams
from heli3dof.scenario import PRESETS
from heli3dof.sim.engine import simulate_batch

P = HeliParams()
NOMINAL = PRESETS["nominal"]

# ---------------------------------------------------------------- the kernel cache

_BATCHES = """
import dataclasses, json, sys
from heli3dof.controllers import make_controller
from heli3dof.model.params import HeliParams
from heli3dof.scenario import PRESETS
from heli3dof.sim.engine import simulate_batch
P = HeliParams()
plants = [dataclasses.replace(P, M_h=P.M_h * f) for f in (1.0, 1.1, 0.9)]
rows = {}
for kind in sys.argv[1:]:
    b = simulate_batch(plants, make_controller(kind), PRESETS["nominal"].reference, duration=0.5)
    rows[kind] = [b.status.tolist(), b.metrics.tolist()]
print(json.dumps(rows))
"""


@pytest.mark.slow
def test_every_order_of_controller_kinds_across_three_processes_on_one_cache(tmp_path):
    # numba names a compiled symbol by qualified name, argument types and a per-process
    # counter. Before ``jit.specialised`` the per-kind closures ``_make_batch.<locals>.batch``
    # compiled in two processes could get one symbol; a third process loading both from the
    # disk cache linked one to the other's code ('descr' is NULL). So the bug needs two
    # same-named closures compiled in *different* processes and loaded in a third: process 1
    # compiles adaptive; process 2 compiles pid (its first closure, the counter adaptive had
    # in process 1) and loads adaptive; process 3 compiles lqr, then loads pid and adaptive,
    # each compiled in another process. Three cold compiles (about 30-40 s each) cover the
    # orders the bug needed; every batch must equal the one computed here.
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    env.pop("NUMBA_DISABLE_JIT", None)
    got = {}
    for kinds in (["adaptive"], ["pid", "adaptive"], ["lqr", "pid", "adaptive"]):
        proc = subprocess.run([sys.executable, "-c", _BATCHES, *kinds], capture_output=True,
                              text=True, env=env, timeout=300)  # fmt: skip
        assert proc.returncode == 0, (kinds, proc.stderr[-2000:])
        for kind, row in json.loads(proc.stdout.splitlines()[-1]).items():
            got.setdefault(kind, []).append(row)
    assert any((tmp_path / "cache").rglob("*.nbi"))  # the processes shared this cache
    plants = [dataclasses.replace(P, M_h=P.M_h * f) for f in (1.0, 1.1, 0.9)]
    for kind, rows in got.items():
        b = simulate_batch(plants, make_controller(kind), NOMINAL.reference, duration=0.5)
        assert b.success.all(), kind
        for status, metrics in rows:  # bit for bit (NaN where the reference has NaN)
            np.testing.assert_array_equal(status, b.status, err_msg=kind)
            np.testing.assert_array_equal(metrics, b.metrics, err_msg=kind)
