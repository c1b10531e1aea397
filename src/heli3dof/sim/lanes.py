"""The lane batch kernel: runs advanced ``LANES`` at a time in SIMD lanes, bit for bit the
scalar loop's (``tests/test_lanes.py``, also with ``NUMBA_DISABLE_JIT=1``).

No physics or control of its own: the loops over lanes inline the pieces written once on
scalars and tuples (``plant.rk4_core``, ``extensions.rk4_extended_core``,
``adaptive.adaptive_law``), which LLVM vectorises; the scalar loop runs their guarded builds,
equal inside ``vmath.SINCOS_MAX`` (a sample that leaves it is redone by the guarded build).
The per-sample rules are ``kernels``' helpers, per lane; other controllers step lane by lane.
Refill: each parallel chunk takes its runs (chunk, chunk + chunks, …) through one block, each
lane at its own sample; a lane whose run ends takes the chunk's next run. The metrics are
``metrics.accumulate``'s sums, ``tracking_metrics``'s additions in its order.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from .. import vmath
from ..controllers import adaptive
from ..controllers.autopilot import cos_limit
from ..controllers.dispatch import ADAPTIVE, check_kind, kind_step
from ..jit import inline_njit, njit, specialised
from ..layout import Layout
from ..model import extensions, params, plant, sensors
from . import kernels
from .metric_kernels import accumulate, finish
from .status import COMPLETED, NON_FINITE_CONTROL

#: Runs per block (lanes of the vectorised loops): 16 ran ≈ 1.4× faster than 8 and as fast
#: as 32 on the 2-core AVX2 machine of ``benchmarks/README.md``.
LANES = 16
#: The rows of a block's plant array V (row r of lane j at r·LANES + j): the state z, the held
#: terms of Eq. 1, the rotor commands [N], the torques [N m], the plant and the extensions.
PLANT = Layout(
    "lane plant", ("z", 8), ("held", 6), ("commands", 2), ("torques", 3),
    ("plant", params.VECTOR.size), ("extensions", extensions.VECTOR.size),
)  # fmt: skip
#: The rows of the adaptive law's lane array W: its parameters and state, the measured state,
#: the reference row, cos ε, cos θ_max, the signals and (u1, u2).
CONTROL = Layout(
    "lane control", ("params", adaptive.PARAMS.size), ("state", adaptive.STATE.size),
    ("y", 6), ("r", 6), ("cos_eps", 1), ("cos_limit", 1), ("signals", len(adaptive.SIGNALS)),
    ("out", 2),
)  # fmt: skip
_Z, _HELD, _CMD, _TAU, _P, _E = (PLANT.at(f) * LANES for f in PLANT.names)
_CP, _ST, _Y, _R, _COS, _CLIM, _SIG, _OUT = (CONTROL.at(f) * LANES for f in CONTROL.names)
_N_V, _N_W, _N_EST = PLANT.size * LANES, CONTROL.size * LANES, sensors.ESTIMATOR.size
_DELAY, _SENSORS_ON = sensors.VECTOR.at("delay"), sensors.VECTOR.at("on")
_x, _set_x = PLANT.lanes("z", LANES, 6)
_z, _set_z = PLANT.lanes("z", LANES)
_held, _commands, _torques = (PLANT.lanes(f, LANES)[0] for f in ("held", "commands", "torques"))
_plant, _ext = PLANT.lanes("plant", LANES)[0], PLANT.lanes("extensions", LANES)[0]
_params, _y, _r = (CONTROL.lanes(f, LANES)[0] for f in ("params", "y", "r"))
_state, _set_state = CONTROL.lanes("state", LANES)
_set_signals = CONTROL.lanes("signals", LANES)[1]
_D, _Q, _S, _NOISE, _X = range(5)  # ROW: the table rows of a lane's run


def _make_steps(rk4, rk4_extended, tag):
    """One RK4 step of ``h`` [s] of lanes 0..n−1 of V, Eq. 1 and the extended model, a loop over
    the lanes each (the cores' builds vectorise); returns how many arguments left their range."""

    @njit(error_model="numpy")
    @specialised(tag)
    def step(V, n, h):
        bad = 0
        for j in range(n):  # a trip count known only at run time: LLVM's loop vectoriser
            x, b = rk4(_x(V, j), _held(V, j), h)
            _set_x(V, j, x)
            bad += b
        return bad

    @njit(error_model="numpy")
    @specialised(tag)
    def step_extended(V, n, h):
        bad = 0
        for j in range(n):
            (cf, cb), (t0, t1, t2) = _commands(V, j), _torques(V, j)
            z, b = rk4_extended(_z(V, j), cf, cb, t0, t1, t2, _plant(V, j), _ext(V, j), h)
            _set_z(V, j, z)
            bad += b
        return bad

    return step, step_extended


_step, _step_extended = _make_steps(plant.rk4_core, extensions.rk4_extended_core, 0)
_redo, _redo_extended = _make_steps(plant.rk4_guarded, extensions.rk4_extended_guarded, 1)


@inline_njit
def _copy(dst, src, at, count, stride):
    """dst[at + c·stride] = src[c] for c < count (an array assignment compiles a message)."""
    for c in range(count):
        dst[at + c * stride] = src[c]


@inline_njit
def _take(dst, src, at, count):  # dst[c] = src[at + c·LANES] for c < count (a lane into a row)
    for c in range(count):
        dst[c] = src[at + c * LANES]


def _make_integrate(step, redo, tag):
    @njit(error_model="numpy")
    @specialised(tag)
    def integrate(V, backup, n, h, substeps, live):
        """``substeps`` RK4 steps of ``h`` [s] of lanes 0..n−1 of V (``PLANT``) by the cores, the
        lanes not ``live`` from zero; redone by the guarded build if an argument left the cores'
        range (``backup``: scratch)."""
        for j in range(n):
            for r in range(0 if live[j] else _P // LANES):  # z, held, commands, torques
                V[r * LANES + j] = 0.0
        _copy(backup, V, 0, 8 * LANES, 1)
        bad = 0
        for _ in range(substeps):
            bad += step(V, n, h)
        if bad > 0:
            _copy(V, backup, 0, 8 * LANES, 1)
            for _ in range(substeps):
                redo(V, n, h)

    return integrate


#: The sample of Eq. 1 and of the extended model on lanes (not cached on their own: their
#: callers' disk caches hold them).
integrate = _make_integrate(_step, _redo, 0)
integrate_extended = _make_integrate(_step_extended, _redo_extended, 1)


@njit(cache=True, error_model="numpy")
def _adaptive_lanes(W, n):
    """``adaptive.adaptive_law`` for lanes 0..n−1 of W (``CONTROL``), in one vectorised loop."""
    for j in range(n):  # cos ε by the core, or set by the block where |ε| is beyond its range
        y0 = W[_Y + j]
        cos_eps = vmath.sincos_core(y0)[1] if abs(y0) <= vmath.SINCOS_MAX else W[_COS + j]
        u1, u2, state, signals = adaptive.adaptive_law(
            _params(W, j), _state(W, j), _y(W, j), _r(W, j), cos_eps, W[_CLIM + j]
        )
        _set_state(W, j, state)
        _set_signals(W, j, signals)
        W[_OUT + j], W[_OUT + LANES + j] = u1, u2


@inline_njit
def _start_lane(j, i, T, V, W, ST, ROW, since, est, line, acc, pend):
    """Lane j takes run i of the tables T at sample 0: its table rows, state, plant,
    extensions and controller, fresh stop times, sensor buffers and metric sums."""
    ROW[j, _D], ROW[j, _Q], ROW[j, _S] = (i % T.jumps.shape[0], i % T.references.shape[0],
                                          i % T.sensors.shape[0])  # fmt: skip
    ROW[j, _NOISE], ROW[j, _X] = i % T.noise.shape[0], i % T.extensions.shape[0]
    for r in range(_N_V // LANES):
        V[r * LANES + j] = 0.0
    _copy(V, T.x0[i], _Z + j, 6, LANES)
    _copy(V, T.plants[i], _P + j, T.plants.shape[1], LANES)
    _copy(V, T.extensions[ROW[j, _X]], _E + j, T.extensions.shape[1], LANES)
    if W.shape[0] > 0:  # the adaptive law on lanes
        _copy(W, T.control_params[i], _CP + j, T.control_params.shape[1], LANES)
        _copy(W, T.control_state[i], _ST + j, T.control_state.shape[1], LANES)
        W[_CLIM + j], W[_COS + j] = cos_limit(T.control_params[i]), 1.0
    _copy(ST[j], T.control_state[i], 0, T.control_state.shape[1], 1)
    since[j, 0] = since[j, 1] = -1
    est[j], line[j], acc[j], pend[j] = 0.0, 0.0, 0.0, 0.0


def _make_batch(kind: int, extended: bool):
    """The lane batch of one controller kind on one plant (extended or Eq. 1): constants of
    the closure (and no dispatcher, which pickles with a random id and would change numba's
    cache key in every process), so it compiles that kind's step and that plant's code alone
    and numba's disk cache serves it in every process."""
    laned = kind == ADAPTIVE

    @njit(cache=True, nogil=True, error_model="numpy")
    @specialised(kind, extended)
    def batch(chunk, chunks, tables, timing, n_sig, series, status, samples, metrics):
        """Runs chunk, chunk + chunks, … < N of a batch through one block of LANES lanes,
        each lane at its own sample k, taking the next run when its run ends; writes their
        status, samples and metrics (N, ·). ``series``: (N, n, ·) arrays to keep the
        series, or (0, 0, ·) ones to drop them."""
        T, N, n = tables, tables.plants.shape[0], tables.references.shape[1]
        keep = series.x.shape[0] == N
        dt, substeps, limits = timing.dt, timing.substeps, timing.limits
        V, backup, W = np.zeros(_N_V), np.zeros(8 * LANES), np.zeros(_N_W if laned else 0)
        ST, ROW = np.zeros((LANES, T.control_state.shape[1])), np.zeros((LANES, 5), np.int64)
        slots = int(T.sensors[:, _DELAY].max()) + 1
        since, K = np.full((LANES, 2), -1), np.zeros(LANES, np.int64)
        run = np.zeros(LANES, np.int64)
        est, line = np.zeros((LANES, _N_EST)), np.zeros((LANES, slots, 6))
        acc, pend = np.zeros((LANES, 14)), np.zeros((LANES, 8))
        Y, sig = np.zeros((LANES, 6)), np.zeros((LANES, max(n_sig, 1)))
        z, y, tau, aux = np.zeros(8), np.zeros(6), np.zeros(3), np.zeros(3)
        live, todo = np.zeros(LANES, np.bool_), chunk
        for j in range(LANES):  # a lane without a run computes on a copy of the chunk's first
            _start_lane(j, min(todo, N - 1), T, V, W, ST, ROW, since, est, line, acc, pend)
            if todo < N:
                _start_lane(j, todo, T, V, W, ST, ROW, since, est, line, acc, pend)
                run[j], live[j], todo = todo, True, todo + chunks
        while live.any():
            for j in range(LANES):  # each lane starts its sample k as kernels.loop_for does
                i, k, d = run[j], K[j], ROW[j, _D]
                if not live[j]:
                    continue
                _take(z, V, _Z + j, 8)
                kernels._apply_jumps(z, k, T.jumps, d)
                if extended:
                    extensions.apply_stops(z, _ext(V, j))
                _copy(V, z, _Z + j, 8, LANES)
                code = kernels._state_status(z, limits)
                if extended and code == COMPLETED:
                    code = kernels._stop_status(z, k, _ext(V, j), limits, since[j])
                if code != COMPLETED:
                    status[i], samples[i], live[j] = code, k, False
                    finish(acc, pend, j, k, dt, metrics[i])
                    continue
                kernels._measure(z, k, T.offsets, y, d)
                if T.sensors[ROW[j, _S], _SENSORS_ON] != 0.0:
                    sens = T.sensors[ROW[j, _S]]
                    sensors.sense(y, k, sens, T.noise[ROW[j, _NOISE]], est[j],
                          line[j, : int(sens[_DELAY]) + 1], dt)  # fmt: skip
                for c in range(6):  # no row views in the loops (two atomic counts each)
                    Y[j, c] = y[c]
                if laned:
                    _copy(W, y, _Y + j, 6, LANES)
                    for c in range(6):
                        W[_R + c * LANES + j] = T.references[ROW[j, _Q], k, c]
                    if not abs(y[0]) <= vmath.SINCOS_MAX:  # else the core's, in _adaptive_lanes
                        W[_COS + j] = vmath.cos(y[0])
            if laned:
                _adaptive_lanes(W, LANES)
            for j in range(LANES):  # the controller's output, the record, the held terms
                i, k = run[j], K[j]
                if not live[j]:
                    continue
                ref = (T.references[ROW[j, _Q], k, 0], T.references[ROW[j, _Q], k, 1])
                if laned:
                    for c in range(n_sig):
                        sig[j, c] = W[_SIG + c * LANES + j]
                    u1, u2 = W[_OUT + j], W[_OUT + LANES + j]
                else:
                    r = T.references[ROW[j, _Q], k]
                    u1, u2 = kind_step(kind, T.control_params[i], ST[j], Y[j], r, sig[j])
                if keep:  # as the scalar loop's controller, also at a sample that ends the run
                    _copy(series.signals[i, k], sig[j], 0, n_sig, 1)
                _take(z, V, _Z + j, 8)
                code, stop = NON_FINITE_CONTROL, k
                if math.isfinite(u1) and math.isfinite(u2):
                    code = kernels._error_status(z, ref, sig[j, 2], limits)
                if code == COMPLETED:
                    if extended:  # motor limits, rotor lag from the first command
                        V[_CMD + j], V[_CMD + LANES + j] = extensions.command_rotors(
                            z, k, u1, u2, _ext(V, j), aux)  # fmt: skip
                        V[_Z + 6 * LANES + j], V[_Z + 7 * LANES + j] = z[6], z[7]
                    else:
                        aux[0], aux[1] = extensions.rotor_forces(u1, u2)
                        aux[2] = 0.0
                    accumulate(acc, pend, j, k, dt, z[0] - ref[0], z[1] - ref[1],
                               z[2] - sig[j, 2], sig[j, 0], sig[j, 1], u2, sig[j, 3],
                               aux[2])  # fmt: skip
                    if keep:
                        _copy(series.x[i, k], z, 0, 6, 1)
                        _copy(series.aux[i, k], Y[j], 0, 6, 1)
                        _copy(series.aux[i, k], aux, kernels._ROTORS, 3, 1)
                        series.u[i, k, 0], series.u[i, k, 1] = u1, u2
                    kernels._torques(tau, k, T.torques, ROW[j, _D])
                    held = plant.held_terms(u1, u2, tau[0], tau[1], tau[2], _plant(V, j))
                    _copy(V, held, _HELD + j, 6, LANES)
                    _copy(V, tau, _TAU + j, 3, LANES)
                    if k < n - 1:
                        K[j] = k + 1
                        continue
                    code, stop = COMPLETED, n
                status[i], samples[i], live[j] = code, stop, False
                finish(acc, pend, j, stop, dt, metrics[i])
            if extended:
                integrate_extended(V, backup, LANES, dt / substeps, substeps, live)
            else:
                integrate(V, backup, LANES, dt / substeps, substeps, live)
            for j in range(LANES):  # a lane whose run ended takes the chunk's next run
                if not live[j] and todo < N:
                    _start_lane(j, todo, T, V, W, ST, ROW, since, est, line, acc, pend)
                    run[j], K[j], live[j], todo = todo, 0, True, todo + chunks

    return batch


_batch_of = functools.cache(_make_batch)


def batch_for(kind: int, extended: bool):
    """``kernels.batch_for`` on lanes: ``batch_for(kind, extended)(chunk, chunks, tables,
    timing, n_sig, series, status, samples, metrics)`` runs chunk ``chunk`` of ``chunks``
    (``sim.chunks`` deals them to threads) of a batch of the plant ``extended`` says."""
    return _batch_of(check_kind(kind), bool(extended))
