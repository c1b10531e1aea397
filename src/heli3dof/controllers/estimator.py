"""A rate estimator inside the controller: per-axis Kalman filters that know the input.

What a lab controller has is the encoder angles, late by ``delay`` samples, and the forces it
commanded. Per axis a ∈ {ε, ψ, θ} the filter tracks x = [angle, rate, d] with

    angle⁺ = angle + dt·rate + ½dt²(α + d),   rate⁺ = rate + dt(α + d),   d⁺ = d

where α is the acceleration the *nominal* model (a prior: Table 1 or Quanser values, never
the simulated plant) gives for the rotor forces the controller commanded, and d a random-walk
acceleration that absorbs what the prior misses (friction, mass and gravity errors). The
model accelerations (Eq. 1, with the gyroscopic terms when ``gyroscopic``):

    α_ε = (G cos ε + L_a cos θ u1)/J_ε − (J_ψ/J_ε) sin ε cos ε ψ̇²
    α_ψ = L_a cos ε sin θ u1 / (J_ψ cos² ε) + 2 tan ε ε̇ ψ̇
    α_θ = L_h u2 / J_θ

with u1, u2 the mean rotor forces over the sample through the rotor-lag prior τ:
F⁺ = c + (F − c) e^{−dt/τ}, mean F̄ = c + (F − c)(τ/dt)(1 − e^{−dt/τ}) for the command c
(clipped to the motor limits). The gains are the steady-state Kalman gains of this model
(measurement variance q²/12 + σ² from the encoder resolution q and noise σ priors; process
noise: white acceleration of PSD ``accel_psd`` and a d random walk of PSD ``dist_psd``).

The measurement at sample k is the angle at k − D: the filter corrects its estimate of the
state at k − D, then predicts it forward through the D model accelerations it stored, so the
controller gets the estimate at k (the delay prior D ≤ ``MAX_DELAY``). |d| is held within
``dist_max`` (anti-windup of the filter's integrator).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from ..jit import inline_njit, njit
from ..layout import Layout
from ..model.sensors import steady_kalman_gain

#: Longest measurement delay [samples] the estimator compensates.
MAX_DELAY = 3
_SLOTS = MAX_DELAY + 1

#: Estimator parameters: Kalman gains (3 axes × [angle, rate, d]), delay prior D, model
#: prior [G, L_a, L_h, J_ε, J_ψ, J_θ] and gyroscopic flag, rotor-lag factors (e^{−dt/τ},
#: (τ/dt)(1 − e^{−dt/τ})), per-rotor force limits [N], bound on |d| per axis, dt.
EST_PARAMS = Layout(
    "estimator",
    ("est_gain", 9), ("est_delay", 1), ("est_model", 6), ("est_gyro", 1),
    ("est_lag", 2), ("est_force", 2), ("est_dmax", 3), ("est_dt", 1),
)  # fmt: skip
#: Estimator state: the delayed estimate z (3 axes × [angle, rate, d]), the ring of model
#: accelerations (slot × axis), rotor forces [F_f, F_b], started flag, sample counter, the
#: current estimate [ε, ψ, θ, ε̇, ψ̇, θ̇].
EST_STATE = Layout(
    "estimator state",
    ("est_z", 9), ("est_acc", 3 * _SLOTS), ("est_rotor", 2), ("est_started", 1),
    ("est_count", 1), ("est_xhat", 6),
)  # fmt: skip

_GAIN, _DELAY, _MODEL = (
    EST_PARAMS.at("est_gain"),
    EST_PARAMS.at("est_delay"),
    EST_PARAMS.at("est_model"),
)
_GYRO, _LAG, _FORCE = (
    EST_PARAMS.at("est_gyro"),
    EST_PARAMS.at("est_lag"),
    EST_PARAMS.at("est_force"),
)
_DMAX, _DT = EST_PARAMS.at("est_dmax"), EST_PARAMS.at("est_dt")
_Z, _ACC, _ROTOR = EST_STATE.at("est_z"), EST_STATE.at("est_acc"), EST_STATE.at("est_rotor")
_STARTED, _COUNT, _XHAT = (
    EST_STATE.at("est_started"),
    EST_STATE.at("est_count"),
    EST_STATE.at("est_xhat"),
)


def kalman_gains(dt, quanta, noise_std, accel_psd, dist_psd) -> np.ndarray:
    """(3, 3) steady-state Kalman filter gains [angle, rate, d] per axis (module docstring)."""
    return _kalman_gains(
        float(dt), *(tuple(map(float, v)) for v in (quanta, noise_std, accel_psd, dist_psd))
    ).copy()


@functools.lru_cache(maxsize=256)
def _kalman_gains(dt, quanta, noise_std, accel_psd, dist_psd) -> np.ndarray:
    a = np.array([[1.0, dt, 0.5 * dt * dt], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    c = np.array([[1.0, 0.0, 0.0]])
    gains = np.zeros((3, 3))
    for axis in range(3):
        qa, qd = accel_psd[axis], dist_psd[axis]
        q = qa * np.array([[dt**3 / 3, dt**2 / 2, 0.0], [dt**2 / 2, dt, 0.0], [0.0, 0.0, 0.0]])
        q[2, 2] = qd * dt
        r = max(quanta[axis] ** 2 / 12 + noise_std[axis] ** 2, 1e-14)
        what = f"estimator accel_psd {qa:g} / dist_psd {qd:g} (axis {axis})"
        gains[axis] = steady_kalman_gain(a, c, q + 1e-16 * np.eye(3), r, what)
    return gains


def estimator_params(
    dt, *, model, gyroscopic, rotor_lag, force_limits, delay, quanta, noise_std, accel_psd,
    dist_psd, dist_max,
) -> np.ndarray:  # fmt: skip
    """The estimator's parameter vector (``EST_PARAMS``). ``model`` is a ``HeliParams`` prior."""
    if not 0 <= delay <= MAX_DELAY:
        raise ValueError(f"estimator delay prior must be 0..{MAX_DELAY} samples, got {delay}")
    decay = math.exp(-dt / rotor_lag) if rotor_lag > 0 else 0.0
    mean = rotor_lag / dt * (1.0 - decay) if rotor_lag > 0 else 0.0
    return EST_PARAMS.pack(
        est_gain=kalman_gains(dt, quanta, noise_std, accel_psd, dist_psd).ravel(),
        est_delay=delay,
        est_model=[model.G, model.L_a, model.L_h, model.J_eps, model.J_psi, model.J_theta],
        est_gyro=float(gyroscopic), est_lag=[decay, mean], est_force=force_limits,
        est_dmax=dist_max, est_dt=dt,
    )  # fmt: skip


