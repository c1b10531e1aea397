"""One chunk of a sweep: runs [start, stop) for every controller, through the batch engine.

``run_chunk`` is pure (its rows depend only on the spec and the run range) and holds at most
one chunk of scenarios at a time, no time series; it is what a Dask task runs. A user
controller (``module:Class``) with a ``compiled(dt)`` step runs in the batch engine as a
built-in does; one without runs its rows one by one through
``Scenario.run`` (the engine's Python loop); its metrics are the same compiled function's.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, cast

import numpy as np

from ..analysis.rows import batch_columns
from ..controllers.own import kernel_of, runs_compiled
from ..sim.engine import simulate_batch
from ..sim.metric_kernels import METRIC_NAMES
from .sampling import build_controllers, build_scenarios, draws, values
from .spec import SweepSpec

if TYPE_CHECKING:
    from ..scenario import Scenario

#: Columns of every row, before and after the swept values.
HEAD = ("run", "controller", "seed")
TAIL = ("success", "message", "t_fail", "sigma_e", "sigma_c", *METRIC_NAMES)


class _SharedKernel:
    """A controller whose ``kernel(dt)`` is computed once: a batch with per-run gains asks
    every run's controller, and runs that share a configuration share this wrapper (for LQR
    a kernel is a Riccati solve, ~1 ms)."""

    def __init__(self, controller):
        self.controller = controller
        self.name = controller.name
        self.signal_names = controller.signal_names
        self._kernels: dict = {}

    def kernel(self, dt: float):
        if dt not in self._kernels:
            self._kernels[dt] = kernel_of(self.controller, dt)
        return self._kernels[dt]


def columns(spec: SweepSpec) -> list[str]:
    """Column names of the rows, in order."""
    grid = ("point", "draw") if spec.grid else ()
    return [*HEAD, *grid, *(v.path for v in spec.variables), *TAIL]


def _varied(spec: SweepSpec, root: str) -> bool:
    return any(v.steps[0] == root for v in spec.variables)


def _engine_options(spec: SweepSpec, runs: list, seeds: np.ndarray) -> dict:
    """The run seeds, and the sensors and plant extensions: per run when swept."""

    def per_run(root: str):
        return [getattr(r, root) for r in runs] if _varied(spec, root) else getattr(spec.base, root)

    return {"seeds": seeds.tolist(), "sensors": per_run("sensors"),
            "extensions": per_run("extensions")}  # fmt: skip


@dataclass
class Prepared:
    """A chunk ready for the engine: the row columns known before running (``out``), the
    rows' messages so far and, per controller, (rows, ``simulate_batch`` arguments)."""

    out: dict
    message: np.ndarray
    batches: list = field(default_factory=list)


#: Bytes of per-run tables (references, sensor noise) one engine call may hold.
TABLE_BUDGET = 64 * 2**20


