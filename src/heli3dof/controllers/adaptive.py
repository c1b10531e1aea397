"""The paper's Lyapunov-based adaptive inverse-dynamics controller (Eqs. 7–12).

For each axis • ∈ {ε, ψ, θ} with error e = • − •*:
    reference model   s = ė + η e = •̇ − •̇_r,  •̇_r = •̇* − η e,  •̈_r = •̈* − η ė      (7)
    regressors        Υ_ε = [ε̈_r, −cos ε],  Υ_ψ = ψ̈_r,  Υ_θ = θ̈_r                   (9)
    true parameters   P_ε = [J_ε/L_a, G/L_a],  P_ψ = J_ψ/L_a,  P_θ = J_θ/L_h           (10)
    control law       v1 = Υ_εᵀ P̂_ε − K_ε s_ε,  v2 = Υ_ψ P̂_ψ − K_ψ s_ψ,
                      u2 = Υ_θ P̂_θ − K_θ s_θ                                          (11)
    adaptation        dP̂/dt = −Γ Υ s  (forward Euler at the controller rate)          (12)
and the autopilot (Eqs. 5–6) turns (v1, v2) into u1 and the pitch target θ*. The controller
knows nothing of the plant: it starts from P̂(0) (zero in the paper).

Robust options, each off by default, i.e. the paper as printed:
    thrust floor      v1 ← max(v1, min_v1)
    pause             no adaptation step at a sample where v1, v2 or u2 is clipped
    leakage           dP̂/dt = −Γ (Υ s + σ P̂)
    projection        P̂ clipped to [p_min, p_max] after each adaptation step
    yaw feedforward   v2 = a_f P̂_ψ − K_ψ s_ψ with a_f = ψ̈_r through ω_f/(s+ω_f)
                      (a_k = e^{−ω_f dt} a_{k−1} + (1 − e^{−ω_f dt}) ψ̈_r), then rate-limited,
                      |a_k − a_{k−1}| ≤ R_f dt, from a_0 = ψ̈_r. It smooths the jumps of ψ̈*
                      (steps through a 2nd-order filter) before Eq. 6, so θ* ramps instead of
                      jumping, by the same angle whatever the mass (θ* ≈ atan(P̂_ψ a_f / v1)
                      and both P and v1 scale with it); the adaptation keeps the raw Υ_ψ.
    normalised law    dP̂/dt = −Γ Υ s / (1 + |Υ|²) per axis (Υ_ε a 2-vector)
    dead zone         no adaptation of an axis's estimates while |s| < s_0 on that axis
The filtered feedforward and the pitch limit make V̇ = −Σ K s² + s_ψ P̂_ψ (a_f − ψ̈_r) + …: the
Lyapunov argument of Theorem 1 then holds only up to these bounded perturbations.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import vmath
from ..errors import ConfigError
from ..jit import inline_njit, njit
from ..layout import Layout
from ..validate import number, number_tuple
from .autopilot import AUTOPILOT, DT, MEMORY, STARTED, cos_limit, limit_u2, realise_terms
from .base import AutopilotController
from .kinds import Kind

SIGNALS = (
    "v1", "v2", "theta_star", "saturated",
    "theta_cmd", "dtheta_cmd", "ddtheta_cmd", "s_eps", "s_psi", "s_theta",
    "P_eps_J", "P_eps_G", "P_psi", "P_theta",
)  # fmt: skip
#: Parameter vector: the autopilot block, the gains of Sec. 4.1, then the robust options: v1
#: floor, pause flag, leakage, P̂ bounds, the low-pass coefficient a = e^{−ω dt} (0: off) and
#: rate limit [rad/s³] on the ψ̈_r of the yaw feedforward, normalisation flag, dead zone on
#: |s| [rad/s].
PARAMS = Layout(
    "adaptive parameters", AUTOPILOT, ("eta", 3), ("K", 3), ("gamma", 4), ("min_v1", 1),
    ("pause", 1), ("leakage", 1), ("p_min", 4), ("p_max", 4), ("feedforward_decay", 1),
    ("feedforward_rate_limit", 1), ("normalized", 1), ("dead_zone", 1),
)  # fmt: skip
#: State: the pitch-command memory, P̂ (Eq. 10 order), the ψ̈_r of the yaw feedforward.
STATE = Layout("adaptive state", MEMORY, ("p_hat", 4), ("feedforward", 1))
_ETA, _K, _GAMMA, _VMIN, _PAUSE, _LEAK, _PLO, _PHI, _FFA, _FFR, _NORM, _DEAD = (
    PARAMS.at(f) for f in PARAMS.names[len(AUTOPILOT.names) :]
)
_PHAT, _FF = STATE.at("p_hat"), STATE.at("feedforward")
_STATE_SIZE, _N_SIGNALS = STATE.size, len(SIGNALS)
if STATE.names[: MEMORY.size] != MEMORY.names or STATE.names[MEMORY.size :] != [
    "p_hat",
    "feedforward",
]:
    raise ImportError("adaptive_law builds the STATE tuple in MEMORY, p_hat, feedforward order")


@inline_njit
def roll_yaw_model(eps, psi, d_eps, d_psi, r, eta_e, eta_p):
    """Reference model (7) for roll and yaw from the state and the reference row ``r``:
    (s_ε, s_ψ, ε̈_r, ψ̈_r)."""
    e_e, de_e = eps - r[0], d_eps - r[2]
    e_p, de_p = psi - r[1], d_psi - r[3]
    s_e = de_e + eta_e * e_e
    s_p = de_p + eta_p * e_p
    return s_e, s_p, r[4] - eta_e * de_e, r[5] - eta_p * de_p


@inline_njit
def feedforward_terms(dd_psi_r, decay, step, previous, started):
    """ψ̈_r of the yaw feedforward low-passed (a_k = decay·a_{k−1} + (1 − decay)·ψ̈_r) and
    limited to ±``step`` per sample from ``previous`` = a_{k−1}, or ψ̈_r itself on the first
    sample (``started`` false; decay 0 and step inf: ψ̈_r itself). Branch-free."""
    value = decay * previous + (1.0 - decay) * dd_psi_r
    value = min(max(value, previous - step), previous + step)
    return value if started else dd_psi_r


@inline_njit
def yaw_feedforward(dd_psi_r, decay, step, state, at):
    """``feedforward_terms`` with a_{k−1} in ``state[at]`` (updated) and the pitch-command
    memory's flag saying whether a sample came before."""
    value = feedforward_terms(dd_psi_r, decay, step, state[at], state[STARTED] != 0.0)
    state[at] = value
    return value


