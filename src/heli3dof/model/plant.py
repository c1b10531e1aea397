"""Equations of motion of the 3-DOF helicopter (Eq. 1) and their RK4 integration.

    J_ε ε̈ = G cos ε + L_a cos θ · u1 + τ_ε        (1a)
    J_ψ ψ̈ = L_a cos ε sin θ · u1 + τ_ψ             (1b)
    J_θ θ̈ = L_h · u2 + τ_θ                          (1c)

State x = [ε, ψ, θ, ε̇, ψ̇, θ̇] [rad, rad/s]; input u = [u1, u2] [N]; τ are external torques
[N m] (zero in the paper). ``p`` is ``HeliParams.vector()`` (``params.VECTOR``):
[G/J_ε, L_a/J_ε, L_a/J_ψ, L_h/J_θ, 1/J_ε, 1/J_ψ, 1/J_θ].
"""

from __future__ import annotations

import math

import numpy as np

from .. import vmath
from ..jit import inline_njit, njit, specialised
from .params import (
    GRAVITY,
    INV_J_EPS,
    INV_J_PSI,
    INV_J_THETA,
    PITCH_GAIN,
    ROLL_GAIN,
    YAW_GAIN,
    HeliParams,
)


@njit(cache=True)
def accelerations(eps, theta, u1, u2, tau_eps, tau_psi, tau_theta, p):
    """(ε̈, ψ̈, θ̈) of Eq. 1 [rad/s²] for the plant vector ``p``."""
    cos_eps = math.cos(eps)
    dd_eps = p[GRAVITY] * cos_eps + p[ROLL_GAIN] * math.cos(theta) * u1 + tau_eps * p[INV_J_EPS]
    dd_psi = p[YAW_GAIN] * cos_eps * math.sin(theta) * u1 + tau_psi * p[INV_J_PSI]
    dd_theta = p[PITCH_GAIN] * u2 + tau_theta * p[INV_J_THETA]
    return dd_eps, dd_psi, dd_theta


# Taylor coefficients of cos d − 1 and sin d / d − 1 in powers of d².
_C = (-1 / 2, 1 / 24, -1 / 720, 1 / 40320, -1 / 3628800, 1 / 479001600)
_S = (-1 / 6, 1 / 120, -1 / 5040, 1 / 362880, -1 / 39916800, 1 / 6227020800)
#: |d| up to which ``rotate_small`` is exact to double rounding.
ROTATE_MAX = 0.1


@inline_njit
def rotate_small(c0, s0, d):
    """(cos, sin) of angle0 + d from c0 = cos angle0, s0 = sin angle0, for |d| ≤ ROTATE_MAX:
    cos d and sin d from their Taylor series to order 12/13 (truncation < 3e-21), branch-free
    (the lane kernel ``sim.lanes`` vectorises it)."""
    d2 = d * d
    c_hi, s_hi = _C[3] + d2 * (_C[4] + d2 * _C[5]), _S[3] + d2 * (_S[4] + d2 * _S[5])
    cd = 1.0 + d2 * (_C[0] + d2 * (_C[1] + d2 * (_C[2] + d2 * c_hi)))
    sd = 1.0 + d2 * (_S[0] + d2 * (_S[1] + d2 * (_S[2] + d2 * s_hi)))
    sd *= d
    return c0 * cd - s0 * sd, s0 * cd + c0 * sd


@njit(cache=True)
def _sincos_far(angle):
    """``vmath.sincos`` as a call: the rare branch of ``_rotate`` (six inlined copies of it
    made the first compile of ``rk4_step`` several seconds longer)."""
    return vmath.sincos(angle)


@inline_njit
def _rotate(c0, s0, angle0, d):
    """(cos, sin) of angle0 + d: ``rotate_small`` within one RK4 step, where the stage offsets
    d are small, which saves four of every five trigonometric evaluations; ``vmath`` beyond."""
    if abs(d) > ROTATE_MAX:
        s, c = _sincos_far(angle0 + d)
        return c, s
    return rotate_small(c0, s0, d)


