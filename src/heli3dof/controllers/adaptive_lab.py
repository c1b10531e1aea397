"""adaptive-lab: the paper's adaptive inverse-dynamics controller made for a lab helicopter.

The structure is the paper's (Eqs. 5–12): reference model s = ė + η e, regressors
Υ_ε = [ε̈_r, −cos ε], Υ_ψ = ψ̈_r, Υ_θ = θ̈_r, laws v1 = Υ_εᵀP̂_ε − K_ε s_ε,
v2 = Υ_ψ P̂_ψ − K_ψ s_ψ, u2 = Υ_θ P̂_θ − K_θ s_θ, gradient update dP̂/dt = −Γ Υ s with
projection, and the decoupling autopilot u1 = S√(v1² + v2²/cos²ε), θ* = atan(v2/(cos ε v1)).
What is added for the lab plant (rotor lag, motor limits, encoders, delay, friction):

1. State estimate (``estimator.py``): the laws run on x̂, per-axis Kalman filters that know
   the commanded rotor forces through the nominal model, a rotor-lag prior τ and a delay
   prior D (the estimate is predicted D samples forward), with a random-walk acceleration d
   per axis for what the prior misses; |d| ≤ d_max (anti-windup). Not the sensor's rates.
2. Lag-aware pitch loop: Eq. 11c on the pitch state predicted a horizon h ahead,
   θ_p = θ̂ + h θ̂̇ + ½h²α, θ̇_p = θ̂̇ + hα, α = (L_h/J_θ)₀(F̂_f − F̂_b) + d_θ, F̂ the rotor
   forces the estimator's lag model believes act (optional lead on u2, off by default).
3. θ* shaping: |θ*| ≤ min(θ_max, max(acos(|v1|/u1_cap), θ_min)), u1_cap = 2F_max − tilt
   reserve (elevation first, then pitch authority, the yaw demand gives way; θ_min keeps
   some yaw authority on a heavy plant whose hover thrust nears the motors' total, at the
   cost of a little elevation), and |Δθ*| ≤ R_θ dt;
   where θ* is held, u1 = v1/cos θ* realises v1. Then the command filter ω_f²/(s+ω_f)².
4. Thrust allocation, pitch share first: the pitch is the inner loop of yaw and a tilted
   rotor also loses lift, so its sustained demand (u2 low-passed at ω_p, its chatter
   averaged out) gets up to a share r_p of differential force before elevation: u1 within
   [2F_min + r, 2F_max − r] with r = max(r₀, min(|ū2|, r_p)) (r₀: thrust reserve), then u2
   within what the two motors leave, max(2F_min − u1, u1 − 2F_max) ≤ u2 ≤ min(2F_max − u1,
   u1 − 2F_min); inside the limits u1, u2 are realised exactly. r_p equals the tilt reserve
   that the θ* shaping keeps. Measured over examples/sweep-lab.toml: with elevation strictly
   first (r_p = 0) 10 of its 12 losses are plants whose hover thrust is 83–100 % of the
   motors' total: the elevation took the thrust while the pitch was moving, the pitch coasted
   0.3–0.5 rad past θ* with the 0.29 N left, and the tilt spun the yaw past π/2.
5. Adaptation paused per axis while its input is not realised: roll and yaw while u1 is
   clipped, yaw also while θ* is held, pitch while u2 is clipped; projection onto
   p_box · P₀ (the only integrators are P̂, bounded by the box, and d, bounded by d_max).
6. From the robust variant: yaw feedforward jerk limit (ψ̈_r rate-limited, adaptation keeps
   the raw Υ_ψ), pitch limit; the thrust floor is available (``min_v1_fraction``, a fraction
   of the prior hover thrust) but off: it lifts top-heavy plants (hover thrust < floor) onto
   the upper stop; without it S = sgn v1 handles negative thrust as Eq. 5 says.

Gains are normalised by the prior P₀ (Eq. 10 of the nominal model): K_• = K̄_• P₀_•
(K̄ in 1/s: the rate at which s decays for P̂ = P), Γ_i = γ̄_i P₀_i², so one set serves both
plant families. The preset's values, how they were chosen (the search, the
motor-friendly retune, ``TRACKING_TUNING``) and the ablation: docs/findings.md, "adaptive-lab:
how its gains were chosen".

Priors (what a user sets; the controller never reads the simulated plant): ``model`` =
"paper" (Table 1, ±10 N per motor) or "quanser" (Quanser values, K_f · 24 V = ±2.85 N per
motor; registry name ``adaptive-lab-quanser``), ``motor_limits`` to override, rotor lag
0.03 s, delay 1 sample, encoder counts (4096, 8192, 4096), noise 5e-4 rad, gyroscopic terms;
``prior`` = a plant file (``heli3dof identify``'s plant.toml, ``controllers.prior``): its
[plant] replaces the model's parameters, its rotor lag and delay the lag and delay priors
(the motor limits stay the model's, or ``motor_limits``).

Lyapunov V: ``lyapunov``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import ConfigError
from ..jit import njit
from ..layout import Layout
from ..model.params import PLANT_PRESETS
from ..validate import choice, integer, number, number_tuple
from .adaptive import roll_yaw_model, yaw_feedforward
from .autopilot import AUTOPILOT, DT, MEMORY, SATURATIONS, clip, pitch_command, thrust_and_pitch
from .base import AutopilotController
from .estimator import EST_PARAMS, EST_STATE, commit, disturbance, estimate, estimator_params
from .estimator import rotor_forces as estimated_rotor_forces
from .kinds import Kind

#: Signal rows: the adaptive controller's (v1, v2, θ*, saturated, the pitch command, s, P̂),
#: then the state estimate x̂, the rotor forces the estimator believes act, the demands
#: (u1, u2) before the allocation, whether θ* was held, the disturbance estimates d, the axes
#: adapting (bit i: P̂_i, a float) and the θ* of Eq. 6 before its shaping.
SIGNAL_ROWS = Layout(
    "adaptive-lab signals", ("v1", 1), ("v2", 1), ("theta_star", 1), ("saturated", 1),
    ("command", 3), ("s", 3), ("p_hat", 4), ("x_hat", 6), ("rotor_hat", 2), ("u1_demand", 1),
    ("u2_demand", 1), ("pitch_limited", 1), ("d", 3), ("adapting", 1), ("theta_star_eq6", 1),
)  # fmt: skip
SIGNALS = SIGNAL_ROWS.row_names(
    command=("theta_cmd", "dtheta_cmd", "ddtheta_cmd"), s=("s_eps", "s_psi", "s_theta"),
    p_hat=("P_eps_J", "P_eps_G", "P_psi", "P_theta"),
    x_hat=("eps_hat", "psi_hat", "theta_hat", "deps_hat", "dpsi_hat", "dtheta_hat"),
    rotor_hat=("rotor_front_hat", "rotor_back_hat"), d=("d_eps", "d_psi", "d_theta"),
)  # fmt: skip
_S_V1, _S_V2 = SIGNAL_ROWS.at("v1"), SIGNAL_ROWS.at("v2")
_S_THETA_STAR, _S_SAT = SIGNAL_ROWS.at("theta_star"), SIGNAL_ROWS.at("saturated")
_S_CMD, _S_S, _S_PHAT = SIGNAL_ROWS.at("command"), SIGNAL_ROWS.at("s"), SIGNAL_ROWS.at("p_hat")
_S_XHAT, _S_ROTOR = SIGNAL_ROWS.at("x_hat"), SIGNAL_ROWS.at("rotor_hat")
_S_U1, _S_U2 = SIGNAL_ROWS.at("u1_demand"), SIGNAL_ROWS.at("u2_demand")
_S_LIMITED, _S_D = SIGNAL_ROWS.at("pitch_limited"), SIGNAL_ROWS.at("d")
_S_ADAPTING, _S_EQ6 = SIGNAL_ROWS.at("adapting"), SIGNAL_ROWS.at("theta_star_eq6")

#: Parameter vector: the autopilot block first (``pitch_command`` reads it by offset), then the
#: laws' gains (absolute, from the normalised ones and the prior), the robust options, the
#: lag-aware pitch loop, the thrust allocation, then the estimator's block.
PARAMS = Layout(
    "adaptive-lab",
    AUTOPILOT, ("eta", 3), ("K", 3), ("gamma", 4), ("p_min", 4),
    ("p_max", 4), ("min_v1", 1), ("feedforward_decay", 1), ("feedforward_rate_limit", 1),
    ("pause", 1),
    ("deadzone", 3), ("horizon", 1), ("lead", 1), ("lead_decay", 1), ("pitch_gain", 1),
    ("motor", 2), ("reserve", 1), ("use_estimate", 1), ("theta_rate", 1),
    ("pitch_rate_bound", 1), ("tilt_reserve", 1), ("min_tilt", 1), ("pitch_priority", 1),
    ("priority_decay", 1), EST_PARAMS,
)  # fmt: skip
#: State: the pitch-command memory, P̂, the yaw feedforward's ψ̈_r, the lead's filtered
#: derivative and previous u2 demand, then the estimator's state.
STATE = Layout(
    "adaptive-lab state",
    MEMORY, ("p_hat", 4), ("feedforward", 1), ("lead_rate", 1), ("u2_prev", 1),
    ("theta_prev", 1), ("u2_need", 1),
    EST_STATE,
)  # fmt: skip

_ETA, _K, _GAMMA = PARAMS.at("eta"), PARAMS.at("K"), PARAMS.at("gamma")
_PLO, _PHI, _VMIN = PARAMS.at("p_min"), PARAMS.at("p_max"), PARAMS.at("min_v1")
_FFA, _FFR = PARAMS.at("feedforward_decay"), PARAMS.at("feedforward_rate_limit")
_PAUSE = PARAMS.at("pause")
_DZ, _HOR, _LEAD = PARAMS.at("deadzone"), PARAMS.at("horizon"), PARAMS.at("lead")
_LEADA, _PGAIN, _MOTOR = PARAMS.at("lead_decay"), PARAMS.at("pitch_gain"), PARAMS.at("motor")
_RES, _USE, _EST = PARAMS.at("reserve"), PARAMS.at("use_estimate"), PARAMS.at("est_gain")
_THRATE, _THPREV = PARAMS.at("theta_rate"), STATE.at("theta_prev")
_NEED, _NEEDA = STATE.at("u2_need"), PARAMS.at("priority_decay")
_PRB, _TILT = PARAMS.at("pitch_rate_bound"), PARAMS.at("tilt_reserve")
_MIN_TILT, _PPRI = PARAMS.at("min_tilt"), PARAMS.at("pitch_priority")
_EST_END = _EST + EST_PARAMS.size
_PHAT, _FF, _LRATE = STATE.at("p_hat"), STATE.at("feedforward"), STATE.at("lead_rate")
_U2P, _ES = STATE.at("u2_prev"), STATE.at("est_z")
_ES_END = _ES + EST_STATE.size
_COUNT = EST_STATE.at("est_count")
_MEMORY = MEMORY.size
_LIMIT, _SATURATION = AUTOPILOT.at("limit"), AUTOPILOT.at("saturation")
_PITCH_LIMIT = AUTOPILOT.at("pitch_limit")
_VIRTUAL = SATURATIONS.index("virtual")


@njit(cache=True)
def allocate(u1, u2, lo, hi, reserve, priority=0.0):
    """Front/back rotor commands within [lo, hi] each: the pitch's first share, then
    elevation, then the rest of the pitch.

    The pitch is realised first up to ``priority`` of differential force (it is the inner
    loop of yaw, and a tilted rotor loses lift too): u1 is held within [2 lo + r, 2 hi − r]
    with r = max(reserve, min(|u2|, priority)), then u2 within what the two motors leave at
    that u1: max(2 lo − u1, u1 − 2 hi) ≤ u2 ≤ min(2 hi − u1, u1 − 2 lo). With priority ≤
    reserve this is elevation first with a fixed reserve r. Returns (u1, u2, F_f, F_b,
    clipped u1, clipped u2); inside the limits u1, u2 are realised exactly.
    """
    r = max(reserve, min(abs(u2), priority))
    top, bottom = 2.0 * hi - r, 2.0 * lo + r
    if bottom > top:
        bottom = top = lo + hi
    c1 = 0.0
    if u1 > top:
        u1, c1 = top, 1.0
    elif u1 < bottom:
        u1, c1 = bottom, 1.0
    u2_hi = min(2.0 * hi - u1, u1 - 2.0 * lo)
    u2_lo = max(2.0 * lo - u1, u1 - 2.0 * hi)
    c2 = 0.0
    if u2 > u2_hi:
        u2, c2 = u2_hi, 1.0
    elif u2 < u2_lo:
        u2, c2 = u2_lo, 1.0
    front, back = 0.5 * (u1 + u2), 0.5 * (u1 - u2)
    return u1, u2, min(max(front, lo), hi), min(max(back, lo), hi), c1, c2


@njit(cache=True)
def adaptive_lab_step(params, state, y, r, signals):
    """One sample of adaptive-lab: returns (u1, u2), updates ``state`` and writes ``signals``."""
    dt = params[DT]
    ep, es = params[_EST:_EST_END], state[_ES:_ES_END]
    xhat = np.empty(6)
    estimate(ep, es, y, xhat)
    x = xhat if params[_USE] != 0.0 else y
    eps, psi, theta, d_eps, d_psi, d_theta = x[0], x[1], x[2], x[3], x[4], x[5]
    eta_e, eta_p, eta_t = params[_ETA], params[_ETA + 1], params[_ETA + 2]
    # Reference model (7) and regressors (9) for roll and yaw.
    s_e, s_p, dd_eps_r, dd_psi_r = roll_yaw_model(eps, psi, d_eps, d_psi, r, eta_e, eta_p)
    reg_g = -math.cos(eps)
    # Control law (11a, 11b): thrust floor, yaw feedforward low-passed and jerk-limited.
    v1 = dd_eps_r * state[_PHAT] + reg_g * state[_PHAT + 1] - params[_K] * s_e
    dd_psi_f = yaw_feedforward(dd_psi_r, params[_FFA], params[_FFR] * dt, state, _FF)
    v2 = dd_psi_f * state[_PHAT + 2] - params[_K + 1] * s_p
    v1 = max(v1, params[_VMIN])
    first = es[_COUNT] == 0.0
    # Autopilot (Eqs. 5-6) with θ* held within the pitch limit and rate-limited (a target
    # the pitch can follow): where θ* is held, u1 = v1 / cos θ* realises v1 and the yaw
    # demand gives way. Then the command filter gives (θ_c, θ̇_c, θ̈_c).
    sat = 0.0
    if params[_SATURATION] == _VIRTUAL:  # optional virtual saturation, as in the paper
        v1, f1 = clip(v1, params[_LIMIT])
        v2, f2 = clip(v2, params[_LIMIT])
        sat = max(f1, f2)
    vsat = sat
    u1, theta_eq6 = thrust_and_pitch(v1, v2, eps)
    # Thrust-aware pitch limit: |θ*| ≤ acos(|v1| / u1_cap) so that u1 = v1 / cos θ* stays a
    # tilt reserve below the motors' total; elevation first, then pitch authority, yaw last.
    limit = params[_PITCH_LIMIT]
    cap = (
        2.0 * params[_MOTOR + 1] - params[_TILT]
        if v1 >= 0.0
        else -2.0 * params[_MOTOR] - params[_TILT]
    )
    if cap <= abs(v1):
        limit = min(limit, params[_MIN_TILT])
    elif cap > 0.0:
        limit = min(limit, max(math.acos(abs(v1) / cap), params[_MIN_TILT]))
    theta_star = min(max(theta_eq6, -limit), limit)
    if not first:
        step = params[_THRATE] * dt
        theta_star = min(max(theta_star, state[_THPREV] - step), state[_THPREV] + step)
    state[_THPREV] = theta_star
    pitch_limited = 0.0
    if theta_star != theta_eq6:
        pitch_limited = 1.0
        u1 = v1 / math.cos(theta_star)
    th_c, dth_c, ddth_c = pitch_command(params, theta_star, state[:_MEMORY])
    # Pitch loop (7c, 9c, 11c) on the state predicted a horizon h ahead through the rotor
    # forces the estimator believes act (lag-aware), then a lead on the demand.
    f_front, f_back = estimated_rotor_forces(ep, es)
    h = params[_HOR]
    alpha = params[_PGAIN] * (f_front - f_back) + disturbance(es, 2)
    th_p = theta + h * d_theta + 0.5 * h * h * alpha
    dth_p = d_theta + h * alpha
    e_t, de_t = th_p - th_c, dth_p - dth_c
    s_t = de_t + min(max(eta_t * e_t, -params[_PRB]), params[_PRB])
    dd_theta_r = ddth_c - eta_t * de_t
    u2_d = dd_theta_r * state[_PHAT + 3] - params[_K + 2] * s_t
    if first:  # first sample: no lead
        state[_U2P] = u2_d
    rate = params[_LEADA] * state[_LRATE] + (1.0 - params[_LEADA]) * (u2_d - state[_U2P]) / dt
    state[_LRATE], state[_U2P] = rate, u2_d
    u2_cmd = u2_d + params[_LEAD] * rate
    # Thrust allocation to the two rotors within the motor limits: the pitch share, elevation.
    u1_d = u1
    # The pitch's sustained demand (low-passed: its chatter averages out) sets its share.
    a = params[_NEEDA]
    need = u2_cmd if first else a * state[_NEED] + (1.0 - a) * u2_cmd
    state[_NEED] = need
    u1, u2, front, back, c1, c2 = allocate(
        u1,
        u2_cmd,
        params[_MOTOR],
        params[_MOTOR + 1],
        params[_RES],
        min(abs(need), params[_PPRI]),
    )
    sat = max(sat, max(c1, c2))
    commit(ep, es, xhat, front, back)
    signals[_S_V1], signals[_S_V2], signals[_S_THETA_STAR], signals[_S_SAT] = (
        v1, v2, theta_star, sat
    )  # fmt: skip
    signals[_S_CMD], signals[_S_CMD + 1], signals[_S_CMD + 2] = th_c, dth_c, ddth_c
    signals[_S_S], signals[_S_S + 1], signals[_S_S + 2] = s_e, s_p, s_t
    for i in range(4):
        signals[_S_PHAT + i] = state[_PHAT + i]
    for i in range(6):
        signals[_S_XHAT + i] = xhat[i]
    signals[_S_ROTOR], signals[_S_ROTOR + 1] = f_front, f_back
    signals[_S_U1], signals[_S_U2], signals[_S_LIMITED] = u1_d, u2_cmd, pitch_limited
    for i in range(3):
        signals[_S_D + i] = disturbance(es, i)
    # Adaptation (12), forward Euler, paused while the motors' allocation clips (and, for
    # P̂_ψ, while the pitch limit holds θ*); a dead zone on |s| keeps noise from drifting P̂;
    # projection onto the box [p_min, p_max].
    # Per axis: roll and yaw pause while u1 is clipped (v1, v2 not realised), yaw also while
    # θ* is held (the yaw demand gave way), pitch while u2 is clipped.
    adapting = 0.0
    grad = (dd_eps_r * s_e, reg_g * s_e, dd_psi_r * s_p, dd_theta_r * s_t)
    s_abs = (abs(s_e), abs(s_e), abs(s_p), abs(s_t))
    zone = (params[_DZ], params[_DZ], params[_DZ + 1], params[_DZ + 2])
    held = (max(vsat, c1), max(vsat, c1), max(vsat, max(c1, pitch_limited)), max(vsat, c2))
    for i in range(4):
        if s_abs[i] <= zone[i] or (held[i] != 0.0 and params[_PAUSE] != 0.0):
            continue
        adapting += 2.0**i
        p = state[_PHAT + i] - dt * params[_GAMMA + i] * grad[i]
        state[_PHAT + i] = min(max(p, params[_PLO + i]), params[_PHI + i])
    signals[_S_ADAPTING], signals[_S_EQ6] = adapting, theta_eq6
    return u1, u2


#: Per plant family: the prior (a ``PLANT_PRESETS`` name), the per-motor force limits [N]
#: the amplifier allows (Quanser: K_f · 24 V = 2.85 N; Table 1 has no motor, ±10 N keeps
#: |u1| ≤ 20 N as in the paper), the sensor priors.
MODEL_LIMITS = {"paper": (-10.0, 10.0), "quanser": (-2.85, 2.85)}
#: The motor-friendly tuning (issue 26, the defaults): a smoother state estimate (the
#: estimator's acceleration PSD) and a slower θ* command filter [rad/s]. The search's
#: tracking-first values, ``TRACKING_TUNING``, are one ``--set`` away (module docstring).
SMOOTH_ACCEL_PSD = (1e-5, 1e-5, 1e-5)
SMOOTH_FILTER_BANDWIDTH = 50.0
TRACKING_TUNING: dict[str, Any] = {"accel_psd": (1e-3, 1e-3, 1e-3), "filter_bandwidth": 80.0}


@dataclass(frozen=True)
class AdaptiveLabController(AutopilotController):
    """The paper's controller (Eqs. 5–12) for a lab helicopter; docstring: see module.

    The options it shares with ``AdaptiveController`` by meaning: min_v1_fraction, the thrust
    floor v1 ≥ min_v1_fraction · the prior's hover thrust [-] (−inf: off); p_box, the
    projection box [p_min, p_max] = p_box · P₀ [-]; feedforward_rate_limit R_f, the jerk
    limit on the ψ̈_r of the yaw feedforward [rad/s³] (inf: off)."""

    model: str = "paper"
    prior: str | None = None
    motor_limits: tuple[float, float] | None = None
    rotor_lag_prior: float = 0.03
    delay_prior: int = 1
    gyroscopic_prior: bool = True
    counts_prior: tuple[int, int, int] = (4096, 8192, 4096)
    noise_prior: tuple[float, float, float] = (5e-4, 5e-4, 5e-4)
    accel_psd: tuple[float, float, float] = SMOOTH_ACCEL_PSD
    dist_psd: tuple[float, float, float] = (1e-2, 1e-2, 1e-2)
    dist_max: tuple[float, float, float] = (5.0, 5.0, 20.0)
    use_estimate: bool = True
    eta: tuple[float, float, float] = (1.3, 1.7, 7.0)
    K: tuple[float, float, float] = (5.8, 1.7, 33.0)
    gamma: tuple[float, float, float, float] = (0.5, 0.5, 0.2, 0.2)
    p_hat0: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    p_box: tuple[float, float] = (0.4, 2.5)
    min_v1_fraction: float = -math.inf
    pause_when_saturated: bool = True
    deadzone: tuple[float, float, float] = (0.0, 0.0, 0.0)
    feedforward_bandwidth: float = math.inf
    feedforward_rate_limit: float = 1.9
    pitch_horizon: float = 0.03
    pitch_lead: float = 0.0
    lead_bandwidth: float = 50.0
    thrust_reserve: float = 0.02
    tilt_reserve: float = 0.15
    pitch_priority: float = 0.15
    priority_bandwidth: float = 10.0
    min_tilt: float = 0.1
    saturation: str = "none"
    theta_derivative: str = "filter"
    filter_bandwidth: float = SMOOTH_FILTER_BANDWIDTH
    pitch_limit: float = 0.45
    theta_star_rate: float = 1.2
    pitch_rate_bound: float = math.inf
    name: str = "adaptive-lab"
    _plant_prior: object = field(default=None, init=False, repr=False, compare=False)

    kind = Kind.ADAPTIVE_LAB
    signal_names = SIGNALS
    gain_shapes = (
        ("eta", 3, "positive"), ("K", 3, "positive"), ("gamma", 4, "nonneg"),
        ("p_hat0", 4, None), ("accel_psd", 3, "positive"), ("dist_psd", 3, "positive"),
        ("dist_max", 3, "nonneg"), ("noise_prior", 3, "nonneg"), ("deadzone", 3, "nonneg"),
    )  # fmt: skip

    def __post_init__(self):
        super().__post_init__()
        put = object.__setattr__
        choice(self.model, "adaptive-lab model", list(PLANT_PRESETS))
        if self.prior is not None:
            self._read_prior()
        if self.motor_limits is not None:
            lo, hi = number_tuple(self.motor_limits, "adaptive-lab motor_limits", 2)
            if not lo < hi:
                raise ConfigError(f"adaptive-lab motor_limits needs low < high, got {(lo, hi)}")
            put(self, "motor_limits", (lo, hi))
        lo, hi = number_tuple(self.p_box, "adaptive-lab p_box", 2, positive=True)
        if not lo <= 1.0 <= hi:
            raise ConfigError(f"adaptive-lab p_box must hold 1 (the prior), got {(lo, hi)}")
        put(self, "p_box", (lo, hi))
        for key, kw in (
            ("rotor_lag_prior", {"nonneg": True}), ("min_v1_fraction", {"allow_inf": True}),
            ("feedforward_bandwidth", {"positive": True, "allow_inf": True}),
            ("feedforward_rate_limit", {"positive": True, "allow_inf": True}),
            ("pitch_horizon", {"nonneg": True}), ("pitch_lead", {"nonneg": True}),
            ("lead_bandwidth", {"positive": True}), ("thrust_reserve", {"nonneg": True}),
            ("tilt_reserve", {"nonneg": True}), ("min_tilt", {"nonneg": True}),
            ("pitch_priority", {"nonneg": True}), ("priority_bandwidth", {"positive": True}),
            ("theta_star_rate", {"positive": True, "allow_inf": True}),
            ("pitch_rate_bound", {"positive": True, "allow_inf": True}),
        ):  # fmt: skip
            put(self, key, number(getattr(self, key), f"adaptive-lab {key}", **kw))
        put(self, "delay_prior", integer(self.delay_prior, "adaptive-lab delay_prior"))
        counts = tuple(integer(c, "adaptive-lab counts_prior") for c in self.counts_prior)
        if len(counts) != 3:
            raise ConfigError(f"adaptive-lab counts_prior needs 3 integers, got {counts}")
        put(self, "counts_prior", counts)
        for key in ("gyroscopic_prior", "use_estimate", "pause_when_saturated"):
            if not isinstance(getattr(self, key), bool):
                raise ConfigError(f"adaptive-lab {key} must be true or false")

    def _read_prior(self):
        """The ``prior`` file into the plant, rotor-lag and delay priors (a lag or delay
        set apart from the file's is a ConfigError)."""
        from .prior import read_prior

        if not isinstance(self.prior, str) or not self.prior:
            raise ConfigError(f"adaptive-lab prior must be a plant file's path, got {self.prior!r}")
        found = read_prior(self.prior)
        object.__setattr__(self, "_plant_prior", found.plant)
        for key, value in (("rotor_lag_prior", found.rotor_lag), ("delay_prior", found.delay)):
            own = getattr(self, key)
            if value is None or own == value:
                continue
            if own != type(self).__dataclass_fields__[key].default:
                raise ConfigError(f"adaptive-lab {key} = {own} and prior {self.prior!r} "
                                  f"(which gives {value}): set one of them")  # fmt: skip
            object.__setattr__(self, key, value)

    @property
    def nominal(self):
        """The nominal parameters the controller is told (never the simulated plant): the
        ``prior`` file's plant, else the ``model`` preset's."""
        return PLANT_PRESETS[self.model] if self._plant_prior is None else self._plant_prior

    def forces(self) -> tuple[float, float]:
        """Per-motor force limits [N] the allocation respects."""
        return self.motor_limits or MODEL_LIMITS[self.model]

    def absolute_gains(self) -> dict[str, np.ndarray]:
        """K and Γ of Eqs. 11–12 from the normalised gains and the prior P₀ (Eq. 10):
        K_• = K̄_• P₀_• (so that K̄ is the rate [1/s] at which s decays for P̂ = P),
        Γ_i = γ̄_i P₀_i² and the projection box p_box · P₀ (``p_min``, ``p_max``)."""
        p0 = self.nominal.regressor_params()
        k = np.array(self.K) * p0[[0, 2, 3]]
        gamma = np.array(self.gamma) * p0**2
        a, b = p0 * self.p_box[0], p0 * self.p_box[1]
        return {"K": k, "gamma": gamma, "p_min": np.minimum(a, b), "p_max": np.maximum(a, b),
                "p_hat0": np.array(self.p_hat0) * p0}  # fmt: skip

    def thrust_floor(self, hover_thrust: float) -> float:
        """The floor of v1 [N]: ``min_v1_fraction`` of the prior's hover thrust, −inf while the
        fraction is −inf (off), also for a prior whose hover thrust is negative."""
        if self.min_v1_fraction == -math.inf:
            return -math.inf
        return self.min_v1_fraction * hover_thrust

    def kernel(self, dt: float) -> tuple[int, np.ndarray, np.ndarray]:
        prior, (lo, hi) = self.nominal, self.forces()
        g = self.absolute_gains()
        quanta = [2.0 * math.pi / c if c else 0.0 for c in self.counts_prior]
        est = estimator_params(
            dt, model=prior, gyroscopic=self.gyroscopic_prior, rotor_lag=self.rotor_lag_prior,
            force_limits=(lo, hi), delay=self.delay_prior, quanta=quanta,
            noise_std=self.noise_prior, accel_psd=self.accel_psd, dist_psd=self.dist_psd,
            dist_max=self.dist_max,
        )  # fmt: skip
        params = PARAMS.pack(
            **self.autopilot_fields(dt), eta=self.eta, K=g["K"], gamma=g["gamma"],
            p_min=g["p_min"], p_max=g["p_max"],
            min_v1=self.thrust_floor(prior.hover_thrust),
            feedforward_decay=math.exp(-self.feedforward_bandwidth * dt),
            feedforward_rate_limit=self.feedforward_rate_limit,
            pause=float(self.pause_when_saturated),
            deadzone=self.deadzone, horizon=self.pitch_horizon, lead=self.pitch_lead,
            lead_decay=math.exp(-self.lead_bandwidth * dt), pitch_gain=prior.L_h / prior.J_theta,
            motor=(lo, hi), reserve=self.thrust_reserve * (hi - lo),
            tilt_reserve=self.tilt_reserve * (hi - lo), min_tilt=self.min_tilt,
            pitch_priority=self.pitch_priority * (hi - lo),
            priority_decay=math.exp(-self.priority_bandwidth * dt),
            use_estimate=float(self.use_estimate),
            theta_rate=self.theta_star_rate, pitch_rate_bound=self.pitch_rate_bound,
            **EST_PARAMS.unpack(est),
        )  # fmt: skip
        state = np.zeros(STATE.size)
        state[_PHAT : _PHAT + 4] = g["p_hat0"]
        return self.kind, params, state

    @staticmethod
    def estimates(state) -> np.ndarray:
        """P̂ (Eq. 10 order) held in a controller state from ``init``/``step``."""
        return state.memory[_PHAT : _PHAT + 4]

    def lyapunov(self, signals: dict, true_params) -> dict[str, np.ndarray]:
        """V = ½ (Σ P_• s_•² + Σ P̃ᵀ Γ⁻¹ P̃) along a run (the inertia-weighted form of
        Theorem 1, with this controller's absolute Γ); analysis only."""
        p = np.asarray(true_params, float)
        gamma = self.absolute_gains()["gamma"]
        names = ("P_eps_J", "P_eps_G", "P_psi", "P_theta")
        est = sum((signals[k] - p[i]) ** 2 / gamma[i] for i, k in enumerate(names) if gamma[i] > 0)
        s2 = [signals[k] ** 2 for k in ("s_eps", "s_psi", "s_theta")]
        v = 0.5 * (p[0] * s2[0] + p[2] * s2[1] + p[3] * s2[2]) + 0.5 * est
        return {"V": v, "V_weighted": v}
