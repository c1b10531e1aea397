"""The steppable plant: the engine's sampled-data loop with the input supplied from outside.

``kernels.loop`` runs, at each sample k, ``_begin_sample`` (state jumps, joint stops, the
bounds and stop rules, the measurement with offsets), ``sense`` (encoders, noise, delay,
estimated rates), the controller and ``_end_sample`` (the output and tracking-error rules,
the record, RK4 over the sample with the extensions and disturbances). The stepper cuts that
loop where the controller sits:

- ``begin(i, …)`` starts plant i at sample 0 and measures it;
- ``advance(i, u1, u2, theta_star, …)`` holds (u1, u2) [N] over plant i's current sample k
  (θ* [rad] is what the pitch error rule compares θ with; NaN turns that rule off), integrates
  to sample k + 1 and measures there.

Both return a ``status`` code (``COMPLETED``: go on). They call the very compiled pieces of
``kernels.loop``, so a caller that hands ``advance`` a built-in controller's (u1, u2) and θ*
reproduces that closed loop bit for bit.

For plants of the ideal plant (every extension off), ``advance`` also comes in three parts
so that a block of plants integrates together in SIMD lanes (``sim.lanes.integrate``, bit for
bit ``plant.rk4_step``): ``hold`` (the output and tracking-error rules, the record, the held
terms of lane j), one ``integrate`` of the block's ``Lanes``, then ``measure`` (sample k + 1
reached and measured). ``hold``, ``integrate``, ``measure`` equal ``advance`` bit for bit.

Many plants are stepped side by side: ``Plants`` holds their changing state as (N, ·)
arrays and ``Tables`` their inputs, a table of R rows serving plant i from row i % R (one
row: shared). The record ``_end_sample`` writes into is a view with a zero stride along the
samples, so a plant keeps no history (memory O(N), not O(N · samples)). ``SteppablePlant``
is the same for one plant, from a scenario, in plain Python.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.lib.stride_tricks import as_strided

from ..errors import ConfigError
from ..jit import njit
from ..model.extensions import VECTOR as EXTENSIONS
from ..model.extensions import rotor_forces
from ..model.plant import held_terms
from ..model.sensors import ESTIMATOR, sense, sensor_buffers
from . import checks, kernels
from . import lanes as _lanes
from .kernels import _ROTORS, AUX_SIZE, Disturbance, PlantArgs, Record, Timing, _torques
from .status import COMPLETED, Status

#: Width of the record's signal rows: v1, v2, θ*, saturation (``_end_sample`` reads θ*).
SIGNAL_WIDTH = 4
_THETA_STAR = 2
_EXT_ON = EXTENSIONS.at("on")


def _inlined(dispatcher):
    """The loop's compiled piece ``dispatcher`` inlined into its caller (numba's IR inlining;
    no cache of its own): the single-run loop calls these pieces, which keeps its cold compile
    short, while the stepper's callers (the gym's step, compiled once) inline them, so numba
    prunes the reference counting across them (as calls they cost the vector env ≈ 20 %)."""
    return njit(inline="always")(getattr(dispatcher, "py_func", dispatcher))


_begin_sample, _end_sample = _inlined(kernels._begin_sample), _inlined(kernels._end_sample)
_record_sample, _start = _inlined(kernels._record_sample), _inlined(kernels._start)


class Tables(NamedTuple):
    """Inputs of N plants, plant i reading row i % rows of each: plants (R, 7), extensions
    (R, ·), x0 (R, 6), references (R, n, 6), disturbance tables (D, rows, ·) as in
    ``BatchTables``, sensors (R, ·) and noise (R, n | 1, 3)."""

    plants: np.ndarray
    extensions: np.ndarray
    x0: np.ndarray
    references: np.ndarray
    jumps: np.ndarray
    torques: np.ndarray
    offsets: np.ndarray
    sensors: np.ndarray
    noise: np.ndarray


class Plants(NamedTuple):
    """The changing state of N plants: extended state z (N, 8), measurement y (N, 6), torque
    and RK4 scratch, the samples each axis came onto its stop (N, 2), the rate estimators
    (N, ESTIMATOR) and delay lines (N, slots, 6), the current sample k (N,) and the record
    views (N, n, ·) with a zero sample stride."""

    z: np.ndarray
    y: np.ndarray
    tau: np.ndarray
    work: np.ndarray
    since: np.ndarray
    est: np.ndarray
    line: np.ndarray
    k: np.ndarray
    rec_x: np.ndarray
    rec_u: np.ndarray
    rec_signals: np.ndarray
    rec_aux: np.ndarray


def _no_history(rows: int, n: int, width: int) -> np.ndarray:
    """(rows, n, width) zeros whose n samples share one row of memory."""
    base = np.zeros((rows, width))
    return as_strided(base, (rows, n, width), (base.strides[0], 0, base.strides[1]))


def allocate(N: int, n: int, slots: int = 1) -> Plants:
    """State for N plants of n samples, delay lines of ``slots`` ≥ delay + 1 samples (any
    longer line gives the same measurements)."""
    return Plants(
        z=np.zeros((N, 8)), y=np.zeros((N, 6)), tau=np.zeros((N, 3)), work=np.zeros((N, 5, 8)),
        since=np.full((N, 2), -1, np.int64), est=np.zeros((N, ESTIMATOR.size)),
        line=np.zeros((N, max(1, slots), 6)), k=np.zeros(N, np.int64),
        rec_x=_no_history(N, n, 6), rec_u=_no_history(N, n, 2),
        rec_signals=_no_history(N, n, SIGNAL_WIDTH), rec_aux=_no_history(N, n, AUX_SIZE),
    )  # fmt: skip


@njit(cache=True, inline="always")
def _rows(i, tables):
    """Plant i's arguments for the loop's pieces."""
    d = i % tables.jumps.shape[0]
    plant = PlantArgs(tables.plants[i % tables.plants.shape[0]],
                      tables.extensions[i % tables.extensions.shape[0]])  # fmt: skip
    disturbance = Disturbance(tables.jumps[d], tables.torques[d], tables.offsets[d])
    ref = tables.references[i % tables.references.shape[0]]
    sens = tables.sensors[i % tables.sensors.shape[0]]
    noise = tables.noise[i % tables.noise.shape[0]]
    return plant, disturbance, ref, sens, noise


@njit(cache=True, inline="always")
def begin(i, tables, plants, timing):
    """Start plant i at sample 0 (from ``tables.x0``) and measure it; returns the status."""
    plant, disturbance, _, sens, noise = _rows(i, tables)
    z, y, tau, work, since = _start(tables.x0[i % tables.x0.shape[0]])
    plants.z[i] = z
    plants.y[i] = y
    plants.tau[i] = tau
    plants.work[i] = work
    plants.since[i] = since
    est, _ = sensor_buffers(sens)
    plants.est[i] = est
    plants.line[i] = 0.0
    plants.k[i] = 0
    y = plants.y[i]
    status = _begin_sample(plants.z[i], 0, disturbance, plant, timing.limits, y, plants.since[i])
    if status == COMPLETED:
        sense(y, 0, sens, noise, plants.est[i], plants.line[i], timing.dt)
    return status


@njit(cache=True, inline="always")
def _record(i, plants, theta_star):
    """Plant i's record views, θ* [rad] written at its current sample."""
    record = Record(plants.rec_x[i], plants.rec_u[i], plants.rec_signals[i], plants.rec_aux[i])
    record.signals[plants.k[i], _THETA_STAR] = theta_star
    return record