def _make_rk4(sincos, rotate, tag):
    """``rk4`` with the trigonometric functions ``sincos`` (at the step's start) and ``rotate``
    (at the stages); one definition, two builds: guarded (``rk4_step``) and the unguarded
    cores (the lane kernel ``sim.lanes``, which counts the arguments outside their range)."""

    @inline_njit(cache=False)
    @specialised(tag)
    def rk4(x, c, h):
        """One RK4 step of ``h`` [s] of Eq. 1 from the state tuple x (6) with the held terms
        c (``held_terms``); returns (the new state tuple, how many trigonometric arguments
        were outside the unguarded cores' range).

        With u and τ held, θ̈ is constant over the step, so only ε̈ and ψ̈ are re-evaluated;
        the trigonometric functions at the stages come from those at the step's start by
        ``rotate``, which saves four of every five evaluations. Scalars and tuples only, no
        branch: inlined into a loop over lanes, it vectorises."""
        c_g, c_eps, c_psi, t_eps, t_psi, ddt = c
        e0, s0, t0, de0, ds0, dt0 = x
        se0, ce0 = sincos(e0)
        st0, ct0 = sincos(t0)
        k = 0.5 * h
        a1 = c_g * ce0 + c_eps * ct0 + t_eps
        b1 = c_psi * ce0 * st0 + t_psi
        de2, ds2, dt2 = de0 + k * a1, ds0 + k * b1, dt0 + k * ddt
        ce, _ = rotate(ce0, se0, e0, k * de0)
        ct, st = rotate(ct0, st0, t0, k * dt0)
        a2, b2 = c_g * ce + c_eps * ct + t_eps, c_psi * ce * st + t_psi
        de3, ds3 = de0 + k * a2, ds0 + k * b2
        ce, _ = rotate(ce0, se0, e0, k * de2)
        ct, st = rotate(ct0, st0, t0, k * dt2)
        a3, b3 = c_g * ce + c_eps * ct + t_eps, c_psi * ce * st + t_psi
        de4, ds4, dt4 = de0 + h * a3, ds0 + h * b3, dt0 + h * ddt
        ce, _ = rotate(ce0, se0, e0, h * de3)
        ct, st = rotate(ct0, st0, t0, h * dt2)
        a4, b4 = c_g * ce + c_eps * ct + t_eps, c_psi * ce * st + t_psi
        w = h / 6.0
        out = (
            e0 + w * (de0 + 2.0 * de2 + 2.0 * de3 + de4),
            s0 + w * (ds0 + 2.0 * ds2 + 2.0 * ds3 + ds4),
            t0 + w * (dt0 + 4.0 * dt2 + dt4),
            de0 + w * (a1 + 2.0 * a2 + 2.0 * a3 + a4),
            ds0 + w * (b1 + 2.0 * b2 + 2.0 * b3 + b4),
            dt0 + h * ddt,
        )
        bad = _bad(e0, k * de0) + _bad(t0, k * dt0) + _bad(e0, k * de2) + _bad(t0, k * dt2)
        return out, bad + _bad(e0, h * de3) + _bad(t0, h * dt2)

    return rk4


@inline_njit
def _bad(angle, d):
    """1 if the core sin/cos at ``angle`` or the rotation by ``d`` is outside its range."""
    return 1 if abs(angle) > vmath.SINCOS_MAX or abs(d) > ROTATE_MAX else 0


@inline_njit
def _rotate_core(c0, s0, angle0, d):
    return rotate_small(c0, s0, d)


#: ``_make_rk4``'s two builds: the guarded one and the cores' (valid when it returns bad = 0).
rk4_guarded = _make_rk4(vmath.sincos, _rotate, 0)
rk4_core = _make_rk4(vmath.sincos_core, _rotate_core, 1)


@inline_njit
def held_terms(u1, u2, t0, t1, t2, p):
    """The terms RK4 holds over a sample, from the inputs u1, u2 [N], torques t0, t1, t2 [N m]
    and the plant p (``params.VECTOR``, an array or a tuple): (G/J_ε, L_a u1/J_ε, L_a u1/J_ψ,
    τ_ε/J_ε, τ_ψ/J_ψ, θ̈)."""
    return (p[GRAVITY], p[ROLL_GAIN] * u1, p[YAW_GAIN] * u1, t0 * p[INV_J_EPS],
            t1 * p[INV_J_PSI], p[PITCH_GAIN] * u2 + t2 * p[INV_J_THETA])  # fmt: skip


@njit(cache=True)
def rk4_step(x, u1, u2, tau, p, h):
    """Advance the state ``x`` (6,) in place by one RK4 step of ``h`` seconds, u and τ held
    (``rk4_guarded``: sin and cos from ``vmath``, so the lane kernel gets the same bits)."""
    c = held_terms(u1, u2, tau[0], tau[1], tau[2], p)
    y, _ = rk4_guarded((x[0], x[1], x[2], x[3], x[4], x[5]), c, h)
    x[0], x[1], x[2], x[3], x[4], x[5] = y


def rhs(x, u, p: HeliParams, tau=(0.0, 0.0, 0.0)) -> np.ndarray:
    """dx/dt of Eq. 1 for a state ``x`` (6,), input ``u`` (2,) and torques ``tau`` (3,)."""
    x = np.asarray(x, dtype=float)
    t0, t1, t2 = map(float, tau)
    acc = accelerations(x[0], x[2], float(u[0]), float(u[1]), t0, t1, t2, p.vector())
    return np.concatenate([x[3:6], acc])