def _batch_size(spec: SweepSpec) -> int:
    """Runs per engine call: all of a chunk, unless per-run tables (a swept reference, sensor
    noise) would exceed TABLE_BUDGET."""
    base = spec.base
    samples = int(round(base.duration * base.fs)) + 1
    width = 6 if _varied(spec, "reference") else 0
    if any(base.sensors.noise_std) or _varied(spec, "sensors"):
        width += 3
    return spec.chunk_size if width == 0 else max(1, TABLE_BUDGET // (8 * width * samples))


def _batch_args(spec: SweepSpec, scenarios: list, ctrls: list, group: list, d) -> dict:
    """``simulate_batch`` arguments for the runs ``group`` (indices into the chunk)."""
    base = spec.base
    runs = [scenarios[k] for k in group]
    memo: dict = {}
    per_run = [memo.setdefault(ctrls[k], _SharedKernel(ctrls[k])) for k in group]
    return dict(
        plants=[s.plant for s in runs],
        controller=per_run[0],
        reference=[s.reference for s in runs] if _varied(spec, "reference") else base.reference,
        duration=base.duration, fs=base.fs, substeps=base.substeps,
        x0=np.array([s.x0 for s in runs]),
        disturbances=(
            [s.disturbances for s in runs] if _varied(spec, "disturbances")
            else base.disturbances
        ),
        limits=base.limits,
        controllers=per_run if len(memo) > 1 else None,
        keep_series=False, **_engine_options(spec, runs, d.seed[group]),
    )  # fmt: skip


def prepare_chunk(spec: SweepSpec, start: int, stop: int) -> Prepared:
    """Draw and build runs [start, stop) for every controller (plain Python, no engine)."""
    d = draws(spec, np.arange(start, stop))
    n, m = d.run.size, len(spec.controllers)
    scenarios = build_scenarios(spec, values(spec, d), n)
    out: dict = {c: None for c in columns(spec)}
    out["run"] = np.repeat(d.run, m)
    out["controller"] = np.tile(np.array(spec.controllers, dtype=object), n)
    out["seed"] = np.repeat(d.seed, m)
    if spec.grid:
        out["point"], out["draw"] = np.repeat(d.point, m), np.repeat(d.draw, m)
    prepared = Prepared(out, np.empty(n * m, dtype=object))
    for j, name in enumerate(spec.controllers):
        vals = values(spec, d, name)
        for path in (v.path for v in spec.variables):
            if out[path] is None:
                out[path] = np.empty(n * m)
            out[path][j::m] = vals[path]
        ctrls = build_controllers(spec, name, vals, n)
        ok = []
        for k in range(n):
            bad = next((b for b in (scenarios[k], ctrls[k]) if isinstance(b, str)), None)
            if bad is None:
                ok.append(k)
            else:
                prepared.message[k * m + j] = f"invalid sample: {bad}"
        if not ok:
            continue
        if not runs_compiled(ctrls[ok[0]]):  # a plain-Python controller: the Python loop
            built = [cast("Scenario", scenarios[k]) for k in ok]  # ok: no error message
            runs = [
                dataclasses.replace(s, controller=ctrls[k], seed=int(d.seed[k]))
                for s, k in zip(built, ok, strict=True)
            ]
            prepared.batches.append((np.asarray(ok) * m + j, {"python": runs}))
            continue
        step = _batch_size(spec)
        for group in (ok[i : i + step] for i in range(0, len(ok), step)):
            prepared.batches.append(
                (np.asarray(group) * m + j, _batch_args(spec, scenarios, ctrls, group, d))
            )
    return prepared


def execute_chunk(prepared: Prepared, parallel: bool = True) -> dict:
    """Run a prepared chunk through the batch engine and return its rows as {column: array}
    (the columns of ``analysis.rows.batch_columns``; invalid samples keep their message)."""
    out, total = prepared.out, prepared.message.size
    rows = {"success": np.zeros(total, bool), "message": prepared.message}
    rows |= {name: np.full(total, np.nan) for name in TAIL if name not in rows}
    for which, kwargs in prepared.batches:
        columns = (
            _python_columns(kwargs["python"])
            if "python" in kwargs
            else batch_columns(simulate_batch(**kwargs, parallel=parallel))
        )
        for name, column in columns.items():
            rows[name][which] = column
    return out | rows


def _python_columns(runs: list) -> dict[str, np.ndarray]:
    """``batch_columns`` of scenarios run one by one (a user controller)."""
    from ..analysis.rows import result_row

    results = [s.run() for s in runs]
    metrics = [result_row(r) for r in results]  # a NaN σ_e is never a success
    return {
        "success": np.array([m["success"] for m in metrics], bool),
        "message": np.array([m["message"] for m in metrics], dtype=object),
        "t_fail": np.array([np.nan if r.t_fail is None else r.t_fail for r in results]),
        **{k: np.array([m[k] for m in metrics]) for k in ("sigma_e", "sigma_c", *METRIC_NAMES)},
    }


def run_chunk(spec: SweepSpec, start: int, stop: int, parallel: bool = True) -> dict:
    """Rows of runs [start, stop) × spec.controllers, run-major, as {column: array}.

    Runs whose values the scenario classes reject are rows with success = False and the
    reason; lost-control runs are rows with the engine's message."""
    return execute_chunk(prepare_chunk(spec, start, stop), parallel)