@njit(cache=True, inline="always")
def _measure_next(i, tables, plants, timing):
    """Plant i, integrated over its sample k, reaches k + 1: its bounds and measurement there;
    returns the status."""
    plant, disturbance, _, sens, noise = _rows(i, tables)
    k = plants.k[i] + 1
    plants.k[i] = k
    z, y = plants.z[i], plants.y[i]
    status = _begin_sample(z, k, disturbance, plant, timing.limits, y, plants.since[i])
    if status == COMPLETED:
        sense(y, k, sens, noise, plants.est[i], plants.line[i], timing.dt)
    return status


@njit(cache=True, inline="always")
def advance(i, u1, u2, theta_star, tables, plants, timing):
    """Hold (u1, u2) over plant i's sample k (θ* for the pitch error rule), integrate to
    k + 1 and measure there; returns the status (on a loss at sample k the plant stays at k).
    The caller never advances past the last sample (k < n − 1)."""
    plant, disturbance, ref, _, _ = _rows(i, tables)
    k, n = plants.k[i], ref.shape[0]
    record = _record(i, plants, theta_star)
    status = _end_sample(plants.z[i], k, n, u1, u2, plants.y[i], ref[k], disturbance, plant,
                         timing, plants.tau[i], plants.work[i], record)  # fmt: skip
    if status != COMPLETED:
        return status
    return _measure_next(i, tables, plants, timing)


