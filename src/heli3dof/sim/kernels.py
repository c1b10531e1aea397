"""The compiled sampled-data loop: controller at fs with zero-order hold, plant by RK4 substeps.

At each sample k (t = k/fs): pending state jumps are applied (and held by joint stops); the
run stops if the state left its bounds; the controller reads the measured state (true state
plus offsets, then the sensor model of ``model.sensors``: encoders, noise, delay, estimated
rates); the state, input, controller signals and what the controller saw are recorded; then
the plant is integrated over one sample with u and the external torques held — Eq. 1 by the
paper's RK4, or the extended model of ``model.extensions`` when any extension is on.

``loop_for(kind, extended)`` is the loop of one built-in controller kind; ``python_loop``
the same for a controller written in plain Python (same pieces); ``batch_for(kind, extended)``
maps that loop over a chunk of the runs of a batch. The arguments come in named bundles
(``PlantArgs``, ``Control``, ``Disturbance``, ``Sensing``, ``Timing``, ``Record``,
``BatchTables``) so tables of the same shape cannot be swapped silently. With
``NUMBA_DISABLE_JIT=1`` everything runs as plain Python, bit-identical.
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import numpy as np
from numba.core import types
from numba.core.errors import TypingError
from numba.extending import overload

from ..controllers.base import check_step
from ..controllers.dispatch import check_kind, kind_step
from ..jit import njit, specialised
from ..layout import Layout
from ..model.disturbances import JUMP, WINDOW
from ..model.extensions import VECTOR as EXTENSIONS
from ..model.extensions import apply_stops, command_rotors, rk4_step_extended, rotor_forces
from ..model.plant import rk4_step
from ..model.sensors import sense, sensor_buffers
from .metric_kernels import N_METRICS, tracking_metrics
from .status import (
    COMPLETED,
    NON_FINITE_CONTROL,
    NON_FINITE_STATE,
    NOT_RUN,
    PITCH_BOUND,
    PITCH_ERROR,
    PITCH_STOP,
    RATE_BOUND,
    ROLL_BOUND,
    ROLL_ERROR,
    ROLL_STOP,
    YAW_ERROR,
)

#: What the engine records beside the controller's signals: the state the controller saw
#: (measured angles, estimated rates), the rotor forces applied [N] and whether the motor
#: limits clipped them. Kept in ``SimResult.signals`` when the plant or sensors are not ideal.
AUX_NAMES = (
    "y_eps", "y_psi", "y_theta", "y_deps", "y_dpsi", "y_dtheta",
    "rotor_front", "rotor_back", "actuator_saturated",
)  # fmt: skip
AUX_SIZE = len(AUX_NAMES)
_ROTORS, _CLIPPED = AUX_NAMES.index("rotor_front"), AUX_NAMES.index("actuator_saturated")
#: ``Limits.vector(dt)``: the bounds whose violation ends a run as lost control (angles,
#: rates, tracking errors) and the samples the arm may rest on a joint stop (inf: any).
LIMITS = Layout(
    "limits", ("max_roll", 1), ("max_pitch", 1), ("max_rate", 1), ("max_error", 1),
    ("stop_samples", 1),
)  # fmt: skip
_MAX_ROLL, _MAX_PITCH, _MAX_RATE, _MAX_ERROR, _STOP_SAMPLES = (LIMITS.at(f) for f in LIMITS.names)
_EXT_ON = EXTENSIONS.at("on")
_STOPS = (EXTENSIONS.at("roll_stops"), EXTENSIONS.at("pitch_stops"))
_J_SAMPLE, _J_STATE, _J_VALUE = (JUMP.at(f) for f in JUMP.names)
_W_START, _W_END, _W_AXIS, _W_VALUE = (WINDOW.at(f) for f in WINDOW.names)


class PlantArgs(NamedTuple):
    """The true plant: ``HeliParams.vector()`` and ``PlantExtensions.vector()``."""

    params: np.ndarray
    extensions: np.ndarray


class Control(NamedTuple):
    """A built-in controller: its kind (``controllers.dispatch``), parameters and state."""

    kind: int
    params: np.ndarray
    state: np.ndarray


class Disturbance(NamedTuple):
    """``Disturbances.encode(dt)``: state jumps (n, JUMP), torques and measurement offsets
    (n, WINDOW)."""

    jumps: np.ndarray
    torques: np.ndarray
    offsets: np.ndarray


class Sensing(NamedTuple):
    """``Sensors.vector(dt)`` and the run's noise table (n or 1, 3) [rad]."""

    sensors: np.ndarray
    noise: np.ndarray