@inline_njit
def adaptive_law(P, S, y, r, cos_eps, cos_max):
    """One sample of the controller on scalars and tuples: parameters P (``PARAMS``, an array
    or a tuple), state S (the ``STATE`` tuple), measured state y and reference row r
    (6-tuples), cos ε and cos θ_max (``autopilot.cos_limit``). Returns (u1, u2, the new state
    tuple, the signals tuple in ``SIGNALS`` order). Branch-free, so a loop over lanes that
    inlines it vectorises (``sim.lanes``); ``adaptive_step`` runs it on arrays."""
    eps, psi, theta, d_eps, d_psi, d_theta = y
    eta_t, dt = P[_ETA + 2], P[DT]
    s_e, s_p, dd_eps_r, dd_psi_r = roll_yaw_model(eps, psi, d_eps, d_psi, r, P[_ETA],
                                                  P[_ETA + 1])  # fmt: skip
    reg_g = -cos_eps
    p0, p1, p2, p3 = S[_PHAT], S[_PHAT + 1], S[_PHAT + 2], S[_PHAT + 3]
    # Control law (11a, 11b), then saturation, Eqs. 5-6 and the pitch command.
    v1 = dd_eps_r * p0 + reg_g * p1 - P[_K] * s_e
    dd_psi_f = feedforward_terms(dd_psi_r, P[_FFA], P[_FFR] * dt, S[_FF], S[STARTED] != 0.0)
    v2 = dd_psi_f * p2 - P[_K + 1] * s_p
    v1 = max(v1, P[_VMIN])  # thrust floor (−inf in the paper)
    memory = (S[0], S[1], S[2], S[3], S[4])
    v1, v2, u1, theta_star, th_c, dth_c, ddth_c, sat, memory = realise_terms(
        P, memory, v1, v2, cos_eps, cos_max
    )
    # Pitch loop on θ* (7c, 9c, 11c).
    e_t, de_t = theta - th_c, d_theta - dth_c
    s_t = de_t + eta_t * e_t
    dd_theta_r = ddth_c - eta_t * de_t
    u2, sat = limit_u2(P, dd_theta_r * p3 - P[_K + 2] * s_t, sat)
    signals = (v1, v2, theta_star, sat, th_c, dth_c, ddth_c, s_e, s_p, s_t, p0, p1, p2, p3)
    # Adaptation law (12), forward Euler: the estimate used at this sample is P̂_k; robust
    # options: paused while saturated, σ-leakage, projection onto [P_lo, P_hi], normalised
    # gradient, dead zone.
    hold = sat != 0.0 and P[_PAUSE] != 0.0
    g0, g1, g2, g3 = dd_eps_r * s_e, reg_g * s_e, dd_psi_r * s_p, dd_theta_r * s_t
    norm = P[_NORM] != 0.0  # normalised gradient: Υ s / (1 + |Υ|²) per axis
    n_e = 1.0 + dd_eps_r * dd_eps_r + reg_g * reg_g
    n_p = 1.0 + dd_psi_r * dd_psi_r
    n_t = 1.0 + dd_theta_r * dd_theta_r
    g0 = g0 / n_e if norm else g0
    g1 = g1 / n_e if norm else g1
    g2 = g2 / n_p if norm else g2
    g3 = g3 / n_t if norm else g3
    leak, dead = P[_LEAK], P[_DEAD]
    q0 = min(max(p0 - dt * P[_GAMMA] * (g0 + leak * p0), P[_PLO]), P[_PHI])
    q1 = min(max(p1 - dt * P[_GAMMA + 1] * (g1 + leak * p1), P[_PLO + 1]), P[_PHI + 1])
    q2 = min(max(p2 - dt * P[_GAMMA + 2] * (g2 + leak * p2), P[_PLO + 2]), P[_PHI + 2])
    q3 = min(max(p3 - dt * P[_GAMMA + 3] * (g3 + leak * p3), P[_PLO + 3]), P[_PHI + 3])
    hold_e = hold or abs(s_e) < dead
    hold_p = hold or abs(s_p) < dead
    hold_t = hold or abs(s_t) < dead
    state = memory + (p0 if hold_e else q0, p1 if hold_e else q1, p2 if hold_p else q2,
                      p3 if hold_t else q3, dd_psi_f)  # fmt: skip
    return u1, u2, state, signals