class Lanes(NamedTuple):
    """A block of up to ``lanes.LANES`` ideal plants in SIMD lanes: their rows V
    (``lanes.PLANT``: state and held terms), scratch and which lanes integrate (L,)."""

    V: np.ndarray
    backup: np.ndarray
    on: np.ndarray


_Z, _HELD = _lanes.PLANT.at("z") * _lanes.LANES, _lanes.PLANT.at("held") * _lanes.LANES
_L, _N_V = _lanes.LANES, _lanes.PLANT.size * _lanes.LANES


@njit(cache=True)
def lanes_for(N):
    """``Lanes`` for blocks of N plants: min(N, LANES) lanes."""
    return Lanes(np.zeros(_N_V), np.zeros(8 * _L),
                 np.zeros(min(N, _L), np.bool_))  # fmt: skip


@njit(cache=True, inline="always")
def laned(i, tables, plants):
    """Whether plant i's next ``advance`` can run as ``hold``, ``integrate``, ``measure``: the
    ideal plant (every extension off) before its last sample."""
    on = tables.extensions[i % tables.extensions.shape[0], _EXT_ON]  # a read, no row view
    return on == 0.0 and plants.k[i] < tables.references.shape[1] - 1


@njit(cache=True, inline="always")
def hold(i, j, u1, u2, theta_star, tables, plants, timing, lanes):
    """``advance`` of plant i (``laned``) up to the integration: the output and tracking-error
    rules and the record at sample k, then plant i's state and the held terms of Eq. 1
    (``plant.held_terms``) in lane j (``lanes.on[j]``); returns the status. Only the rows it
    needs are views (each view's reference count is an atomic operation)."""
    k, z, tau = plants.k[i], plants.z[i], plants.tau[i]
    ref_row = tables.references[i % tables.references.shape[0], k]
    record = _record(i, plants, theta_star)
    lanes.on[j] = False
    status = _record_sample(z, k, u1, u2, plants.y[i], ref_row, timing, record)
    if status != COMPLETED:
        return status
    _torques(tau, k, tables.torques[i % tables.jumps.shape[0]], 0)
    aux = record.aux[k]
    aux[_ROTORS], aux[_ROTORS + 1] = rotor_forces(u1, u2)
    aux[_ROTORS + 2] = 0.0
    held = held_terms(u1, u2, tau[0], tau[1], tau[2], tables.plants[i % tables.plants.shape[0]])
    V = lanes.V
    for c in range(6):
        V[_Z + c * _L + j] = z[c]
        V[_HELD + c * _L + j] = held[c]
    lanes.on[j] = True
    return COMPLETED


@njit(cache=True, inline="always")
def integrate(lanes, timing):
    """The block's sample: ``timing.substeps`` RK4 steps of every lane that ``hold`` filled
    (the others from a zero state)."""
    h, n = timing.dt / timing.substeps, lanes.on.shape[0]
    _lanes.integrate(lanes.V, lanes.backup, n, h, timing.substeps, lanes.on)


