"""The cost of a controller configuration over a fixed set of draws of a sweep file.

``Draws`` prepares runs [0, R·points) of the sweep (its ``[vary]`` and ``[grid]`` on its
base scenario, drawn by index as ``heli3dof sweep`` draws them) once; every evaluation then
runs a candidate on exactly those runs (common random numbers: two candidates differ by
their gains, never by the draws) through the sweep's chunk path, i.e. one
``simulate_batch`` call on lanes for a built-in controller (per-run sensor-noise tables may
split it in a few) or an own controller with a ``compiled(dt)`` step, and the engine's
Python loop, run by run, for a plain-Python one.

Cost of a run: σ_e + w·σ_c (w = ``sigma_c_weight``, 0 by default; Eq. 15) when it keeps
control, by the engine's rule, capped at the penalty; a lost run (or every run of a
configuration its class rejects) costs the ``penalty``. Draws the scenario classes reject
("invalid sample", e.g. a normal's tail) are left out for every candidate alike. The
objective aggregates the costs: ``mean``, ``cvar90`` (the mean of the worst 10 %) or
``worst``.

The default penalty is ``PENALTY_FACTOR`` × the largest cost among the runs the base
configuration keeps on the tuning draws (``FALLBACK_PENALTY`` if it keeps none), so losing
a run is always worse than the worst run the base configuration keeps.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from ..sweep.chunk import Prepared, execute_chunk, prepare_chunk
from ..sweep.spec import SweepSpec

PENALTY_FACTOR = 2.0
FALLBACK_PENALTY = 10.0


def aggregate(costs: np.ndarray, objective: str) -> float:
    """``costs`` (one per run) aggregated by ``objective`` (one of OBJECTIVES)."""
    costs = np.sort(np.asarray(costs, float))
    if costs.size == 0:
        return math.nan
    if objective == "mean":
        return float(costs.mean())
    if objective == "worst":
        return float(costs[-1])
    tail = max(1, int(math.ceil(0.1 * costs.size)))
    return float(costs[-tail:].mean())


def tuning_spec(spec: SweepSpec, name: str, runs: int, seed: int | None = None) -> SweepSpec:
    """``spec`` reduced to controller ``name`` with ``runs`` draws (and master ``seed``);
    a sweep that varies controller numbers is refused (the tuner sets them)."""
    varied = [v.path for v in spec.variables if v.steps[0] == "controller"]
    if varied:
        raise ConfigError(
            f"the sweep varies controller number(s) {varied}; a tuning sweep "
            f"varies the plant and the scenario only (the tuner sets the gains)"
        )
    out = dataclasses.replace(spec, controllers=(name,), seed=spec.seed if seed is None else seed)
    out = out.with_runs(runs)
    return dataclasses.replace(out, chunk_size=out.total_runs)


@dataclass
class Evaluation:
    """One configuration on the draws: per valid run ``success`` and ``sigma_e``, ``sigma_c``
    (NaN where lost), the ``costs``, and ``error`` (the class's message if it rejected the
    configuration, else None)."""

    success: np.ndarray
    sigma_e: np.ndarray
    sigma_c: np.ndarray
    costs: np.ndarray
    error: str | None = None

    @property
    def kept(self) -> float:
        return float(self.success.mean()) if self.success.size else math.nan

    def quantile(self, q: float) -> float:
        """The q-quantile of σ_e over the kept runs (NaN if none)."""
        kept = self.sigma_e[self.success]
        return float(np.quantile(kept, q)) if kept.size else math.nan

    def summary(self) -> dict:
        return {
            "runs": int(self.success.size),
            "kept": self.kept,
            "sigma_e_median": self.quantile(0.5),
            "sigma_e_q90": self.quantile(0.9),
            "sigma_e_q95": self.quantile(0.95),
            "error": self.error,
        }


class Draws:
    """The prepared runs of a tuning spec (``tuning_spec``), evaluated for any configuration
    of its controller. ``parallel``: the engine's threads (``simulate_batch``)."""

    def __init__(self, spec: SweepSpec, parallel: bool = True):
        self.spec = spec
        self.parallel = parallel
        self.prepared = prepare_chunk(spec, 0, spec.total_runs)
        self.valid = np.array([m is None for m in self.prepared.message], bool)

    @property
    def runs(self) -> int:
        return int(self.valid.sum())

    def rows(self, controller) -> dict:
        """The sweep rows of ``controller`` on the prepared runs (ConfigError if its class
        rejects the configuration when the engine asks for its kernel)."""
        batches = []
        for which, kwargs in self.prepared.batches:
            if "python" in kwargs:
                runs = [dataclasses.replace(s, controller=controller) for s in kwargs["python"]]
                batches.append((which, {"python": runs}))
            else:
                batches.append((which, kwargs | {"controller": controller, "controllers": None}))
        prepared = Prepared(self.prepared.out, self.prepared.message.copy(), batches)
        return execute_chunk(prepared, parallel=self.parallel)

    def evaluate(self, controller, *, sigma_c_weight: float, penalty: float) -> Evaluation:
        """The runs' costs for ``controller`` (see the module docstring)."""
        n = self.runs
        try:
            rows = self.rows(controller)
        except ConfigError as exc:
            lost = np.zeros(n, bool)
            nan = np.full(n, math.nan)
            return Evaluation(lost, nan, nan.copy(), np.full(n, penalty), str(exc))
        success = np.asarray(rows["success"], bool)[self.valid]
        sigma_e = np.asarray(rows["sigma_e"], float)[self.valid]
        sigma_c = np.asarray(rows["sigma_c"], float)[self.valid]
        cost = sigma_e + sigma_c_weight * sigma_c
        ok = success & np.isfinite(cost)
        costs = np.where(ok, np.minimum(np.where(ok, cost, 0.0), penalty), penalty)
        return Evaluation(
            ok, np.where(ok, sigma_e, math.nan), np.where(ok, sigma_c, math.nan), costs
        )

    def default_penalty(self, controller, sigma_c_weight: float) -> float:
        """PENALTY_FACTOR × the largest cost among the runs ``controller`` keeps."""
        e = self.evaluate(controller, sigma_c_weight=sigma_c_weight, penalty=math.inf)
        kept = e.costs[e.success]
        return PENALTY_FACTOR * float(kept.max()) if kept.size else FALLBACK_PENALTY
