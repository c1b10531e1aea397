"""What run i of a sweep is: its seed, its sampled values and the scenario they make.

Everything here is a pure function of (spec, run index): run i is grid point i % points and
Monte Carlo draw r = i // points (so neither depends on ``runs``: more draws only add runs
after the existing ones). Draw r takes its words from
``numpy.random.SeedSequence(spec.seed, spawn_key=(r,)).generate_state``: the first is the
run's seed (63 bits, for the random parts of a run), the next one per [vary] variable, mapped
to a uniform in (0, 1) and then through the variable's distribution. So a run's values never
depend on chunking, workers or backend, and every grid point meets the same draws (common
random numbers: differences across a map come from the grid, not from the noise).
"""

from __future__ import annotations

import dataclasses
import numbers
from dataclasses import dataclass
from typing import cast

import numpy as np

from ..errors import ConfigError
from ..scenario import Scenario
from ..scenario.paths import apply, apply_scenario, change_tree, value_at
from ..sim import checks
from .spec import SweepSpec, grid_values


@dataclass(frozen=True)
class Draws:
    """Runs ``run`` (n,), their grid ``point`` and ``draw`` (n,), ``seed`` (n,) int64 and
    the uniforms (n, number of [vary] variables) in (0, 1)."""

    run: np.ndarray
    point: np.ndarray
    draw: np.ndarray
    seed: np.ndarray
    uniforms: np.ndarray


def draws(spec: SweepSpec, runs) -> Draws:
    """The random words of ``runs`` (indices < spec.total_runs)."""
    listed = runs.tolist() if isinstance(runs, np.ndarray) else runs
    bad = [
        r
        for r in np.atleast_1d(np.asarray(listed, dtype=object)).tolist()
        if isinstance(r, bool)
        or not isinstance(r, numbers.Integral)
        or not 0 <= int(r) < spec.total_runs
    ]
    if bad:
        raise ConfigError(f"run index must be an integer in [0, {spec.total_runs}), got "
                          f"{bad[0]!r}")  # fmt: skip
    run = np.asarray(listed, np.int64).reshape(-1)
    draw, point = np.divmod(run, spec.points)
    m = 1 + len(spec.vary)
    words = np.empty((run.size, m), np.uint64)
    for k, r in enumerate(draw.tolist()):
        words[k] = np.random.SeedSequence(spec.seed, spawn_key=(r,)).generate_state(m, np.uint64)
    seed = (words[:, 0] >> np.uint64(1)).astype(np.int64)
    uniforms = ((words[:, 1:] >> np.uint64(11)).astype(np.float64) + 0.5) * 2.0**-53
    return Draws(run, point, draw, seed, uniforms)


def values(spec: SweepSpec, d: Draws, controller: str | None = None) -> dict[str, np.ndarray]:
    """Per variable path (grid first, then [vary]), its values over the runs of ``d``.

    ``controller`` names whose base value a relative (``percent``) controller variable
    scales; without it, controller variables are left out."""
    out = dict(zip((v.path for v in spec.grid), grid_values(spec, d.point), strict=True))
    ctrl = spec.controller(controller) if controller else None
    for j, v in enumerate(spec.vary):
        if v.steps[0] == "controller":
            if ctrl is None:
                continue
            base = value_at(ctrl, v.steps[1:], v.path, ("controller",))
        else:
            base = value_at(spec.base, v.steps, v.path) if v.kind == "percent" else 0.0
        out[v.path] = v.transform(d.uniforms[:, j], base)
    if controller is None:
        out = {p: a for p, a in out.items() if not p.startswith("controller")}
    return out


def _items(spec: SweepSpec, vals: dict[str, np.ndarray], k: int, controller: bool) -> list:
    by_path = {v.path: v for v in spec.variables}
    return [
        (by_path[p].steps[1:] if controller else by_path[p].steps, float(a[k]))
        for p, a in vals.items()
        if (by_path[p].steps[0] == "controller") == controller
    ]


def build_scenarios(spec: SweepSpec, vals: dict[str, np.ndarray], n: int) -> list[Scenario | str]:
    """Per run (``n`` of them), the base scenario with the run's non-controller values (its
    controller is the base's), or the ConfigError message when the values are invalid; a
    sweep of controller gains only has no such values: the base scenario ``n`` times."""
    out: list = []
    for k in range(n):
        try:
            scenario = apply_scenario(spec.base, _items(spec, vals, k, controller=False))
            checks.plant_values(scenario.plant)  # a draw the plant cannot represent
            out.append(scenario)
        except ConfigError as exc:
            out.append(str(exc))
    return out


def build_controllers(spec: SweepSpec, name: str, vals: dict[str, np.ndarray], n: int) -> list:
    """Per run, controller ``name`` with the run's controller values (or the error message)."""
    base = spec.controller(name)
    if not any(v.steps[0] == "controller" for v in spec.variables):
        return [base] * n
    out: list = []
    for k in range(n):
        try:
            out.append(apply(base, change_tree(_items(spec, vals, k, controller=True))))
        except ConfigError as exc:
            out.append(str(exc))
    return out


def run_scenario(spec: SweepSpec, run: int, controller: str) -> Scenario:
    """The single scenario of row (``run``, ``controller``): exactly what the sweep ran."""
    if controller not in spec.controllers:
        raise ConfigError(f"controller {controller!r} is not in the sweep; valid: "
                          f"{list(spec.controllers)}")  # fmt: skip
    d = draws(spec, [run])
    vals = values(spec, d, controller)
    scenario = build_scenarios(spec, vals, 1)[0]
    ctrl = build_controllers(spec, controller, vals, 1)[0]
    for built in (scenario, ctrl):
        if isinstance(built, str):
            raise ConfigError(f"run {run} has invalid values ({built}); it was not simulated")
    return dataclasses.replace(
        cast(Scenario, scenario),  # not an error message: checked above
        name=f"{spec.name}-run{run}-{controller}",
        controller=ctrl,
        seed=int(d.seed[0]),
        description=f"run {run} of sweep {spec.name!r} (seed {spec.seed}), {controller}",
    )
