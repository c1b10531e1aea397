"""Simulate closed loops: ``simulate`` (one run, any controller) and ``simulate_batch``
(N runs of a compiled controller in parallel), on the compiled loop of ``kernels`` or, for a
batch, the lane kernel of ``lanes`` (blocks of runs with the plant in SIMD lanes). Compiled
are the built-in controllers and own ones with a ``compiled(dt)`` step (``controllers.own``).

Controllers written in plain Python run in ``kernels.python_loop``, made of the same
compiled pieces; with ``NUMBA_DISABLE_JIT=1`` the compiled loop runs as plain Python,
bit-identical.
"""

from __future__ import annotations

import dataclasses
import math
import threading
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..compiling import deferred_interrupt
from ..controllers.base import Guarded, check_controller
from ..controllers.dispatch import check_kind
from ..controllers.own import kernel_of, runs_compiled
from ..errors import ConfigError
from ..jit import prune_stale_caches
from ..model.disturbances import Disturbances
from ..model.extensions import PlantExtensions
from ..model.params import HeliParams
from ..model.references import Reference
from ..model.sensors import Sensors
from ..validate import choice, integer, number
from . import checks, kernels, lanes
from .chunks import run_chunks
from .kernels import (
    AUX_NAMES,
    AUX_SIZE,
    LIMITS,
    BatchTables,
    Control,
    Disturbance,
    PlantArgs,
    Record,
    Sensing,
    Timing,
)
from .result import BatchResult, RunInfo, SimResult
from .status import Status


@dataclass(frozen=True)
class Limits:
    """When a run has lost control (it then stops, with success = False, when and why).

    max_roll, max_pitch: bounds on |ε|, |θ| [rad]; max_rate: on every |rate| [rad/s];
    max_error: on every tracking error |e_ε|, |e_ψ|, |e_θ| of the true state [rad], e_θ
    against the controller's θ*; max_stop_time: how long the arm may rest on a joint stop
    [s]. Beyond |θ| = π/2 the rotors push the arm down (cos θ < 0) and at |ε| = π/2 Eq. 5
    is singular (cos ε = 0), so the defaults end the run there; an error beyond π/2 rad, or
    an arm held by a stop for a second, is a run that no longer tracks (the 1 rad jumps of
    Sec. 4.2.2 stay inside). Any limit may be inf (off).
    """

    max_roll: float = 0.5 * math.pi
    max_pitch: float = 0.5 * math.pi
    max_rate: float = 50.0
    max_error: float = 0.5 * math.pi
    max_stop_time: float = 1.0

    def __post_init__(self):
        for f in dataclasses.fields(self):
            value = number(getattr(self, f.name), f"limits.{f.name}", positive=True,
                           allow_inf=True)  # fmt: skip
            object.__setattr__(self, f.name, value)

    def stop_samples(self, dt: float) -> float:
        """Samples on a stop that end a run (the stop time rounded to the sample grid)."""
        if math.isinf(self.max_stop_time):
            return math.inf
        return max(1, round(self.max_stop_time / dt))

    def vector(self, dt: float) -> np.ndarray:
        return LIMITS.pack(
            max_roll=self.max_roll, max_pitch=self.max_pitch, max_rate=self.max_rate,
            max_error=self.max_error, stop_samples=self.stop_samples(dt),
        )  # fmt: skip

    def describe(self, status, samples: int, dt: float) -> str:
        """The message of a run that ended with ``status`` after ``samples`` samples."""
        stop_time = self.stop_samples(dt) * dt
        return Status(status).describe(samples * dt, self.max_error, stop_time)