class Timing(NamedTuple):
    """Sample time [s], RK4 substeps per sample and ``Limits.vector()``."""

    dt: float
    substeps: int
    limits: np.ndarray


class Record(NamedTuple):
    """Series to fill: states (n, 6), inputs (n, 2), signals (n, m), AUX (n, AUX_SIZE)."""

    x: np.ndarray
    u: np.ndarray
    signals: np.ndarray
    aux: np.ndarray


class BatchTables(NamedTuple):
    """Per-run inputs of a batch of N runs; a table with 1 row (or D rows for the
    disturbances) is shared: run i reads row i % rows. Plants (N, 7), extensions (1|N, ·),
    x0 (N, 6), controller parameters and states (N, ·), references (1|N, n, 6), disturbance
    tables (D, rows, ·), sensors (1|N, ·), noise (1|N, n|1, 3)."""

    plants: np.ndarray
    extensions: np.ndarray
    x0: np.ndarray
    control_params: np.ndarray
    control_state: np.ndarray
    references: np.ndarray
    jumps: np.ndarray
    torques: np.ndarray
    offsets: np.ndarray
    sensors: np.ndarray
    noise: np.ndarray


@njit(cache=True, inline="always")
def _copy6(dst, src):
    """dst[:6] = src[:6], element by element: an array assignment's shape check compiles a
    message formatter (≈ 3 s of a cold start)."""
    for i in range(6):
        dst[i] = src[i]


@njit(cache=True, inline="always")
def _state_status(x, limits):
    for i in range(6):
        if not math.isfinite(x[i]):
            return NON_FINITE_STATE
    if abs(x[0]) > limits[_MAX_ROLL]:
        return ROLL_BOUND
    if abs(x[2]) > limits[_MAX_PITCH]:
        return PITCH_BOUND
    for i in range(3, 6):
        if abs(x[i]) > limits[_MAX_RATE]:
            return RATE_BOUND
    return COMPLETED


@njit(cache=True, inline="always")
def _stop_status(z, k, ext, limits, since):
    """ROLL_STOP / PITCH_STOP once the arm has rested on that joint stop for the limit's
    samples; ``since`` (2,) holds the sample each axis came onto its stop (-1: off it)."""
    for axis in range(2):
        at = _STOPS[axis]
        angle = z[2 * axis]
        on = ext[at] != 0.0 and (angle == ext[at + 1] or angle == ext[at + 2])
        if not on:
            since[axis] = -1
            continue
        if since[axis] < 0:
            since[axis] = k
        if k - since[axis] >= limits[_STOP_SAMPLES]:
            return ROLL_STOP if axis == 0 else PITCH_STOP
    return COMPLETED


@njit(cache=True, inline="always")
def _error_status(z, ref_row, theta_star, limits):
    """ROLL/YAW/PITCH_ERROR when a tracking error of the true state, e = x − x* (θ* from the
    controller), exceeds the limit."""
    bound = limits[_MAX_ERROR]
    if abs(z[0] - ref_row[0]) > bound:
        return ROLL_ERROR
    if abs(z[1] - ref_row[1]) > bound:
        return YAW_ERROR
    if abs(z[2] - theta_star) > bound:
        return PITCH_ERROR
    return COMPLETED


def _entry(table, d, r, c):
    """table[r, c] of one run's disturbance table (rows, ·), or table[d, r, c] of a batch's
    (D, rows, ·): the lane block reads its lanes' rows without a view (a view costs two
    atomic reference counts per lane and sample)."""
    return table[r, c] if table.ndim == 2 else table[d, r, c]


@overload(_entry)
def _entry_impl(table, d, r, c):
    if table.ndim == 2:
        return lambda table, d, r, c: table[r, c]
    return lambda table, d, r, c: table[d, r, c]


@njit(cache=True, inline="always")
def _apply_jumps(x, k, jumps, d):
    """The state jumps of sample k (row d of a batch's table)."""
    for j in range(jumps.shape[-2]):
        if _entry(jumps, d, j, _J_SAMPLE) == k:
            x[int(_entry(jumps, d, j, _J_STATE))] += _entry(jumps, d, j, _J_VALUE)