@njit(cache=True)
def model_accel(ep, eps, theta, d_eps, d_psi, u1, u2):
    """(α_ε, α_ψ, α_θ) of the nominal model (module docstring) [rad/s²]."""
    g, la, lh = ep[_MODEL], ep[_MODEL + 1], ep[_MODEL + 2]
    je, jp, jt = ep[_MODEL + 3], ep[_MODEL + 4], ep[_MODEL + 5]
    c, s = math.cos(eps), math.sin(eps)
    a_e = (g * c + la * math.cos(theta) * u1) / je
    a_p = la * c * math.sin(theta) * u1 / jp
    if ep[_GYRO] != 0.0:
        a_e -= (jp / je) * s * c * d_psi * d_psi
        a_p = a_p / (c * c) + 2.0 * (s / c) * d_eps * d_psi
    return a_e, a_p, lh * u2 / jt


@inline_njit
def _predict(x, base, acc, dt, dmax):
    d = min(max(x[base + 2], -dmax), dmax)
    a = acc + d
    x[base] += dt * x[base + 1] + 0.5 * dt * dt * a
    x[base + 1] += dt * a
    x[base + 2] = d


@njit(cache=True)
def estimate(ep, es, y, xhat):
    """Correct the delayed estimate with the measured angles y[:3] and predict it to now.

    Writes the current estimate [ε, ψ, θ, ε̇, ψ̇, θ̇] into ``xhat`` (6,) and the state.
    """
    k = int(es[_COUNT])
    delay = int(ep[_DELAY])
    dt = ep[_DT]
    if es[_STARTED] == 0.0:
        for a in range(3):
            es[_Z + 3 * a], es[_Z + 3 * a + 1], es[_Z + 3 * a + 2] = y[a], 0.0, 0.0
        es[_STARTED] = 1.0
    elif k - delay >= 1:
        j = (k - delay - 1) % _SLOTS
        for a in range(3):
            base = _Z + 3 * a
            _predict(es, base, es[_ACC + 3 * j + a], dt, ep[_DMAX + a])
            innovation = y[a] - es[base]
            for i in range(3):
                es[base + i] += ep[_GAIN + 3 * a + i] * innovation
            es[base + 2] = min(max(es[base + 2], -ep[_DMAX + a]), ep[_DMAX + a])
    x = np.empty(9)
    x[:] = es[_Z : _Z + 9]
    for j in range(max(k - delay, 0), k):
        slot = j % _SLOTS
        for a in range(3):
            _predict(x, 3 * a, es[_ACC + 3 * slot + a], dt, ep[_DMAX + a])
    for a in range(3):
        xhat[a], xhat[3 + a] = x[3 * a], x[3 * a + 1]
        es[_XHAT + a], es[_XHAT + 3 + a] = xhat[a], xhat[3 + a]


@njit(cache=True)
def rotor_forces(ep, es):
    """The rotor forces (F_f, F_b) [N] the estimator believes act now."""
    return es[_ROTOR], es[_ROTOR + 1]


@njit(cache=True)
def disturbance(es, axis):
    """The estimated unmodelled acceleration d of ``axis`` (at k − D) [rad/s²]."""
    return es[_Z + 3 * axis + 2]


@njit(cache=True)
def commit(ep, es, xhat, cmd_front, cmd_back):
    """Record this sample's commands: the rotor forces over the sample through the lag prior,
    the model acceleration at the current estimate ``xhat``, and advance the sample counter."""
    lo, hi = ep[_FORCE], ep[_FORCE + 1]
    c_f, c_b = min(max(cmd_front, lo), hi), min(max(cmd_back, lo), hi)
    k = int(es[_COUNT])
    if k == 0 or ep[_LAG] == 0.0 and ep[_LAG + 1] == 0.0:
        es[_ROTOR], es[_ROTOR + 1] = c_f, c_b
    decay, mean = ep[_LAG], ep[_LAG + 1]
    if decay == 0.0:
        f_f, f_b = c_f, c_b
    else:
        f_f = c_f + (es[_ROTOR] - c_f) * mean
        f_b = c_b + (es[_ROTOR + 1] - c_b) * mean
        es[_ROTOR] = c_f + (es[_ROTOR] - c_f) * decay
        es[_ROTOR + 1] = c_b + (es[_ROTOR + 1] - c_b) * decay
    a_e, a_p, a_t = model_accel(ep, xhat[0], xhat[2], xhat[3], xhat[4], f_f + f_b, f_f - f_b)
    slot = k % _SLOTS
    es[_ACC + 3 * slot], es[_ACC + 3 * slot + 1], es[_ACC + 3 * slot + 2] = a_e, a_p, a_t
    es[_COUNT] = k + 1.0