class _ReferenceTables:
    """``reference.sample`` tables by (reference, n, dt), read-only, the least recently used
    dropped past ``max_bytes``: a tuner's trials run the same draws again and again (a sweep
    never repeats one, so its tables pass through)."""

    def __init__(self, max_bytes: int):
        self.max_bytes, self.bytes = max_bytes, 0
        self.tables: OrderedDict[tuple, np.ndarray] = OrderedDict()
        self.lock = threading.Lock()  # sweeps call the engine from several threads

    def get(self, reference: Reference, n: int, dt: float) -> np.ndarray:
        key = (reference, n, dt)  # TypeError: an unhashable reference
        with self.lock:
            table = self.tables.get(key)
            if table is not None:
                self.tables.move_to_end(key)
                return table
        table = reference.sample(np.arange(n) * dt)
        table.flags.writeable = False
        with self.lock:
            if table.nbytes <= self.max_bytes and key not in self.tables:
                self.tables[key] = table
                self.bytes += table.nbytes
                while self.bytes > self.max_bytes:
                    self.bytes -= self.tables.popitem(last=False)[1].nbytes
        return table


_TABLES = _ReferenceTables(64 * 2**20)


def _reference_table(reference: Reference, n: int, dt: float) -> np.ndarray:
    """``reference.sample`` at the samples k·dt, k < n (memoised, read-only)."""
    try:
        return _TABLES.get(reference, n, dt)
    except TypeError:  # an unhashable user reference: sample it every time
        return reference.sample(np.arange(n) * dt)


def _check_x0(x0, runs: int | None = None) -> np.ndarray:
    """Initial states as floats: (6,), or (runs, 6) when ``runs`` is given (broadcast)."""
    x0 = np.asarray(x0, float)
    shape = (6,) if runs is None else (runs, 6)
    try:
        x0 = np.broadcast_to(x0, shape).copy()
    except ValueError:
        raise ConfigError(
            f"x0 must have shape {shape} [ε, ψ, θ, ε̇, ψ̇, θ̇], got {x0.shape}"
        ) from None
    if not np.all(np.isfinite(x0)):
        raise ConfigError("x0 must be finite")
    return x0


