"""Adaptive sliding-mode baseline through the same autopilot.

The paper compares with the adaptive SMC of Li et al. (2015b) but gives neither its
equations nor its gains; this law is ours, built on the same surfaces as the paper's
controller. Per axis • (θ against the pitch command θ_c of θ*):
    s = ė + λ e,   v = −K s − k̂ σ(s),   dk̂/dt = γ · max(|s| − δ, 0),   0 ≤ k̂ ≤ k_max
with σ(s) = sgn(s) ("sign", the discontinuous law whose chattering Fig. 9a shows) or
σ(s) = sat(s/Φ) ("boundary", a boundary layer of width Φ). k̂ adapts the switching gain
to the unknown gravity and coupling terms; δ is a dead zone that stops drift.
Default gains: the paper's surfaces and feedback (λ = η, K) except a slower yaw surface
(λ_ψ = 3); the switching gains are bounded by k_max = (10, 1, 2) N, which was picked from
a small grid (λ_ε ∈ {5, 10, 40}, λ_ψ ∈ {1, 3, 12}, k_max,ψ ∈ {1, 5}, k_max,θ ∈ {0.5, 2})
as the best σ_e among the boundary-layer designs that keep control in all six presets.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..jit import njit
from ..layout import Layout
from ..validate import choice
from .autopilot import AUTOPILOT, DT, MEMORY, limit_u2, realise
from .base import AutopilotController
from .kinds import Kind

#: Signal rows: v1, v2, θ*, saturated, θ_c, the sliding variables s and the adapted
#: switching gains k̂ per axis.
SIGNAL_ROWS = Layout(
    "smc signals", ("v1", 1), ("v2", 1), ("theta_star", 1), ("saturated", 1), ("theta_cmd", 1),
    ("s", 3), ("gain", 3),
)  # fmt: skip
SIGNALS = SIGNAL_ROWS.row_names(s=("s_eps", "s_psi", "s_theta"), gain=("k_eps", "k_psi", "k_theta"))
_S_V1, _S_V2, _S_THETA_STAR, _S_SAT, _S_CMD, _S_S, _S_GAIN = (
    SIGNAL_ROWS.at(f) for f in ("v1", "v2", "theta_star", "saturated", "theta_cmd", "s", "gain")
)
SWITCHINGS = ("sign", "boundary")
#: Parameter vector: the autopilot block, then per axis (ε, ψ, θ) the gains and the switching
#: mode (index into SWITCHINGS).
PARAMS = Layout(
    "smc parameters", AUTOPILOT, ("lam", 3), ("K", 3), ("gamma", 3), ("k_max", 3), ("phi", 3),
    ("dead_zone", 3), ("mode", 3),
)  # fmt: skip
#: State: the pitch-command memory, then the adapted switching gains k̂ per axis.
STATE = Layout("smc state", MEMORY, ("gain", 3))
_LAM, _K, _GAMMA, _KMAX, _PHI, _DEAD, _MODE = (PARAMS.at(f) for f in PARAMS.names[-7:])
_GAIN = STATE.at("gain")
_MEMORY = MEMORY.size


@njit(cache=True)
def _switch(params, axis, s):
    if params[_MODE] == 0.0:
        return 0.0 if s == 0.0 else math.copysign(1.0, s)
    return min(1.0, max(-1.0, s / params[_PHI + axis]))


@njit(cache=True)
def _law(params, state, axis, s):
    return -params[_K + axis] * s - state[_GAIN + axis] * _switch(params, axis, s)


@njit(cache=True)
def _adapt(params, state, axis, s, dt):
    k = state[_GAIN + axis] + dt * params[_GAMMA + axis] * max(abs(s) - params[_DEAD + axis], 0.0)
    state[_GAIN + axis] = min(k, params[_KMAX + axis])


@njit(cache=True)
def smc_step(params, state, y, r, signals):
    """One sample of the adaptive SMC autopilot: returns (u1, u2), updates ``state``."""
    dt = params[DT]
    s_e = (y[3] - r[2]) + params[_LAM] * (y[0] - r[0])
    s_p = (y[4] - r[3]) + params[_LAM + 1] * (y[1] - r[1])
    v1, v2 = _law(params, state, 0, s_e), _law(params, state, 1, s_p)
    v1, v2, u1, theta_star, th_c, dth_c, _, sat = realise(params, state[:_MEMORY], v1, v2, y[0])
    s_t = (y[5] - dth_c) + params[_LAM + 2] * (y[2] - th_c)
    u2, sat = limit_u2(params, _law(params, state, 2, s_t), sat)
    signals[_S_V1], signals[_S_V2], signals[_S_THETA_STAR] = v1, v2, theta_star
    signals[_S_SAT], signals[_S_CMD] = sat, th_c
    signals[_S_S], signals[_S_S + 1], signals[_S_S + 2] = s_e, s_p, s_t
    for i in range(3):
        signals[_S_GAIN + i] = state[_GAIN + i]
    _adapt(params, state, 0, s_e, dt)
    _adapt(params, state, 1, s_p, dt)
    _adapt(params, state, 2, s_t, dt)
    return u1, u2


@dataclass(frozen=True)
class SMCController(AutopilotController):
    """Adaptive sliding-mode control per axis (ε, ψ, θ); see the module docstring.

    lam: surface slopes [1/s]; K: linear gains; gamma: adaptation rates of k̂;
    k_max: bounds of k̂ [N]; phi: boundary-layer widths [rad/s]; dead_zone: δ [rad/s];
    switching: "sign" or "boundary". ``name`` is "smc" or "smc-boundary".
    """

    lam: tuple[float, float, float] = (40.0, 3.0, 16.0)
    K: tuple[float, float, float] = (25.0, 2.5, 3.0)
    gamma: tuple[float, float, float] = (20.0, 5.0, 5.0)
    k_max: tuple[float, float, float] = (10.0, 1.0, 2.0)
    phi: tuple[float, float, float] = (0.2, 0.2, 0.2)
    dead_zone: tuple[float, float, float] = (0.01, 0.01, 0.01)
    switching: str = "sign"

    kind = Kind.SMC
    signal_names = SIGNALS
    gain_shapes = (
        ("lam", 3, "positive"), ("K", 3, "nonneg"), ("gamma", 3, "nonneg"),
        ("k_max", 3, "nonneg"), ("phi", 3, "positive"), ("dead_zone", 3, "nonneg"),
    )  # fmt: skip

    @property
    def name(self) -> str:
        return "smc" if self.switching == "sign" else "smc-boundary"

    def __post_init__(self):
        choice(self.switching, "smc switching", SWITCHINGS)
        super().__post_init__()

    def kernel(self, dt: float) -> tuple[int, np.ndarray, np.ndarray]:
        params = PARAMS.pack(
            **self.autopilot_fields(dt), lam=self.lam, K=self.K, gamma=self.gamma,
            k_max=self.k_max, phi=self.phi, dead_zone=self.dead_zone,
            mode=[SWITCHINGS.index(self.switching)] * 3,
        )  # fmt: skip
        return self.kind, params, np.zeros(STATE.size)