@njit(cache=True, inline="always")
def _measure(x, k, offsets, y, d):
    """y: the state x with the offsets active at sample k (row d of a batch's table)."""
    _copy6(y, x)
    for j in range(offsets.shape[-2]):
        if _entry(offsets, d, j, _W_START) <= k < _entry(offsets, d, j, _W_END):
            y[int(_entry(offsets, d, j, _W_AXIS))] += _entry(offsets, d, j, _W_VALUE)


@njit(cache=True, inline="always")
def _torques(tau, k, torques, d):
    """τ (3,): the sum of the torques active at sample k (row d of a batch's table)."""
    tau[0] = tau[1] = tau[2] = 0.0
    for j in range(torques.shape[-2]):
        if _entry(torques, d, j, _W_START) <= k < _entry(torques, d, j, _W_END):
            tau[int(_entry(torques, d, j, _W_AXIS))] += _entry(torques, d, j, _W_VALUE)


@njit(cache=True)
def _advance_ideal(z, k, u1, u2, torques, p, h, substeps, tau, aux):
    """``_advance`` with every extension off: the paper's Eq. 1 integrator advances x."""
    _torques(tau, k, torques, 0)
    aux[0], aux[1] = rotor_forces(u1, u2)
    aux[2] = 0.0
    x = z[:6]
    for _ in range(substeps):
        rk4_step(x, u1, u2, tau, p, h)


@njit(cache=True)
def _advance(z, k, u1, u2, torques, plant, h, substeps, tau, work, aux):
    """Integrate the plant over sample k with u and the active torques held.

    z is the extended state [x (6), F_f, F_b]; with every extension off the paper's Eq. 1
    integrator advances x alone. ``aux`` (3,) gets the rotor forces applied at the sample's
    start and whether the motor limits clipped them.
    """
    p, ext = plant.params, plant.extensions
    if ext[_EXT_ON] == 0.0:
        _advance_ideal(z, k, u1, u2, torques, p, h, substeps, tau, aux)
        return
    _torques(tau, k, torques, 0)
    cmd_front, cmd_back = command_rotors(z, k, u1, u2, ext, aux)
    for _ in range(substeps):
        rk4_step_extended(z, cmd_front, cmd_back, tau, p, ext, h, work)


@njit(cache=True)
def _begin_sample(z, k, disturbance, plant, limits, y, since):
    """Apply sample k's jumps (held by the joint stops, if any), check the bounds and the time
    on a stop, and measure; returns the status (COMPLETED: go on)."""
    _apply_jumps(z, k, disturbance.jumps, 0)
    ext = plant.extensions
    if ext[_EXT_ON] != 0.0:
        apply_stops(z, ext)
    status = _state_status(z, limits)
    if status == COMPLETED and ext[_EXT_ON] != 0.0:
        status = _stop_status(z, k, ext, limits, since)
    if status == COMPLETED:
        _measure(z, k, disturbance.offsets, y, 0)
    return status


@njit(cache=True)
def _begin_sample_ideal(z, k, disturbance, limits, y):
    """``_begin_sample`` of the ideal plant (every extension off: no joint stops)."""
    _apply_jumps(z, k, disturbance.jumps, 0)
    status = _state_status(z, limits)
    if status == COMPLETED:
        _measure(z, k, disturbance.offsets, y, 0)
    return status


@njit(cache=True)
def _record_sample(z, k, u1, u2, y, ref_row, timing, record):
    """Check the controller's output and the tracking errors and record sample k (state,
    input, what the controller saw); returns the status (COMPLETED: go on)."""
    if not (math.isfinite(u1) and math.isfinite(u2)):
        return NON_FINITE_CONTROL
    status = _error_status(z, ref_row, record.signals[k, 2], timing.limits)
    if status != COMPLETED:
        return status
    _copy6(record.x[k], z)
    record.u[k, 0], record.u[k, 1] = u1, u2
    _copy6(record.aux[k], y)
    return COMPLETED


@njit(cache=True)
def _end_sample(z, k, n, u1, u2, y, ref_row, disturbance, plant, timing, tau, work, record):
    """Check the controller's output and the tracking errors, record sample k (state, input,
    what the controller saw) and integrate to the next one; returns the status (COMPLETED:
    go on)."""
    status = _record_sample(z, k, u1, u2, y, ref_row, timing, record)
    if status != COMPLETED:
        return status
    substeps = timing.substeps if k < n - 1 else 0
    h = timing.dt / timing.substeps
    _advance(z, k, u1, u2, disturbance.torques, plant, h, substeps, tau, work,
             record.aux[k, _ROTORS:])  # fmt: skip
    return COMPLETED


