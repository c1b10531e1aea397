"""Equations of motion of the 3-DOF helicopter (Eq. 1) and their RK4 integration.

    J_ε ε̈ = G cos ε + L_a cos θ · u1 + τ_ε        (1a)
    J_ψ ψ̈ = L_a cos ε sin θ · u1 + τ_ψ             (1b)
    J_θ θ̈ = L_h · u2 + τ_θ                          (1c)

State x = [ε, ψ, θ, ε̇, ψ̇, θ̇] [rad, rad/s]; input u = [u1, u2] [N]; τ are external torques
[N m] (zero in the paper). ``p`` is ``HeliParams.vector()``: [G, L_a, L_h, J_ε, J_ψ, J_θ].
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .params import HeliParams


@njit(cache=True)
def accelerations(eps, theta, u1, u2, tau_eps, tau_psi, tau_theta, p):
    """(ε̈, ψ̈, θ̈) of Eq. 1 [rad/s²] for the compiled loops."""
    cos_eps = math.cos(eps)
    dd_eps = (p[0] * cos_eps + p[1] * math.cos(theta) * u1 + tau_eps) / p[3]
    dd_psi = (p[1] * cos_eps * math.sin(theta) * u1 + tau_psi) / p[4]
    dd_theta = (p[2] * u2 + tau_theta) / p[5]
    return dd_eps, dd_psi, dd_theta


@njit(cache=True)
def rk4_step(x, u1, u2, tau, p, h):
    """Advance the state ``x`` (6,) in place by one RK4 step of ``h`` seconds, u and τ held."""
    e0, s0, t0, de0, ds0, dt0 = x[0], x[1], x[2], x[3], x[4], x[5]
    a1, b1, c1 = accelerations(e0, t0, u1, u2, tau[0], tau[1], tau[2], p)
    k = 0.5 * h
    a2, b2, c2 = accelerations(e0 + k * de0, t0 + k * dt0, u1, u2, tau[0], tau[1], tau[2], p)
    de2, ds2, dt2 = de0 + k * a1, ds0 + k * b1, dt0 + k * c1
    a3, b3, c3 = accelerations(e0 + k * de2, t0 + k * dt2, u1, u2, tau[0], tau[1], tau[2], p)
    de3, ds3, dt3 = de0 + k * a2, ds0 + k * b2, dt0 + k * c2
    a4, b4, c4 = accelerations(e0 + h * de3, t0 + h * dt3, u1, u2, tau[0], tau[1], tau[2], p)
    de4, ds4, dt4 = de0 + h * a3, ds0 + h * b3, dt0 + h * c3
    w = h / 6.0
    x[0] = e0 + w * (de0 + 2.0 * de2 + 2.0 * de3 + de4)
    x[1] = s0 + w * (ds0 + 2.0 * ds2 + 2.0 * ds3 + ds4)
    x[2] = t0 + w * (dt0 + 2.0 * dt2 + 2.0 * dt3 + dt4)
    x[3] = de0 + w * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    x[4] = ds0 + w * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
    x[5] = dt0 + w * (c1 + 2.0 * c2 + 2.0 * c3 + c4)


def rhs(x, u, p: HeliParams, tau=(0.0, 0.0, 0.0)) -> np.ndarray:
    """dx/dt of Eq. 1 for a state ``x`` (6,), input ``u`` (2,) and torques ``tau`` (3,)."""
    x = np.asarray(x, dtype=float)
    acc = accelerations(x[0], x[2], float(u[0]), float(u[1]), *map(float, tau), p.vector())
    return np.concatenate([x[3:6], acc])
