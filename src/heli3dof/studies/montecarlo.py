"""Monte Carlo robustness: one scenario under many plants and initial errors, per controller.

Plants draw every mass, length and inertia of ``HeliParams`` independently and uniformly
within ±``spread`` of its nominal value (g stays); initial angle errors are uniform within
±``max_error`` rad. It is a sweep (``sweep``): run i's values come from
``SeedSequence(seed, spawn_key=(i,))`` and are shared by all controllers, so they meet the
same plants, and ``heli3dof sweep --export-run`` style reruns of a row are exact.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..controllers import make_controller
from ..scenario import Scenario
from ..scenario.paths import parse_path
from ..sweep.chunk import run_chunk
from ..sweep.spec import SweepSpec, Variable

UNCERTAIN = ("M_h", "M_w", "L_a", "L_w", "L_h", "J_eps", "J_psi", "J_theta")
#: The robustness batch of the report: these controllers on the MC_PRESET preset, MC_RUNS
#: draws from MC_SEED.
MC_CONTROLLERS = ("adaptive", "adaptive-robust", "pid", "smc-boundary", "lqr")
MC_SEED = 20261214
MC_RUNS = 500
MC_PRESET = "nominal"


def spec(
    scenario: Scenario,
    controllers,
    *,
    runs: int,
    seed: int,
    spread: float = 0.5,
    max_error: float = 0.25,
) -> SweepSpec:
    """The Monte Carlo as a sweep: every field of UNCERTAIN within ±``spread`` (a ``percent``
    variable), the initial angles within ±``max_error`` rad (``uniform``), ``runs`` draws
    from the master ``seed``."""
    names = tuple(controllers)
    for name in names:
        make_controller(name)  # unknown names: a ConfigError before anything runs
    vary: list[tuple[str, str, tuple[float, ...]]]
    vary = [(f"plant.{k}", "percent", (100.0 * spread,)) for k in UNCERTAIN]
    vary += [(f"x0[{i}]", "uniform", (-max_error, max_error)) for i in range(3)]
    return SweepSpec(
        name=f"monte-carlo-{scenario.name}", base=scenario, controllers=names,
        vary=tuple(Variable(path, parse_path(path), kind, p) for path, kind, p in vary),
        grid=(), runs=runs, seed=seed, chunk_size=runs,
    )  # fmt: skip


@dataclass(frozen=True)
class MonteCarlo:
    """A Monte Carlo's sweep spec and its rows (run-major, every controller per run; the
    columns of ``sweep.chunk.columns``). The controllers meet the same plants and x0."""

    spec: SweepSpec
    rows: dict

    def column(self, name: str, controller: str) -> np.ndarray:
        """Column ``name`` over the runs of ``controller``."""
        return self.rows[name][self.rows["controller"] == controller]

    def summary(self, quantiles=(0.5, 0.9, 0.99)) -> list[dict]:
        """Per controller: success rate and σ_e quantiles over the runs that kept control."""
        rows = []
        for name in self.spec.controllers:
            ok = self.column("success", name).astype(bool)
            sigma_e = self.column("sigma_e", name)[ok]
            row = {"controller": name, "runs": ok.size, "success_rate": float(ok.mean())}
            for q in quantiles:
                row[f"sigma_e_q{round(100 * q)}"] = (
                    float(np.quantile(sigma_e, q)) if sigma_e.size else float("nan")
                )
            rows.append(row)
        return rows


def monte_carlo(
    scenario: Scenario,
    controllers,
    *,
    runs: int = 500,
    seed: int = 0,
    spread: float = 0.5,
    max_error: float = 0.25,
    parallel: bool = True,
) -> MonteCarlo:
    """Run ``scenario`` for each controller (registry names) over ``runs`` random plants and
    initial errors drawn from ``seed`` through the sweep machinery, in memory
    (``parallel``: see ``simulate_batch``)."""
    mc = spec(scenario, controllers, runs=runs, seed=seed, spread=spread, max_error=max_error)
    return MonteCarlo(mc, run_chunk(mc, 0, runs, parallel))


def monte_carlo_rows(runs: int = MC_RUNS, seed: int = MC_SEED) -> list[dict]:
    """``monte_carlo`` of MC_CONTROLLERS on the MC_PRESET preset: the summary rows.

    It runs on one thread (``parallel=False``): ``reproduce`` draws its figures in worker
    processes meanwhile, and the serial lane batch compiles faster than the threaded one.
    """
    from ..scenario import PAPER_PRESETS

    preset = PAPER_PRESETS[MC_PRESET]
    return monte_carlo(preset, list(MC_CONTROLLERS), runs=runs, seed=seed, parallel=False).summary()