@njit(cache=True)
def _end_sample_ideal(z, k, n, u1, u2, y, ref_row, disturbance, plant, timing, tau, record):
    """``_end_sample`` of the ideal plant (every extension off)."""
    status = _record_sample(z, k, u1, u2, y, ref_row, timing, record)
    if status != COMPLETED:
        return status
    substeps = timing.substeps if k < n - 1 else 0
    h = timing.dt / timing.substeps
    _advance_ideal(z, k, u1, u2, disturbance.torques, plant.params, h, substeps, tau,
                   record.aux[k, _ROTORS:])  # fmt: skip
    return COMPLETED


@njit(cache=True)
def _start(x0):
    """Extended state z (8,) from x0, measurement y, torques τ, RK4 scratch and the samples
    the arm came onto each joint stop (-1: off)."""
    z = np.zeros(8)
    _copy6(z, x0)
    return z, np.empty(6), np.zeros(3), np.empty((5, 8)), np.full(2, -1)


def _make_loop(kind: int, extended: bool):
    """``loop`` specialised to one controller kind and plant: ``kind`` and ``extended`` are
    constants of the closure, so ``kind_step`` compiles that kind's step alone and numba
    prunes the extended model when ``extended`` is false (a cold first run compiles one
    controller, not all of them). The cache keys the closure on their values."""

    @njit(cache=True)
    @specialised(kind, extended)
    def loop(plant, control, x0, ref, disturbance, sensing, timing, record):
        """Run one closed loop of a built-in controller (``control.state`` is updated in
        place); fills ``record`` and returns (status, samples recorded)."""
        n = ref.shape[0]
        z, y, tau, work, since = _start(x0)
        est, line = sensor_buffers(sensing.sensors)
        cp, cs = control.params, control.state
        for k in range(n):
            if extended:
                status = _begin_sample(z, k, disturbance, plant, timing.limits, y, since)
            else:
                status = _begin_sample_ideal(z, k, disturbance, timing.limits, y)
            if status == COMPLETED:
                sense(y, k, sensing.sensors, sensing.noise, est, line, timing.dt)
                r, sig = ref[k], record.signals[k]
                u1, u2 = kind_step(kind, cp, cs, y, r, sig)
                if extended:
                    status = _end_sample(z, k, n, u1, u2, y, ref[k], disturbance, plant,
                                         timing, tau, work, record)  # fmt: skip
                else:
                    status = _end_sample_ideal(z, k, n, u1, u2, y, ref[k], disturbance, plant,
                                               timing, tau, record)  # fmt: skip
            if status != COMPLETED:
                return status, k
        return COMPLETED, n

    return loop


def loop_for(kind: int, extended: bool):
    """The compiled single-run loop of controller kind ``kind`` (``dispatch.check_kind``):
    ``loop_for(kind)(plant, control, x0, ref, disturbance, sensing, timing, record)`` runs one
    closed loop (``control.state`` is updated in place), fills ``record`` and returns
    (status, samples recorded). ``extended``: whether ``PlantExtensions.active`` (else the
    loop of the ideal plant, without the extended model). One dispatcher per (kind,
    extended), compiled on its first call."""
    return _loop_of(
        check_kind(kind), bool(extended)
    )  # an int: functools.cache keys Kind.X and X apart


_loop_of = functools.cache(_make_loop)


def python_loop(controller, plant, x0, ref, disturbance, sensing, timing, record):
    """``loop`` for any controller following the plain-Python protocol (same pieces)."""
    n = ref.shape[0]
    z, y, tau, work, since = _start(x0)
    est, line = sensor_buffers(sensing.sensors)
    state = controller.init(timing.dt)
    for k in range(n):
        status = _begin_sample(z, k, disturbance, plant, timing.limits, y, since)
        if status == COMPLETED:
            sense(y, k, sensing.sensors, sensing.noise, est, line, timing.dt)
            output = controller.step(k * timing.dt, y.copy(), ref[k].copy(), state)
            u1, u2, state, record.signals[k] = check_step(controller, output, k)
            status = _end_sample(z, k, n, u1, u2, y, ref[k], disturbance, plant, timing, tau,
                                 work, record)  # fmt: skip
        if status != COMPLETED:
            return status, k
    return COMPLETED, n


