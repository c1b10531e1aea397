"""adaptive-lab tuned from a neutral start over the lab draws, by ``heli3dof tune``.

    python tools/search_adaptive_lab.py [--trials 150] [--runs 100] [--out DIR]

This replaces the hand search that chose adaptive-lab's gains (a random walk of
multiplicative perturbations against the lab presets' σ_e and the lost fraction of the
first 40 draws of examples/sweep-lab.toml, made at commit 64e4232). Here the same six
numbers are searched by CMA-ES over ``NEUTRAL``: decade-wide log ranges around round
numbers that know nothing of the hand-tuned values, starting from their centre
(``start="center"``, no trial at the preset), the objective the mean cost over the sweep's
draws (σ_e, a lost run at the penalty), and the winner checked on held-out draws of
another seed. It is exactly

    heli3dof tune adaptive-lab --over examples/sweep-lab.toml --space SPACE.toml \\
        --start center --trials 150 --runs 100 --out tunes/adaptive-lab-neutral

with SPACE.toml the [space] table below (written to OUT/space.toml). docs/tune.md gives
the result beside the hand-tuned preset.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).parents[1]

#: Decade-wide ranges around round numbers (log-uniform), for the hand search's six fields.
NEUTRAL = {
    "eta[0]": [0.3, 30.0],
    "eta[1]": [0.3, 30.0],
    "eta[2]": [0.3, 30.0],
    "K[0]": [1.0, 100.0],
    "K[1]": [1.0, 100.0],
    "K[2]": [1.0, 100.0],
    "theta_star_rate": [0.3, 30.0],
    "filter_bandwidth": [10.0, 1000.0],
    "pitch_horizon": [0.001, 0.1],
    "feedforward_rate_limit": [0.3, 30.0],
}


def space_toml() -> str:
    lines = ["# adaptive-lab's neutral search space (tools/search_adaptive_lab.py)", "[space]"]
    lines += [f'"{k}" = {{ log-uniform = [{lo!r}, {hi!r}] }}' for k, (lo, hi) in NEUTRAL.items()]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    from heli3dof.cli import main as cli
    from heli3dof.io import atomic_write

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=150)
    ap.add_argument("--runs", type=int, default=100)
    ap.add_argument("--holdout-runs", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="tunes/adaptive-lab-neutral")
    args = ap.parse_args(argv)
    space = Path(args.out) / "space.toml"
    with atomic_write(space) as fh:
        fh.write(space_toml())
    return cli([
        "tune", "adaptive-lab", "--over", str(ROOT / "examples" / "sweep-lab.toml"),
        "--space", str(space), "--start", "center", "--trials", str(args.trials),
        "--runs", str(args.runs), "--holdout-runs", str(args.holdout_runs),
        "--seed", str(args.seed), "--out", args.out, "--json",
    ])  # fmt: skip


if __name__ == "__main__":
    sys.exit(main())