def simulate(
    plant: HeliParams,
    controller,
    reference: Reference,
    *,
    duration: float,
    fs: float = 100.0,
    substeps: int = 10,
    x0=(0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    disturbances: Disturbances = Disturbances(),
    limits: Limits = Limits(),
    extensions: PlantExtensions = PlantExtensions(),
    sensors: Sensors = Sensors(),
    seed: int = 0,
    python: bool = False,
    name: str = "",
) -> SimResult:
    """Simulate one closed loop and return its ``SimResult``.

    ``extensions`` and ``sensors`` add what a lab helicopter has (off by default: the paper's
    ideal plant and full-state feedback); ``seed`` draws the sensor noise. Built-in
    controllers and own ones with a ``compiled(dt)`` step (checked against their Python
    step, ``controllers.own``) run in the compiled loop unless ``python`` is true (then
    their Python ``step`` runs); any other object
    following the controller protocol runs in the same loop as plain Python. ``name``
    labels the run (its scenario) in ``SimResult.info``.
    """
    check_controller(controller)
    n, substeps = checks.samples(duration, fs), checks.substeps(substeps)
    checks.run_inputs(duration, fs, n, substeps, reference, disturbances, extensions, sensors,
                      plant)  # fmt: skip
    columns = 6 + 2 + len(controller.signal_names) + AUX_SIZE + 6 + 3
    # the series, and as much again for the copies that metrics, tables and CSVs make
    checks.work(1, n, substeps, 8.0 * (2 * n * columns + 6 * (sensors.delay + 1)))
    dt = 1.0 / fs
    x0 = _check_x0(x0)
    seed = integer(seed, "seed")
    prune_stale_caches()
    t = np.arange(n) * dt
    with np.errstate(all="ignore"):  # an overflow is refused by name just below
        ref = _reference_table(reference, n, dt).copy()
    checks.reference_table(ref, reference)
    record = Record(
        np.zeros((n, 6)),
        np.zeros((n, 2)),
        np.zeros((n, len(controller.signal_names))),
        np.zeros((n, AUX_SIZE)),
    )
    args = (
        PlantArgs(plant.vector(), extensions.vector()), x0, ref,
        Disturbance(*disturbances.encode(dt)),
        Sensing(sensors.vector(dt), sensors.noise(n, seed)),
        Timing(dt, substeps, limits.vector(dt)), record,
    )  # fmt: skip
    if runs_compiled(controller) and not python:
        kind, cp, cs = kernel_of(controller, dt)
        control = Control(check_kind(kind), cp, cs.copy())
        with deferred_interrupt():  # a Ctrl-C inside the kernel would crash numba's boxing
            status, k_end = kernels.loop_for(control.kind, extensions.active)(
                args[0], control, *args[1:]
            )
    else:
        status, k_end = kernels.python_loop(Guarded(controller), *args)
    status = Status(status)
    signals = {name: record.signals[:k_end, i] for i, name in enumerate(controller.signal_names)}
    if extensions.active or sensors.active:
        signals |= {name: record.aux[:k_end, i] for i, name in enumerate(AUX_NAMES)}
    return SimResult(
        t=t[:k_end],
        x=record.x[:k_end],
        ref=ref[:k_end],
        u=record.u[:k_end],
        signals=signals,
        success=status is Status.COMPLETED,
        message=limits.describe(status, k_end, dt),
        t_fail=None if status is Status.COMPLETED else k_end * dt,
        dt=dt,
        info=RunInfo(
            scenario=name, controller=controller, plant=plant, reference=reference,
            duration=float(duration), fs=float(fs), substeps=substeps, x0=tuple(x0.tolist()),
            disturbances=disturbances, extensions=extensions, sensors=sensors, seed=seed,
        ),
    )  # fmt: skip


def _per_run(value, is_one, runs: int, what: str) -> list:
    """``value`` as a list of one (shared) or ``runs`` items, each accepted by ``is_one``."""
    items = [value] if is_one(value) else list(value) if isinstance(value, list | tuple) else []
    if len(items) not in (1, runs) or not all(map(is_one, items)):
        raise ConfigError(f"{what} must be one {what} or a sequence of {runs} (one per plant)")
    return items


def _is_reference(value) -> bool:
    return hasattr(value, "sample")


def _is_disturbances(value) -> bool:
    return isinstance(value, Disturbances)


def _is_extensions(value) -> bool:
    return isinstance(value, PlantExtensions)


def _is_sensors(value) -> bool:
    return isinstance(value, Sensors)


def _stack_tables(tables: list[np.ndarray], pad_row) -> np.ndarray:
    """(D, rows, width) from D tables of varying rows, padded with an inactive ``pad_row``."""
    rows = max(1, max(t.shape[0] for t in tables))
    out = np.tile(np.asarray(pad_row, float), (len(tables), rows, 1))
    for i, t in enumerate(tables):
        out[i, : t.shape[0]] = t
    return out


def _encode_disturbances(items: list[Disturbances], dt: float):
    """Per-run disturbance tables (D, rows, ·); padding rows never act (sample −1, or a
    window starting at infinity)."""
    encoded = [d.encode(dt) for d in items]
    never_jump, never_window = (-1.0, 0.0, 0.0), (math.inf, math.inf, 0.0, 0.0)
    return (
        _stack_tables([e[0] for e in encoded], never_jump),
        _stack_tables([e[1] for e in encoded], never_window),
        _stack_tables([e[2] for e in encoded], never_window),
    )


#: ``simulate_batch`` methods: the lane kernel (``sim.lanes``) or the single-run loop.
METHODS = ("lanes", "scalar")


def _subset(items: list, index: list[int]) -> list:
    """The items of a per-run list (one shared, or one per run) for the runs in ``index``."""
    return items if len(items) == 1 else [items[i] for i in index]


def _split_batch(controller, args, extended, kw) -> BatchResult:
    """``simulate_batch`` of the ideal-plant runs and of the extended-plant ones as two lane
    batches (a block of lanes integrates one model), merged back in run order."""
    N = len(args["plants"])
    parts = []
    for part in (False, True):
        index = [i for i in range(N) if extended[i] == part]
        sub = {
            "plants": [args["plants"][i] for i in index],
            "x0": args["x0"][index],
            "reference": _subset(args["reference"], index),
            "disturbances": _subset(args["disturbances"], index),
            "extensions": _subset(args["extensions"], index),
            "sensors": _subset(args["sensors"], index),
            "seeds": [args["seeds"][i] for i in index],
            "controllers": None if args["controllers"] is None
            else [list(args["controllers"])[i] for i in index],
        }  # fmt: skip
        parts.append((index, simulate_batch(controller=controller, **sub, **kw, method="lanes")))
    first = parts[0][1]
    merged: dict[str, Any] = {}
    for name in ("status", "samples", "metrics", "x", "u", "signals", "aux"):
        if getattr(first, name) is None:
            merged[name] = None
            continue
        out = np.empty((N, *getattr(first, name).shape[1:]), getattr(first, name).dtype)
        for index, batch in parts:
            out[index] = getattr(batch, name)
        merged[name] = out
    return BatchResult(dt=first.dt, limits=first.limits, **merged)


def simulate_batch(
    plants,
    controller,
    reference,
    *,
    duration: float,
    fs: float = 100.0,
    substeps: int = 10,
    x0=None,
    disturbances=Disturbances(),
    limits: Limits = Limits(),
    extensions=PlantExtensions(),
    sensors=Sensors(),
    seeds=None,
    controllers=None,
    keep_series: bool = False,
    parallel: bool = True,
    method: str = "lanes",
) -> BatchResult:
    """Run N closed loops in parallel (``numba.get_num_threads()`` threads, ``sim.chunks``),
    one per plant in ``plants``.

    ``x0`` is (6,) or (N, 6); ``reference``, ``disturbances``, ``extensions`` and
    ``sensors`` are one shared object or a sequence of N; ``seeds`` (N integers, default
    all 0) draw each run's sensor noise as ``simulate(seed=...)`` does; ``controllers``
    optionally gives one configuration of the same controller type per run (e.g. swept
    gains) instead of the shared ``controller``. Each run is exactly the single-run loop of
    ``simulate``. ``parallel=False`` runs them on one thread (same results, same compiled
    kernel).

    ``method``: "lanes" (default) runs blocks of ``lanes.LANES`` runs with the plant (and the
    adaptive controller) in SIMD lanes (``sim.lanes``); "scalar" runs each run in the
    single-run loop of ``kernels``. The lanes cover the ideal and the extended plant (rotor
    lag, friction, stops, motor limits, gyroscopic terms: per-run ``extensions``) with any
    sensors and every built-in controller; a batch that mixes runs with and without active
    extensions runs as two lane batches, merged back in the order of ``plants``. Both methods
    give the same results bit for bit.
    """
    choice(method, "simulate_batch method", METHODS)
    if controllers is not None:
        controllers = list(controllers)
    probe = controllers[0] if controller is None and controllers else controller
    if not runs_compiled(probe):
        check_controller(probe)
        raise ConfigError(
            f"simulate_batch runs compiled controllers (built-in, or with a compiled(dt) step); "
            f"{probe.name!r} is a plain-Python controller: run it with simulate(), one run at a "
            f"time, or in a sweep (heli3dof.sweep), which does that for it"
        )
    n, substeps = checks.samples(duration, fs), checks.substeps(substeps)
    dt = 1.0 / fs
    prune_stale_caches()
    plants = list(plants)
    N = len(plants)
    if N == 0:
        raise ConfigError("simulate_batch needs at least one plant")
    X0 = _check_x0(np.zeros(6) if x0 is None else x0, N)
    configs = [controller] * N if controllers is None else list(controllers)
    if len(configs) != N or len({type(c) for c in configs}) != 1:
        raise ConfigError("controllers must be one configuration per plant, all of one type")
    references = _per_run(reference, _is_reference, N, "reference")
    disturbances = _per_run(disturbances, _is_disturbances, N, "disturbances")
    extensions = _per_run(extensions, _is_extensions, N, "extensions")
    sensors = _per_run(sensors, _is_sensors, N, "sensors")
    if seeds is None:
        seeds = [0] * N
    elif not isinstance(seeds, list | tuple | np.ndarray):
        raise ConfigError(f"seeds must be a sequence of {N} integers, got {seeds!r}")
    seeds = [integer(s, f"seeds[{i}]") for i, s in enumerate(seeds)]
    if len(seeds) != N:
        raise ConfigError(f"seeds must be {N} integers (one per plant), got {len(seeds)}")
    extended = [extensions[i % len(extensions)].active for i in range(N)]
    if method == "lanes" and 0 < sum(extended) < N:
        kw = dict(duration=duration, fs=fs, substeps=substeps, limits=limits,
                  keep_series=keep_series, parallel=parallel)  # fmt: skip
        args = dict(plants=plants, x0=X0, reference=references, disturbances=disturbances,
                    extensions=extensions, sensors=sensors, seeds=seeds,
                    controllers=controllers)  # fmt: skip
        return _split_batch(controller, args, extended, kw)
    shared = controllers is None  # one kernel for all (LQR's is a Riccati solve)
    per_run_kernels = (
        [kernel_of(controller, dt)] * N if shared else [kernel_of(c, dt) for c in configs]
    )
    kind = check_kind(per_run_kernels[0][0])
    CP = np.array([k[1] for k in per_run_kernels])
    CS = np.array([k[2] for k in per_run_kernels])
    for i, plant in enumerate(plants):
        checks.run_inputs(
            duration, fs, n, substeps, references[i % len(references)],
            disturbances[i % len(disturbances)], extensions[i % len(extensions)],
            sensors[i % len(sensors)], plant,
        )  # fmt: skip
    n_sig = len(configs[0].signal_names)
    noisy = any(any(s.noise_std) for s in sensors)
    per_run = (6 * n if len(references) > 1 else 0) + (3 * n if noisy else 0)
    per_run += (6 + 2 + n_sig + AUX_SIZE) * n if keep_series else 0
    per_run += 6 * (1 + max(s.delay for s in sensors))
    checks.work(N, n, substeps, 8.0 * per_run)
    P = np.array([p.vector() for p in plants], float)
    with np.errstate(all="ignore"):
        refs = np.array([_reference_table(r, n, dt) for r in references])
    for r, table in zip(references, refs, strict=True):
        checks.reference_table(table, r)
    jumps, torques, offsets = _encode_disturbances(disturbances, dt)
    ext = np.array([e.vector() for e in extensions])
    sens = np.array([s.vector(dt) for s in sensors])
    noise = (
        np.array([np.broadcast_to(sensors[i % len(sensors)].noise(n, seeds[i]), (n, 3))
                  for i in range(N)])  # fmt: skip
        if noisy else np.zeros((1, 1, 3))
    )  # fmt: skip
    shape = (N, n) if keep_series else (0, 0)
    series = Record(np.zeros((*shape, 6)), np.zeros((*shape, 2)),
                    np.zeros((*shape, n_sig if keep_series else 0)),
                    np.zeros((*shape, AUX_SIZE if keep_series else 0)))  # fmt: skip
    tables = BatchTables(
        plants=P, extensions=ext, x0=X0, control_params=CP, control_state=CS, references=refs,
        jumps=jumps, torques=torques, offsets=offsets, sensors=sens, noise=noise,
    )  # fmt: skip
    module, per_chunk = (lanes, lanes.LANES) if method == "lanes" else (kernels, 1)
    batch = module.batch_for(kind, any(e.active for e in extensions))
    inputs = (tables, Timing(dt, substeps, limits.vector(dt)), n_sig, series)
    with deferred_interrupt():  # a Ctrl-C inside the kernel would crash numba's boxing
        status, samples, metrics = run_chunks(batch, N, per_chunk, inputs, parallel)
    kept = series if keep_series else (None, None, None, None)
    return BatchResult(status, samples, metrics, dt, limits, *kept)