@njit(cache=True, inline="always")
def measure(i, j, tables, plants, timing, lanes):
    """Plant i's state from lane j after ``integrate``, then sample k + 1 reached and
    measured (``advance``'s end); returns the status."""
    z = plants.z[i]
    for c in range(6):
        z[c] = lanes.V[_Z + c * _L + j]
    return _measure_next(i, tables, plants, timing)


@njit(cache=True)
def _begin_one(tables, plants, timing):
    return begin(0, tables, plants, timing)


@njit(cache=True)
def _advance_one(u1, u2, theta_star, tables, plants, timing):
    return advance(0, u1, u2, theta_star, tables, plants, timing)


def scenario_tables(scenario, seed: int | None = None) -> tuple[Tables, Timing, int]:
    """(tables, timing, samples) of one plant from ``scenario`` (checked as ``simulate``
    checks it), its sensor noise drawn from ``seed`` (default: the scenario's)."""
    s = scenario
    n, substeps = checks.samples(s.duration, s.fs), checks.substeps(s.substeps)
    checks.run_inputs(s.duration, s.fs, n, substeps, s.reference, s.disturbances,
                      s.extensions, s.sensors, s.plant)  # fmt: skip
    dt = 1.0 / s.fs
    x0 = np.asarray(s.x0, float)
    if x0.shape != (6,) or not np.all(np.isfinite(x0)):
        raise ConfigError(f"x0 must be 6 finite numbers [ε, ψ, θ, ε̇, ψ̇, θ̇], got {s.x0!r}")
    jumps, torques, offsets = s.disturbances.encode(dt)
    tables = Tables(
        plants=s.plant.vector()[None], extensions=s.extensions.vector()[None], x0=x0[None],
        references=s.reference.sample(np.arange(n) * dt)[None], jumps=jumps[None],
        torques=torques[None], offsets=offsets[None], sensors=s.sensors.vector(dt)[None],
        noise=s.sensors.noise(n, s.seed if seed is None else seed)[None],
    )  # fmt: skip
    return tables, Timing(dt, substeps, s.limits.vector(dt)), n


class SteppablePlant:
    """One plant of ``scenario`` stepped by the caller (its controller is not used).

    ``reset()`` returns the measured state at sample 0; ``step(u1, u2, theta_star)`` holds
    (u1, u2) [N] over the current sample and returns the measured state at the next one.
    ``status`` says how the run stands (``Status.COMPLETED`` while control is kept), ``k``
    is the current sample, ``t`` its time [s], ``x`` the true state (6,), ``ref`` the
    reference row [ε*, ψ*, ε̇*, ψ̇*, ε̈*, ψ̈*] and ``done`` whether the run has ended (lost, or
    at its last sample). ``seed`` draws the sensor noise (default: the scenario's seed).
    """

    def __init__(self, scenario, seed: int | None = None):
        self.scenario = scenario
        self._tables, self._timing, self.samples = scenario_tables(scenario, seed)
        self._plants = allocate(1, self.samples, scenario.sensors.delay + 1)
        self.status = Status.NOT_RUN

    def reset(self) -> np.ndarray:
        self.status = Status(_begin_one(self._tables, self._plants, self._timing))
        return self._plants.y[0].copy()

    def step(self, u1: float, u2: float, theta_star: float = math.nan) -> np.ndarray:
        if self.status is Status.NOT_RUN:
            raise ConfigError("call reset() before step()")
        if self.done:
            raise ConfigError(f"the run has ended ({self.status.name.lower()} at t = "
                              f"{self.t:.2f} s); call reset()")  # fmt: skip
        self.status = Status(_advance_one(float(u1), float(u2), float(theta_star),
                                          self._tables, self._plants, self._timing))  # fmt: skip
        return self._plants.y[0].copy()

    @property
    def k(self) -> int:
        return int(self._plants.k[0])

    @property
    def t(self) -> float:
        return self.k * self._timing.dt

    @property
    def x(self) -> np.ndarray:
        return self._plants.z[0, :6].copy()

    @property
    def ref(self) -> np.ndarray:
        return self._tables.references[0, self.k].copy()

    @property
    def done(self) -> bool:
        return self.status is not Status.COMPLETED or self.k >= self.samples - 1