@njit(cache=True)
def _batch_results(N):
    """Status (NOT_RUN until a run ends), samples and metrics (NaN) of N runs."""
    return np.full(N, NOT_RUN), np.zeros(N, np.int64), np.full((N, N_METRICS), np.nan)


def kind_loop(kind, extended, plant, control, x0, ref, disturbance, sensing, timing, record):
    """``loop_for(kind, extended)(plant, …)`` inside compiled code, for a ``kind`` and
    ``extended`` known when it compiles (a closure's constants): a compiled caller then holds
    no dispatcher among its closure variables, which would change numba's cache key in every
    process (a dispatcher pickles with a random id) and defeat the disk cache."""
    return loop_for(kind, extended)(plant, control, x0, ref, disturbance, sensing, timing,
                                    record)  # fmt: skip


@overload(kind_loop, prefer_literal=True)
def _kind_loop(kind, extended, plant, control, x0, ref, disturbance, sensing, timing, record):
    if not isinstance(kind, types.IntegerLiteral) or not isinstance(extended, types.BooleanLiteral):
        raise TypingError("kind_loop needs a constant kind and extended flag")
    loop = _loop_of(kind.literal_value, extended.literal_value)

    @specialised(kind.literal_value, extended.literal_value)
    def impl(kind, extended, plant, control, x0, ref, disturbance, sensing, timing, record):
        return loop(plant, control, x0, ref, disturbance, sensing, timing, record)

    return impl


def _make_batch(kind: int, extended: bool):
    """The batch of controller kind ``kind`` on the loop of ``loop_for(kind, extended)`` (the
    extended one also runs ideal plants, bit for bit). Its closure holds only the two
    constants and calls only globals, so numba's disk cache serves it in every process."""

    @njit(cache=True, nogil=True)
    @specialised(kind, extended)
    def batch(chunk, chunks, tables, timing, n_sig, series, status, samples, metrics):
        """Runs i = chunk, chunk + chunks, … < N of ``tables`` on ``kind_loop(kind, extended,
        …)``, one set of scratch series for all of them, into status, samples and metrics
        (N, ·). ``series``: (N, n, ·) arrays to keep the series, or (0, 0, ·) ones to drop
        them."""
        N, n = tables.plants.shape[0], tables.references.shape[1]
        keep = series.x.shape[0] == N
        scratch = Record(np.zeros((n, 6)), np.zeros((n, 2)), np.zeros((n, n_sig)),
                         np.zeros((n, AUX_SIZE)))  # fmt: skip
        for i in range(chunk, N, chunks):
            record = scratch
            if keep:
                record = Record(series.x[i], series.u[i], series.signals[i], series.aux[i])
            ref = tables.references[i % tables.references.shape[0]]
            d = i % tables.jumps.shape[0]
            plant = PlantArgs(tables.plants[i], tables.extensions[i % tables.extensions.shape[0]])
            control = Control(
                np.int64(kind),  # type: ignore[arg-type]  # numba: the int64 the loops specialise on
                tables.control_params[i],
                tables.control_state[i].copy(),
            )
            disturbance = Disturbance(tables.jumps[d], tables.torques[d], tables.offsets[d])
            sensing = Sensing(tables.sensors[i % tables.sensors.shape[0]],
                              tables.noise[i % tables.noise.shape[0]])  # fmt: skip
            status[i], samples[i] = kind_loop(kind, extended, plant, control, tables.x0[i], ref,
                                              disturbance, sensing, timing, record)  # fmt: skip
            tracking_metrics(timing.dt, record.x, record.u, record.signals, record.aux[:, _CLIPPED],
                             ref, samples[i], metrics[i])  # fmt: skip

    return batch


_batch_of = functools.cache(_make_batch)


def batch_for(kind: int, extended: bool):
    """The compiled batch of controller kind ``kind``: ``batch_for(kind, extended)(chunk,
    chunks, tables, timing, n_sig, series, status, samples, metrics)`` runs chunk ``chunk`` of
    ``chunks`` (``sim.chunks`` deals them to threads) of ``tables`` (``BatchTables``).
    ``extended``: whether any run's extensions are active (else the ideal plant's loop).
    Compiled on first use per (kind, extended)."""
    return _batch_of(check_kind(kind), bool(extended))