#: P and S as the lanes' tuples: one compile of ``adaptive_law`` serves both loops.
_params, _state = PARAMS.load, STATE.load


@njit(cache=True)
def adaptive_step(params, state, y, r, signals):
    """One sample of the controller (``adaptive_law``, cos ε from ``vmath``): returns (u1,
    u2), updates ``state`` and writes ``signals``."""
    u1, u2, new, sig = adaptive_law(_params(params, 0), _state(state, 0),
                                    (y[0], y[1], y[2], y[3], y[4], y[5]),
                                    (r[0], r[1], r[2], r[3], r[4], r[5]), vmath.cos(y[0]),
                                    cos_limit(params))  # fmt: skip
    for i in range(_STATE_SIZE):
        state[i] = new[i]
    for i in range(_N_SIGNALS):
        signals[i] = sig[i]
    return u1, u2


@dataclass(frozen=True)
class AdaptiveController(AutopilotController):
    """Paper's controller; defaults are the gains of Sec. 4.1.

    eta: reference-model bandwidths per axis (ε, ψ, θ) [1/s]; K: feedback gains per axis;
    gamma: adaptation gains for (P_ε,J, P_ε,G, P_ψ, P_θ); p_hat0: initial estimates (Eq. 10
    order); the autopilot options (limit, saturation, θ* derivative, pitch limits) are
    documented in ``AutopilotController``.

    Robust options, all off by default (the paper): min_v1 [N], a floor on v1 that keeps the
    thrust positive (so S = +1 and θ* never flips); pause_when_saturated, no adaptation at
    samples where a signal is clipped; leakage σ [1/s], dP̂/dt = −Γ(Υ s + σ P̂);
    p_min / p_max, projection of P̂ onto a box (Eq. 10 order); feedforward_bandwidth ω_f
    [rad/s] and feedforward_rate_limit R_f [rad/s³], a low-pass and a rate limit on the ψ̈_r
    of the yaw feedforward Υ_ψ P̂_ψ (inf: off); normalized_gradient, the adaptation divided by
    1 + |Υ|² per axis; dead_zone s_0 [rad/s], no adaptation of an axis's estimates while
    |s| < s_0 on that axis (roll: P_ε,J and P_ε,G; 0: off). ``name`` labels the
    configuration in results ("adaptive-robust" for the registry's robust variant).
    """

    eta: tuple[float, float, float] = (40.0, 12.0, 16.0)
    K: tuple[float, float, float] = (25.0, 2.5, 3.0)
    gamma: tuple[float, float, float, float] = (4.5e-2, 0.3, 8e-3, 5e-2)
    p_hat0: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    min_v1: float = -math.inf
    pause_when_saturated: bool = False
    leakage: float = 0.0
    p_min: tuple[float, float, float, float] = (-math.inf,) * 4
    p_max: tuple[float, float, float, float] = (math.inf,) * 4
    feedforward_bandwidth: float = math.inf
    feedforward_rate_limit: float = math.inf
    normalized_gradient: bool = False
    dead_zone: float = 0.0
    name: str = "adaptive"

    kind = Kind.ADAPTIVE
    signal_names = SIGNALS
    gain_shapes = (
        ("eta", 3, "positive"), ("K", 3, "positive"), ("gamma", 4, "positive"), ("p_hat0", 4, None)
    )  # fmt: skip

    def __post_init__(self):
        super().__post_init__()
        for key in ("p_min", "p_max"):
            value = number_tuple(
                getattr(self, key), f"adaptive controller {key}", 4, allow_inf=True
            )
            object.__setattr__(self, key, value)
        if any(lo > hi for lo, hi in zip(self.p_min, self.p_max, strict=True)):
            raise ConfigError(f"adaptive controller p_min {self.p_min} exceeds p_max {self.p_max}")
        if not isinstance(self.pause_when_saturated, bool):
            raise ConfigError(
                f"pause_when_saturated must be true or false, got {self.pause_when_saturated!r}"
            )
        object.__setattr__(self, "min_v1", number(self.min_v1, "adaptive min_v1", allow_inf=True))
        object.__setattr__(self, "leakage", number(self.leakage, "adaptive leakage", nonneg=True))
        bandwidth = number(
            self.feedforward_bandwidth, "adaptive feedforward_bandwidth", positive=True,
            allow_inf=True,
        )  # fmt: skip
        object.__setattr__(self, "feedforward_bandwidth", bandwidth)
        rate = number(
            self.feedforward_rate_limit, "adaptive feedforward_rate_limit", positive=True,
            allow_inf=True,
        )  # fmt: skip
        object.__setattr__(self, "feedforward_rate_limit", rate)
        dead = number(self.dead_zone, "adaptive dead_zone", nonneg=True)
        object.__setattr__(self, "dead_zone", dead)
        if not isinstance(self.normalized_gradient, bool):
            raise ConfigError(
                f"normalized_gradient must be true or false, got {self.normalized_gradient!r}"
            )

    def kernel(self, dt: float) -> tuple[int, np.ndarray, np.ndarray]:
        params = PARAMS.pack(
            **self.autopilot_fields(dt), eta=self.eta, K=self.K,
            gamma=self.gamma, min_v1=self.min_v1, pause=float(self.pause_when_saturated),
            leakage=self.leakage, p_min=self.p_min, p_max=self.p_max,
            feedforward_decay=math.exp(-self.feedforward_bandwidth * dt),
            feedforward_rate_limit=self.feedforward_rate_limit,
            normalized=float(self.normalized_gradient), dead_zone=self.dead_zone,
        )  # fmt: skip
        state = STATE.pack(**dict.fromkeys(MEMORY.names, 0.0), p_hat=self.p_hat0, feedforward=0.0)
        return self.kind, params, state

    @staticmethod
    def estimates(state) -> np.ndarray:
        """P̂ (Eq. 10 order) held in a controller state from ``init``/``step``."""
        return state.memory[_PHAT : _PHAT + 4]

    def lyapunov(self, signals: dict, true_params) -> dict[str, np.ndarray]:
        """Lyapunov functions of Theorem 1 along a run, from the recorded s and P̂.

        ``V`` is printed in the paper: ½ (Σ s² + Σ P̃ᵀ Γ⁻¹ P̃), P̃ = P̂ − P.
        ``V_weighted`` weights each s² by its inertia ratio (J_ε/L_a, J_ψ/L_a, J_θ/L_h), the
        form whose derivative is −Σ K s² for Eq. 1 (the paper's Eq. 14 drops those factors).
        ``true_params`` (Eq. 10 order) are needed only for this diagnostic, never for control.
        """
        p = np.asarray(true_params, float)
        names = ("P_eps_J", "P_eps_G", "P_psi", "P_theta")
        e = [(signals[k] - p[i]) ** 2 / self.gamma[i] for i, k in enumerate(names)]
        estimate = 0.5 * (e[0] + e[1] + e[2] + e[3])
        s2 = [signals[k] ** 2 for k in ("s_eps", "s_psi", "s_theta")]
        return {
            "V": 0.5 * (s2[0] + s2[1] + s2[2]) + estimate,
            "V_weighted": 0.5 * (p[0] * s2[0] + p[2] * s2[1] + p[3] * s2[2]) + estimate,
        }
