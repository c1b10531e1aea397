"""±10 % on each gain of adaptive-lab, one at a time: does it keep control and its lab targets
(σ_e ≤ lqr and ≤ 2 × the ideal twin, control variation ≤ 2 × lqr's) on both lab presets?
Prints FAIL lines, the worst σ_e and the worst control variation over lqr's.

    NUMBA_NUM_THREADS=1 python tools/gain_margin_adaptive_lab.py
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from lab_targets import lab_row

from heli3dof.controllers import make_controller

base = make_controller("adaptive-lab")
keys = (
    [("eta", i) for i in range(3)]
    + [("K", i) for i in range(3)]
    + [("gamma", i) for i in range(4)]
    + [
        (k, None)
        for k in (
            "theta_star_rate",
            "filter_bandwidth",
            "pitch_horizon",
            "feedforward_rate_limit",
            "min_tilt",
            "pitch_priority",
            "priority_bandwidth",
        )
    ]
)
worst = {}
for key, i in keys:
    for f in (0.9, 1.1):
        v = getattr(base, key)
        nv = v * f if i is None else tuple(x * f if j == i else x for j, x in enumerate(v))
        for pre, name, lqr, lqr_cv in (
            ("realistic", "adaptive-lab", 0.049, 1133.0),
            ("quanser-nominal", "adaptive-lab-quanser", 0.198, 491.1),
        ):
            r = lab_row(pre, make_controller(name, **{key: nv}))
            cv = r["control_variation"] / lqr_cv
            ok = r["kept"] and r["sigma_e"] <= lqr and r["ratio"] <= 2 and cv <= 2
            worst[f"{pre} variation/lqr"] = max(worst.get(f"{pre} variation/lqr", 0), cv)
            tag = f"{key}[{i}]x{f}" if i is not None else f"{key}x{f}"
            worst[pre] = max(worst.get(pre, 0), r["sigma_e"])
            if not ok:
                print("FAIL", tag, pre, r["kept"], r["sigma_e"], r["ratio"])
print("worst σ_e", worst)
