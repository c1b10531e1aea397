"""The lane batch kernel: blocks of ``LANES`` runs advanced together in SIMD lanes.

A block holds ``LANES`` runs as a structure of arrays (one row of ``LANES`` per quantity).
At each sample k: every live lane starts its sample as ``kernels.loop_for`` does (state jumps,
bounds check, measurement with offsets, then the sensor model); the controller runs — for
the adaptive kind, the paper's, in one loop over all lanes (``adaptive_step_lanes``, which
LLVM vectorises), for the other kinds lane by lane through the scalar path's own
``dispatch.kind_step``; every live lane ends its sample (input and tracking-error checks, the
metric sums, the series if kept, the held terms of Eq. 1); then the RK4 substeps run as one
loop over the lanes, which LLVM vectorises: the arithmetic of ``plant.rk4_step`` with sin
and cos from ``vmath.sincos_core`` and ``plant.rotate_small`` (no libm call, no branch). A
lane whose run stops is masked: its run's status, samples and metrics are written and the
lane carries a zero state to the block's end; a last block with fewer runs masks the rest.

The extended plant (``PlantExtensions.active``: rotor lag, friction, joint stops, motor
limits, gyroscopic terms; per-run parameters) runs on lanes too. Per lane, as
``kernels._begin_sample`` / ``_advance`` do: the joint stops after the jumps
(``apply_stops``), the time-on-stop rule (``_stop_status``, a ``since`` per lane), the motor
limits and the rotor-lag start (``command_rotors``), the forces and the clipping flag in the
series and the clipping metric; then ``_rk4_lanes_extended`` vectorises
``extensions.rk4_step_extended`` (classic RK4 on the 8-state z, friction's tanh from
``vmath.tanh``, the lag and gyroscopic branches and the stops as selects). A block
integrates one model, so ``engine.simulate_batch`` sends the ideal and the extended runs of
a mixed batch as two lane batches and merges them in run order. What keeps that loop in
SIMD (numba 0.68, LLVM; checked by counting ymm instructions in ``inspect_asm``): the state
and the held terms in one flat array indexed at constant offsets (two arrays of run-time
strides need more alias checks than LLVM allows), no array and no tuple index passed to an
inlined helper (reference counts, a ``getitem`` call), no ``min`` (a call), and
``error_model="numpy"`` (a division is not a branch to a ZeroDivisionError).

Range guards: a substep counts the angles outside ``vmath.SINCOS_MAX`` and the stage offsets
beyond ``plant.ROTATE_MAX``; if any, the block's sample is integrated again from its start
by ``plant.rk4_step`` itself (guarded trig, ``math`` beyond the core's range), one lane at a
time (the extended plant: the angles of its four stages, redone by ``rk4_step_extended``).
A sample where some measured |ε| is beyond ``vmath.SINCOS_MAX`` runs the adaptive
controller lane by lane (``adaptive_step``, guarded). No value is silently wrong.

What is laned: every run — the ideal and the extended plant, with any sensors (encoders,
noise, delay, rate estimators — per lane, once per sample) and every built-in controller
kind (the adaptive one vectorised, the others stepped lane by lane).

Agreement: bit for bit. The scalar loop takes its sin, cos, tanh and atan from the same ``vmath``
functions (``rk4_step``, ``extensions.derivatives``, ``autopilot.thrust_and_pitch``,
``adaptive_step``); the vectorised
loops repeat the scalar operations in the same order, branches as selects (numba does not
contract them into FMAs without ``fastmath``, which is not used); the metrics are the same
additions in the same order as ``tracking_metrics`` makes from the recorded series
(accumulated sample by sample, so the series are written only when kept). So every run of a
lane batch equals the same run of ``kernels.batch_for`` and of ``engine.simulate``
(``tests/test_lanes.py``). With ``NUMBA_DISABLE_JIT=1`` the kernel runs as plain Python,
bit-identical to its compiled form.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from numba.core import types
from numba.core.errors import TypingError
from numba.extending import overload

from .. import vmath
from ..controllers.adaptive import (
    LANE_COS,
    LANE_CP,
    LANE_OUT,
    LANE_R,
    LANE_ROWS,
    LANE_SIG,
    LANE_ST,
    LANE_WIDTH,
    LANE_Y,
    adaptive_step_lanes,
)
from ..controllers.autopilot import _PITCH_LIMIT
from ..controllers.dispatch import ADAPTIVE, check_kind, kind_step
from ..jit import njit, prange, specialised
from ..model.extensions import VECTOR as EXTENSIONS
from ..model.extensions import apply_stops, command_rotors, friction, rk4_step_extended, stop
from ..model.params import (
    GRAVITY,
    INV_J_EPS,
    INV_J_PSI,
    INV_J_THETA,
    PITCH_GAIN,
    ROLL_GAIN,
    YAW_GAIN,
)
from ..model.plant import ROTATE_MAX, rk4_step, rotate_small
from ..model.sensors import ESTIMATOR, sense
from ..model.sensors import VECTOR as SENSORS
from .kernels import (
    _J_SAMPLE,
    _J_STATE,
    _J_VALUE,
    _MAX_ERROR,
    _ROTORS,
    _W_AXIS,
    _W_END,
    _W_START,
    _W_VALUE,
    _batch_results,
    _state_status,
    _stop_status,
)
from .status import COMPLETED, NON_FINITE_CONTROL, PITCH_ERROR, ROLL_ERROR, YAW_ERROR

#: Runs per block (lanes of the vectorised loops): 16 ran ≈ 1.4× faster than 8 and as fast
#: as 32 on the 2-core AVX2 machine of ``benchmarks/README.md``.
LANES = LANE_WIDTH
_DELAY, _SENSORS_ON = SENSORS.at("delay"), SENSORS.at("on")
_EST_SIZE = ESTIMATOR.size


@njit(cache=True, inline="always")
def _copy(dst, src):
    """dst[:] = src for 1-D arrays of one length, element by element: an array assignment
    compiles numba's shape-mismatch message (several seconds of a lane batch's first
    compile)."""
    for i in range(dst.shape[0]):
        dst[i] = src[i]


@njit(cache=True, inline="always")
def _copy2(dst, src):
    """``_copy`` for 2-D arrays of one shape."""
    for i in range(dst.shape[0]):
        for j in range(dst.shape[1]):
            dst[i, j] = src[i, j]


@njit(cache=True, inline="always")
def hold_terms(C, P, j, u1, u2, t0, t1, t2):
    """The terms ``plant.rk4_step`` holds over a sample, into lane j of C (6, LANES) (see
    ``_rk4_lanes``), from the lane's plant P[j] (``params.VECTOR``), inputs u1, u2 [N] and
    torques t0, t1, t2 [N m]: the same products as ``rk4_step``."""
    C[0, j], C[1, j], C[2, j] = P[j, GRAVITY], P[j, ROLL_GAIN] * u1, P[j, YAW_GAIN] * u1
    C[3, j], C[4, j] = t0 * P[j, INV_J_EPS], t1 * P[j, INV_J_PSI]
    C[5, j] = P[j, PITCH_GAIN] * u2 + t2 * P[j, INV_J_THETA]


@njit(cache=True, inline="always")
def _bad(angle, d):
    """1 if the core sin/cos at ``angle`` or the rotation by ``d`` is outside its range."""
    return 1 if abs(angle) > vmath.SINCOS_MAX or abs(d) > ROTATE_MAX else 0


@njit(cache=True)
def _rk4_lanes(X, C, h):
    """One RK4 step of ``h`` seconds of Eq. 1 for every lane of X (6, LANES), in place.

    C (6, LANES) holds per lane the held terms of ``plant.rk4_step`` [G/J_ε, L_a u1/J_ε,
    L_a u1/J_ψ, τ_ε/J_ε, τ_ψ/J_ψ, θ̈]; the arithmetic is ``rk4_step``'s, operation for
    operation, with the unguarded ``vmath.sincos_core`` and ``plant.rotate_small`` (no
    branch, no call: the loop vectorises). Returns how many arguments were outside their
    range; the caller then redoes the step with ``rk4_step`` itself.
    """
    bad = 0
    k = 0.5 * h
    w = h / 6.0
    for j in range(X.shape[1]):  # a trip count known only at run time: LLVM's loop vectoriser
        c_g, c_eps, c_psi, t_eps, t_psi, ddt = C[0, j], C[1, j], C[2, j], C[3, j], C[4, j], C[5, j]
        e0, s0, t0, de0, ds0, dt0 = X[0, j], X[1, j], X[2, j], X[3, j], X[4, j], X[5, j]
        se0, ce0 = vmath.sincos_core(e0)
        st0, ct0 = vmath.sincos_core(t0)
        a1 = c_g * ce0 + c_eps * ct0 + t_eps
        b1 = c_psi * ce0 * st0 + t_psi
        de2, ds2, dt2 = de0 + k * a1, ds0 + k * b1, dt0 + k * ddt
        ce, _ = rotate_small(ce0, se0, k * de0)
        ct, st = rotate_small(ct0, st0, k * dt0)
        a2, b2 = c_g * ce + c_eps * ct + t_eps, c_psi * ce * st + t_psi
        de3, ds3 = de0 + k * a2, ds0 + k * b2
        ce, _ = rotate_small(ce0, se0, k * de2)
        ct, st = rotate_small(ct0, st0, k * dt2)
        a3, b3 = c_g * ce + c_eps * ct + t_eps, c_psi * ce * st + t_psi
        de4, ds4, dt4 = de0 + h * a3, ds0 + h * b3, dt0 + h * ddt
        ce, _ = rotate_small(ce0, se0, h * de3)
        ct, st = rotate_small(ct0, st0, h * dt2)
        a4, b4 = c_g * ce + c_eps * ct + t_eps, c_psi * ce * st + t_psi
        X[0, j] = e0 + w * (de0 + 2.0 * de2 + 2.0 * de3 + de4)
        X[1, j] = s0 + w * (ds0 + 2.0 * ds2 + 2.0 * ds3 + ds4)
        X[2, j] = t0 + w * (dt0 + 4.0 * dt2 + dt4)
        X[3, j] = de0 + w * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        X[4, j] = ds0 + w * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
        X[5, j] = dt0 + h * ddt
        bad += _bad(e0, k * de0) + _bad(t0, k * dt0) + _bad(e0, k * de2) + _bad(t0, k * dt2)
        bad += _bad(e0, h * de3) + _bad(t0, h * dt2)
    return bad


@njit(cache=True)
def _integrate(X, C, U, TAU, P, h, substeps, backup):
    """``substeps`` RK4 steps of every lane of X (8, LANES; rows 0-5 are Eq. 1's state); if an
    argument left the vectorised core's range, the sample is redone from its start lane by
    lane with ``plant.rk4_step`` (U (2, LANES) inputs, TAU (3, LANES) torques, P (LANES, 7)
    plants; ``backup`` (8, LANES): scratch)."""
    _copy2(backup, X)
    bad = 0
    for _ in range(substeps):
        bad += _rk4_lanes(X, C, h)
    if bad == 0:
        return
    _copy2(X, backup)
    x, tau = np.empty(6), np.empty(3)
    for j in range(X.shape[1]):
        _copy(x[:], X[:6, j])
        _copy(tau[:], TAU[:, j])
        for _ in range(substeps):
            rk4_step(x, U[0, j], U[1, j], tau, P[j], h)
        _copy(X[:6, j], x)


_EXT_ON, _LAG, _GYRO, _RESTITUTION, _VISC, _COUL, _WS, _ROLL_STOPS, _PITCH_STOPS = (
    EXTENSIONS.at(f) for f in ("on", "rotor_lag", "gyroscopic", "restitution", "viscous",
                               "coulomb", "coulomb_velocity", "roll_stops", "pitch_stops")
)  # fmt: skip
#: Rows of the held terms H (·, LANES) of the extended plant's lanes: the rotor commands
#: [N], the torques [N m], the plant (``params.VECTOR``) and the extensions (``VECTOR``). One
#: array, so the vectorised loop reads two arrays (Z and H) as ``_rk4_lanes`` does.
_H_CMD, _H_TAU, _H_PLANT, _H_EXT = 0, 2, 5, 12
_H_ROWS = _H_EXT + EXTENSIONS.size
#: The lane's model parameters as a tuple (``_model``): the plant in ``params.VECTOR`` order
#: (so GRAVITY … INV_J_THETA index it), then these extensions.
_T_LAG, _T_WS, _T_GYRO, _T_VISC, _T_COUL = 7, 8, 9, 10, 13


@njit(cache=True, inline="always")
def _rates_extended(z, cmd_front, cmd_back, t0, t1, t2, m):
    """``extensions.derivatives`` of one lane at the stage state z (an 8-tuple), commands [N]
    and torques [N m] held, model parameters m (a tuple, ``_T_*``): the same operations in
    the same order, its branches as selects and sin/cos from the unguarded
    ``vmath.sincos_core``. Returns dz/dt as an 8-tuple. (Scalars and tuples only: an array
    argument of an inlined function costs reference counts in the loop, which then stays
    scalar.)"""
    lag = m[_T_LAG]
    lagging = lag > 0
    f_front = z[6] if lagging else cmd_front
    f_back = z[7] if lagging else cmd_back
    u1, u2 = f_front + f_back, f_front - f_back
    s_eps, c_eps = vmath.sincos_core(z[0])
    s_theta, c_theta = vmath.sincos_core(z[2])
    d_eps, d_psi, d_theta = z[3], z[4], z[5]
    ws, v, c = m[_T_WS], _T_VISC, _T_COUL
    dd_eps = m[GRAVITY] * c_eps + m[ROLL_GAIN] * c_theta * u1
    dd_eps += (t0 - friction(d_eps, m[v], m[c], ws)) * m[INV_J_EPS]
    fr_psi = friction(d_psi, m[v + 1], m[c + 1], ws)
    dd_psi = m[YAW_GAIN] * c_eps * s_theta * u1 + (t1 - fr_psi) * m[INV_J_PSI]
    gyro = m[_T_GYRO] != 0.0
    gyro_eps = dd_eps - (m[INV_J_EPS] / m[INV_J_PSI]) * s_eps * c_eps * d_psi * d_psi
    gyro_psi = dd_psi / (c_eps * c_eps) + 2.0 * (s_eps / c_eps) * d_eps * d_psi
    dd_eps = gyro_eps if gyro else dd_eps
    dd_psi = gyro_psi if gyro else dd_psi
    fr_theta = friction(d_theta, m[v + 2], m[c + 2], ws)
    dd_theta = m[PITCH_GAIN] * u2 + (t2 - fr_theta) * m[INV_J_THETA]
    r_front = (cmd_front - z[6]) / lag if lagging else 0.0
    r_back = (cmd_back - z[7]) / lag if lagging else 0.0
    return d_eps, d_psi, d_theta, dd_eps, dd_psi, dd_theta, r_front, r_back


@njit(cache=True, inline="always")
def _stage(z, c, r):
    """z + c r of two 8-tuples (the RK4 stage state)."""
    return (z[0] + c * r[0], z[1] + c * r[1], z[2] + c * r[2], z[3] + c * r[3],
            z[4] + c * r[4], z[5] + c * r[5], z[6] + c * r[6], z[7] + c * r[7])  # fmt: skip


@njit(cache=True, inline="always")
def _update(z, w, r1, r2, r3, r4):
    """The RK4 update z + w (r1 + 2 r2 + 2 r3 + r4) of two 8-tuples (constant indices only: a
    tuple index passed as an argument compiles to a call, and the loop stays scalar)."""
    return (
        z[0] + w * (r1[0] + 2.0 * r2[0] + 2.0 * r3[0] + r4[0]),
        z[1] + w * (r1[1] + 2.0 * r2[1] + 2.0 * r3[1] + r4[1]),
        z[2] + w * (r1[2] + 2.0 * r2[2] + 2.0 * r3[2] + r4[2]),
        z[3] + w * (r1[3] + 2.0 * r2[3] + 2.0 * r3[3] + r4[3]),
        z[4] + w * (r1[4] + 2.0 * r2[4] + 2.0 * r3[4] + r4[4]),
        z[5] + w * (r1[5] + 2.0 * r2[5] + 2.0 * r3[5] + r4[5]),
        z[6] + w * (r1[6] + 2.0 * r2[6] + 2.0 * r3[6] + r4[6]),
        z[7] + w * (r1[7] + 2.0 * r2[7] + 2.0 * r3[7] + r4[7]),
    )


@njit(cache=True, inline="always")
def _bad_angles(z):
    """How many of ε, θ of the stage state z are outside the core sin/cos range."""
    return (1 if abs(z[0]) > vmath.SINCOS_MAX else 0) + (1 if abs(z[2]) > vmath.SINCOS_MAX else 0)


@njit(cache=True, error_model="numpy")  # a division by 0 gives inf, not a raise (a branch)
def _rk4_lanes_extended(V, h):
    """``extensions.rk4_step_extended`` of ``h`` [s] for every lane, in place: classic RK4 on
    the extended state Z (8, LANES) with the held terms H (_H_ROWS, LANES: rotor commands,
    torques, plant, extensions), then the joint stops (``extensions.stop``); the same
    operations in the same order, branch-free (the loop vectorises). V is Z then H, flat
    (row r, lane j at r·LANES + j), indexed directly: one object at constant offsets, which
    LLVM can vectorise without alias checks (with separate arrays of run-time strides it needs
    more than it allows, and a reshape hides the strides). Returns how many sin/cos arguments
    were outside ``vmath.SINCOS_MAX``; the caller then redoes the step with
    ``rk4_step_extended`` itself."""
    bad = 0
    k = 0.5 * h
    w = h / 6.0
    n = LANES
    c, t, p, e = (8 + _H_CMD) * n, (8 + _H_TAU) * n, (8 + _H_PLANT) * n, (8 + _H_EXT) * n
    for j in range(n):
        cf, cb = V[c + j], V[c + n + j]
        t0, t1, t2 = V[t + j], V[t + n + j], V[t + 2 * n + j]
        z = (V[j], V[n + j], V[2 * n + j], V[3 * n + j], V[4 * n + j], V[5 * n + j],
             V[6 * n + j], V[7 * n + j])  # fmt: skip
        m = (V[p + j], V[p + n + j], V[p + 2 * n + j], V[p + 3 * n + j], V[p + 4 * n + j],
             V[p + 5 * n + j], V[p + 6 * n + j], V[e + _LAG * n + j], V[e + _WS * n + j],
             V[e + _GYRO * n + j], V[e + _VISC * n + j], V[e + (_VISC + 1) * n + j],
             V[e + (_VISC + 2) * n + j], V[e + _COUL * n + j], V[e + (_COUL + 1) * n + j],
             V[e + (_COUL + 2) * n + j])  # fmt: skip
        r1 = _rates_extended(z, cf, cb, t0, t1, t2, m)
        z2 = _stage(z, k, r1)
        r2 = _rates_extended(z2, cf, cb, t0, t1, t2, m)
        z3 = _stage(z, k, r2)
        r3 = _rates_extended(z3, cf, cb, t0, t1, t2, m)
        z4 = _stage(z, h, r3)
        r4 = _rates_extended(z4, cf, cb, t0, t1, t2, m)
        eps, psi, theta, d_eps, d_psi, d_theta, f_front, f_back = _update(z, w, r1, r2, r3, r4)
        rest = V[e + _RESTITUTION * n + j]
        roll, pitch = e + _ROLL_STOPS * n + j, e + _PITCH_STOPS * n + j
        eps, d_eps = stop(eps, d_eps, V[roll], V[roll + n], V[roll + 2 * n], rest)
        theta, d_theta = stop(theta, d_theta, V[pitch], V[pitch + n], V[pitch + 2 * n], rest)
        V[j], V[n + j], V[2 * n + j], V[3 * n + j] = eps, psi, theta, d_eps
        V[4 * n + j], V[5 * n + j], V[6 * n + j], V[7 * n + j] = d_psi, d_theta, f_front, f_back
        bad += _bad_angles(z) + _bad_angles(z2) + _bad_angles(z3) + _bad_angles(z4)
    return bad


@njit(cache=True)
def _integrate_extended(V, Z, H, h, substeps, backup, live):
    """``substeps`` steps of ``_rk4_lanes_extended`` (Z, H: the views of V); if an argument
    left the core's range, the sample is redone from its start lane by lane (the live ones)
    with ``rk4_step_extended`` (guarded trig). ``backup`` (8, LANES): scratch."""
    _copy2(backup, Z)
    bad = 0
    for _ in range(substeps):
        bad += _rk4_lanes_extended(V, h)
    if bad == 0:
        return
    _copy2(Z, backup)
    z, tau, work = np.empty(8), np.empty(3), np.empty((5, 8))
    p, ext = np.empty(_H_EXT - _H_PLANT), np.empty(_H_ROWS - _H_EXT)
    for j in range(Z.shape[1]):
        if not live[j]:
            continue
        _copy(z[:], Z[:, j])
        _copy(tau[:], H[_H_TAU : _H_TAU + 3, j])
        _copy(p[:], H[_H_PLANT:_H_EXT, j])
        _copy(ext[:], H[_H_EXT:, j])
        for _ in range(substeps):
            rk4_step_extended(z, H[_H_CMD, j], H[_H_CMD + 1, j], tau, p, ext, h, work)
        Z[:, j] = z


@njit(cache=True, inline="always")
def _accumulate(acc, pend, j, k, dt, e0, e1, e2, v1, v2, u2, sat, clipped):
    """Sample k of lane j is recorded: add sample k − 1's terms (held in ``pend``) to the
    metric sums ``acc`` and hold sample k's (errors [rad], v1, v2, u2 [N], the saturation
    and motor-clipping flags). The same additions in the same order as ``tracking_metrics``
    makes from the recorded series (the last sample's weight is known only when the run
    ends, hence the one-sample delay)."""
    if k > 0:
        w = 0.5 * dt if k == 1 else dt
        for a in range(3):
            acc[j, a] += w * pend[j, a] * pend[j, a]
        for a in range(3, 6):
            acc[j, a] += dt * pend[j, a] * pend[j, a]
        acc[j, 12] += pend[j, 6]
        acc[j, 13] += pend[j, 7]
    acc[j, 6] = max(acc[j, 6], abs(e0))
    acc[j, 7] = max(acc[j, 7], abs(e1))
    acc[j, 8] = max(acc[j, 8], abs(e2))
    pend[j, 0], pend[j, 1], pend[j, 2] = e0, e1, e2
    pend[j, 3], pend[j, 4], pend[j, 5], pend[j, 6], pend[j, 7] = v1, v2, u2, sat, clipped


@njit(cache=True, inline="always")
def _finish(acc, pend, j, n_rec, dt, out):
    """``tracking_metrics`` of a run of ``n_rec`` recorded samples from its sums."""
    out[:] = np.nan
    if n_rec < 2:
        return
    for a in range(3):
        acc[j, a] += 0.5 * dt * pend[j, a] * pend[j, a]
    span = (n_rec - 1) * dt
    for a in range(9):
        out[a] = acc[j, a]
    for a in range(3):
        out[9 + a] = math.sqrt(out[a] / span)
    out[12] = acc[j, 12] / (n_rec - 1)
    out[13] = acc[j, 13] / (n_rec - 1)


def _make_blocks(kind: int, extended: bool):
    """``run_blocks`` of controller kind ``kind`` on one plant: the extended model if
    ``extended``, else Eq. 1. Constants of the closure, so it compiles only that kind's
    controller step and that plant's code (a cold batch of the ideal plant does not compile
    the extended RK4). Not cached on their own: they compile only inside ``batch`` /
    ``batch_serial`` (``_make_batch``), whose disk cache holds them."""

    @njit
    @specialised(kind, extended)
    def block(first, tables, timing, n_sig, series, status, samples, metrics):
        """Runs first .. first + LANES − 1 (those < N) of a batch as one block of lanes.

        Each sample: every live lane starts its sample (jumps, bounds, measurement,
        sensors); the controller runs for all lanes at once (``adaptive_step_lanes``) when
        the kind has a lane form and every |ε| is inside ``vmath.SINCOS_MAX``, else lane by
        lane through ``dispatch.kind_step``; every live lane then ends its sample (input and
        error checks, recording, the held terms of the plant); the plant integrates all
        lanes together.

        The plant is the extended one (``extensions.rk4_step_extended`` on lanes) if
        ``extended`` (a constant of the closure: numba prunes the other plant's code), else
        Eq. 1; every run of the batch is of that plant. Extended runs add, per lane and as
        ``kernels._begin_sample`` / ``_advance`` do, the joint stops after the jumps, the
        time-on-stop rule, the motor limits and rotor-lag start (``command_rotors``) and the
        motor-clipping metric."""
        N, n = tables.plants.shape[0], tables.references.shape[1]
        n_ext = tables.extensions.shape[0]
        keep = series.x.shape[0] == N
        m = min(LANES, N - first)
        dt, substeps, limits = timing.dt, timing.substeps, timing.limits
        h = dt / substeps
        # the state X (8, LANES) and, for the extended plant, the held terms H (commands, τ,
        # plant, extensions) as views of one array (see _rk4_lanes_extended)
        V = np.zeros((8 + _H_ROWS) * LANES)
        X, H = V[: 8 * LANES].reshape((8, LANES)), V[8 * LANES :].reshape((_H_ROWS, LANES))
        C, backup = np.zeros((6, LANES)), np.empty((8, LANES))
        U, TAU, P = np.zeros((2, LANES)), np.zeros((3, LANES)), np.zeros((LANES, 7))
        since = np.full((LANES, 2), -1)  # the sample each lane came onto each joint stop
        Y, R = np.zeros((6, LANES)), np.zeros((6, LANES))
        live = np.zeros(LANES, np.bool_)
        live[:m] = True
        n_state, n_par = tables.control_state.shape[1], tables.control_params.shape[1]
        ST, CP = np.zeros((n_state, LANES)), np.zeros((n_par, LANES))
        delays = np.zeros(m, np.int64)
        sensing = np.zeros(m, np.bool_)
        refs, dists = np.zeros(m, np.int64), np.zeros(m, np.int64)
        acc, pend = np.zeros((LANES, 14)), np.zeros((LANES, 8))
        sig = np.zeros((LANES, max(n_sig, 1)))  # the signals of the lanes' current sample
        laned = kind == ADAPTIVE
        W = np.zeros(LANE_ROWS * LANES if laned else 0)
        for j in range(LANES):
            i = first + min(j, m - 1)  # masked lanes compute on a copy of the last run
            _copy(X[:6, j], tables.x0[i])
            _copy(H[_H_PLANT:_H_EXT, j], tables.plants[i])
            _copy(H[_H_EXT:, j], tables.extensions[i % n_ext])
            _copy(ST[:, j], tables.control_state[i])
            _copy(CP[:, j], tables.control_params[i])
            if laned:
                for c in range(n_par):
                    W[(LANE_CP + c) * LANES + j] = CP[c, j]
                for c in range(n_state):
                    W[(LANE_ST + c) * LANES + j] = ST[c, j]
                limit = CP[_PITCH_LIMIT, j]  # inf (none): never used, and math.cos(inf) raises
                W[LANE_COS * LANES + j] = math.cos(limit) if math.isfinite(limit) else 1.0
            if j < m:
                sens = tables.sensors[i % tables.sensors.shape[0]]
                delays[j], sensing[j] = int(sens[_DELAY]), sens[_SENSORS_ON] != 0.0
                refs[j], dists[j] = i % tables.references.shape[0], i % tables.jumps.shape[0]
                _copy(P[j], tables.plants[i])
        est = np.zeros((m, _EST_SIZE))
        line = np.zeros((m, delays.max() + 1, 6))
        jumps, offsets, torques, references = (
            tables.jumps,
            tables.offsets,
            tables.torques,
            tables.references,
        )
        z, y, state, aux = np.empty(8), np.empty(6), np.empty(n_state), np.empty(3)
        for k in range(n):
            in_range = True
            for j in range(m):
                if not live[j]:
                    continue
                i, d, q = first + j, dists[j], refs[j]
                for c in range(8):
                    z[c] = X[c, j]
                for r in range(jumps.shape[1]):
                    if jumps[d, r, _J_SAMPLE] == k:
                        z[int(jumps[d, r, _J_STATE])] += jumps[d, r, _J_VALUE]
                if extended:
                    apply_stops(z, tables.extensions[i % n_ext])
                for c in range(8):
                    X[c, j] = z[c]
                code = _state_status(z, limits)
                if extended and code == COMPLETED:
                    code = _stop_status(z, k, tables.extensions[i % n_ext], limits, since[j])
                if code == COMPLETED:
                    for c in range(6):
                        y[c] = z[c]
                    for r in range(offsets.shape[1]):
                        if offsets[d, r, _W_START] <= k < offsets[d, r, _W_END]:
                            y[int(offsets[d, r, _W_AXIS])] += offsets[d, r, _W_VALUE]
                    if sensing[j]:
                        s = i % tables.sensors.shape[0]
                        sense(y, k, tables.sensors[s], tables.noise[i % tables.noise.shape[0]],
                              est[j], line[j, : delays[j] + 1], dt)  # fmt: skip
                    for c in range(6):
                        Y[c, j] = y[c]
                        R[c, j] = references[q, k, c]
                    if laned:
                        for c in range(6):
                            W[(LANE_Y + c) * LANES + j] = Y[c, j]
                            W[(LANE_R + c) * LANES + j] = R[c, j]
                    in_range = in_range and abs(y[0]) <= vmath.SINCOS_MAX
                    continue
                status[i], samples[i] = code, k
                _finish(acc, pend, j, k, dt, metrics[i])
                live[j] = False
            if laned and in_range:
                adaptive_step_lanes(W, LANES)
            for j in range(m):
                if not live[j]:
                    continue
                i, d = first + j, dists[j]
                if laned and in_range:
                    for c in range(n_sig):
                        sig[j, c] = W[(LANE_SIG + c) * LANES + j]
                    u1, u2 = W[LANE_OUT * LANES + j], W[(LANE_OUT + 1) * LANES + j]
                else:
                    for c in range(6):
                        y[c] = Y[c, j]
                    for c in range(n_state):
                        state[c] = W[(LANE_ST + c) * LANES + j] if laned else ST[c, j]
                    u1, u2 = kind_step(kind, tables.control_params[i], state, y,
                                             references[refs[j], k], sig[j])  # fmt: skip
                    for c in range(n_state):
                        if laned:
                            W[(LANE_ST + c) * LANES + j] = state[c]
                        else:
                            ST[c, j] = state[c]
                if keep:  # as the scalar loop's controller, also at a sample that ends the run
                    for c in range(n_sig):
                        series.signals[i, k, c] = sig[j, c]
                if not (math.isfinite(u1) and math.isfinite(u2)):
                    code = NON_FINITE_CONTROL
                else:
                    code = COMPLETED
                    bound = limits[_MAX_ERROR]
                    if abs(X[0, j] - R[0, j]) > bound:
                        code = ROLL_ERROR
                    elif abs(X[1, j] - R[1, j]) > bound:
                        code = YAW_ERROR
                    elif abs(X[2, j] - sig[j, 2]) > bound:
                        code = PITCH_ERROR
                if code == COMPLETED:
                    if (
                        extended
                    ):  # motor limits, rotor lag from the first command (kernels._advance)
                        z[6], z[7] = X[6, j], X[7, j]
                        ext = tables.extensions[i % n_ext]
                        H[_H_CMD, j], H[_H_CMD + 1, j] = command_rotors(z, k, u1, u2, ext, aux)
                        X[6, j], X[7, j] = z[6], z[7]
                    else:
                        aux[0], aux[1], aux[2] = 0.5 * (u1 + u2), 0.5 * (u1 - u2), 0.0
                    _accumulate(acc, pend, j, k, dt, X[0, j] - R[0, j], X[1, j] - R[1, j],
                                X[2, j] - sig[j, 2], sig[j, 0], sig[j, 1], u2, sig[j, 3],
                                aux[2])  # fmt: skip
                    if keep:
                        for c in range(6):
                            series.x[i, k, c] = X[c, j]
                            series.aux[i, k, c] = Y[c, j]
                        series.u[i, k, 0], series.u[i, k, 1] = u1, u2
                        for c in range(3):
                            series.aux[i, k, _ROTORS + c] = aux[c]
                    U[0, j], U[1, j] = u1, u2
                    t0 = t1 = t2 = 0.0
                    for r in range(torques.shape[1]):
                        if torques[d, r, _W_START] <= k < torques[d, r, _W_END]:
                            axis, value = int(torques[d, r, _W_AXIS]), torques[d, r, _W_VALUE]
                            if axis == 0:
                                t0 += value
                            elif axis == 1:
                                t1 += value
                            else:
                                t2 += value
                    hold_terms(C, P, j, u1, u2, t0, t1, t2)
                    TAU[0, j], TAU[1, j], TAU[2, j] = t0, t1, t2
                    H[_H_TAU, j], H[_H_TAU + 1, j], H[_H_TAU + 2, j] = t0, t1, t2
                    if k < n - 1:
                        continue
                    code, stop = COMPLETED, n
                else:
                    stop = k
                status[i], samples[i] = code, stop
                _finish(acc, pend, j, stop, dt, metrics[i])
                live[j] = False
            if k < n - 1 and live.any():
                for j in range(LANES):
                    if not live[j]:  # a masked lane: a benign state, nothing recorded
                        X[:, j] = 0.0
                        C[:, j] = 0.0
                        H[:_H_PLANT, j] = 0.0
                if extended:
                    _integrate_extended(V, X, H, h, substeps, backup, live)
                else:
                    _integrate(X, C, U, TAU, P, h, substeps, backup)

    @njit
    @specialised(kind, extended)
    def run_blocks(chunk, chunks, tables, timing, n_sig, series, status, samples, metrics):
        """Blocks chunk, chunk + chunks, … of a batch."""
        N = tables.plants.shape[0]
        for b in range(chunk, (N + LANES - 1) // LANES, chunks):
            block(b * LANES, tables, timing, n_sig, series, status, samples, metrics)

    return run_blocks


_blocks_of = functools.cache(_make_blocks)


def blocks(kind, extended, chunk, chunks, tables, timing, n_sig, series, status, samples,
           metrics):  # fmt: skip
    """``_make_blocks(kind, extended)``'s ``run_blocks`` inside compiled code, for a kind and
    plant known when the caller compiles (a closure's constants): the caller's closure then
    holds no dispatcher, which would change numba's cache key in every process (a dispatcher
    pickles with a random id) and defeat the disk cache."""
    return _blocks_of(kind, extended)(chunk, chunks, tables, timing, n_sig, series, status,
                                      samples, metrics)  # fmt: skip


@overload(blocks, prefer_literal=True)
def _blocks(kind, extended, chunk, chunks, tables, timing, n_sig, series, status, samples,
            metrics):  # fmt: skip
    if not isinstance(kind, types.IntegerLiteral) or not isinstance(extended, types.BooleanLiteral):
        raise TypingError("blocks needs a constant kind and plant")
    run_blocks = _blocks_of(kind.literal_value, extended.literal_value)

    @specialised(kind.literal_value, extended.literal_value)
    def impl(kind, extended, chunk, chunks, tables, timing, n_sig, series, status, samples,
             metrics):  # fmt: skip
        run_blocks(chunk, chunks, tables, timing, n_sig, series, status, samples, metrics)

    return impl


def _make_batch(kind: int, extended: bool):
    """The parallel and serial lane batch of controller kind ``kind`` on one plant; their
    closure holds only the two constants, so numba's disk cache serves them in every
    process."""

    @njit(cache=True, parallel=True)
    @specialised(kind, extended)
    def batch(tables, timing, n_sig, series, chunks):
        """Blocks of LANES runs dealt to ``chunks`` parallel chunks; returns (status (N,),
        samples (N,), metrics (N, M))."""
        status, samples, metrics = _batch_results(tables.plants.shape[0])
        n_blocks = (tables.plants.shape[0] + LANES - 1) // LANES
        chunks = max(1, min(n_blocks, chunks))
        for c in prange(chunks):
            blocks(kind, extended, c, chunks, tables, timing, n_sig, series, status, samples,
                   metrics)  # fmt: skip
        return status, samples, metrics

    @njit(cache=True)
    @specialised(kind, extended)
    def batch_serial(tables, timing, n_sig, series, chunks):
        """``batch`` on one thread (same results)."""
        status, samples, metrics = _batch_results(tables.plants.shape[0])
        blocks(kind, extended, 0, 1, tables, timing, n_sig, series, status, samples, metrics)
        return status, samples, metrics

    return batch, batch_serial


_batch_of = functools.cache(_make_batch)


def batch_for(kind: int, extended: bool, parallel: bool):
    """``kernels.batch_for`` on lanes: ``batch_for(kind, extended, parallel)(tables, timing,
    n_sig, series, chunks)`` runs blocks of LANES runs (on numba's threads in ``chunks``
    chunks if ``parallel``) and returns (status (N,), samples (N,), metrics (N, M)). Every
    run must be of one plant, ideal or extended as ``extended`` says
    (``engine.simulate_batch`` splits a mixed batch)."""
    return _batch_of(check_kind(kind), bool(extended))[0 if parallel else 1]
