"""backstepping: adaptive integral backstepping through the paper's autopilot.

Method: adaptive integral backstepping for the 3-DOF helicopter of Gao and Fang (2012), written
here from the method's textbook form (Krstić, Kanellakopoulos and Kokotović 1995, with the
integral action of integral backstepping); Gao and Fang's own equations and gains are not
reproduced (their gains are for their rig, not Table 1), so the defaults below are ours.

Each axis is a second-order system with unknown ratios (Eq. 3 divided by L):
    a_ε ε̈ = v1 + b_ε cos ε,   a_ψ ψ̈ = v2,   a_θ θ̈ = u2,
with a_ε = J_ε/L_a, b_ε = G/L_a, a_ψ = J_ψ/L_a, a_θ = J_θ/L_h (the paper's P of Eq. 10).
Per axis, with the command x_d (ε*, ψ* from the reference; θ_c from the autopilot's pitch
command, Eq. 6 and its derivatives):
    z1 = x − x_d,   χ = ∫ z1 dt,
    α  = ẋ_d − c1 z1 − λ χ                    (the virtual rate, with integral action)
    z2 = ẋ − α,     α̇ = ẍ_d − c1 (ẋ − ẋ_d) − λ z1
    u  = Υᵀ P̂ − k z1 − c2 z2,   Υ_ε = [α̇_ε, −cos ε],  Υ_ψ = α̇_ψ,  Υ_θ = α̇_θ
    dP̂/dt = −Γ Υ z2   (forward Euler, projected onto [p_min, p_max]).
With V = ½ k (λ χ² + z1²) + ½ a z2² + ½ P̃ᵀ Γ⁻¹ P̃ (P̃ = P̂ − P) the law gives
V̇ = −k c1 z1² − c2 z2² ≤ 0 in continuous time without saturation; the −k z1 term is what
backstepping adds to the paper's law (for λ = k = 0 it is Eq. 11 with s = z2, η = c1, K = c2).

Through the autopilot, not on the forces: Eq. 1 is underactuated and the yaw acts only through
the pitch (J_ψ ψ̈ = L_a cos ε sin θ u1). A backstepping design on the forces has to make θ the
virtual control of yaw; the autopilot's θ* (Eq. 6) is exactly that virtual control once v2 is
the virtual yaw input. Using the same autopilot (saturation of v1, v2, u2 at ±limit, θ* and its
derivatives) as the paper's controller, PID and SMC keeps the decoupling identical, so the
comparison measures the control law. The recorded θ* is the autopilot's (e_θ = θ − θ* counts
in σ_e and in the loss rule, as for the paper's controller).

Anti-windup: the integrators χ hold and the adaptation pauses while a signal is clipped.
Plain Python (no compiled kernel): it runs in the engine's Python loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from ..validate import number, number_tuple
from .autopilot import AUTOPILOT, DT, MEMORY, limit_u2, realise
from .base import COMMON_SIGNALS, AutopilotController, check_autopilot_options

SIGNALS = (
    *COMMON_SIGNALS,
    "theta_cmd", "dtheta_cmd", "ddtheta_cmd", "z2_eps", "z2_psi", "z2_theta",
    "P_eps_J", "P_eps_G", "P_psi", "P_theta", "int_eps", "int_psi", "int_theta",
)  # fmt: skip


@dataclass(frozen=True)
class BacksteppingState:
    """Explicit state: the autopilot's parameter block for this dt (``autopilot.AUTOPILOT``,
    never changed), its pitch-command memory (``autopilot.MEMORY``), the integrals χ of
    (e_ε, e_ψ, e_θ) [rad s] and the estimates P̂ (Eq. 10 order)."""

    params: np.ndarray
    memory: np.ndarray
    integral: np.ndarray
    p_hat: np.ndarray


def autopilot_vector(controller, dt: float) -> np.ndarray:
    """The AUTOPILOT parameter block of ``controller`` (which has the autopilot fields of
    ``AutopilotController``) for the sample time ``dt`` [s]."""
    return AUTOPILOT.pack(**AutopilotController.autopilot_fields(controller, dt))


def axis_terms(x, dx, xd, dxd, ddxd, chi, c1, lam):
    """(z1, z2, α̇) of one axis: position [rad], rate [rad/s], command (x_d, ẋ_d, ẍ_d),
    integral χ [rad s] and the gains c1 [1/s], λ [1/s²] (module docstring)."""
    z1 = x - xd
    z2 = dx - (dxd - c1 * z1 - lam * chi)
    dalpha = ddxd - c1 * (dx - dxd) - lam * z1
    return z1, z2, dalpha


def rate_limited(value, previous, step):
    """``value`` moved at most ``step`` from ``previous``."""
    return min(max(value, previous - step), previous + step)


def check_pairs(label, lo, hi):
    if any(a > b for a, b in zip(lo, hi, strict=True)):
        raise ConfigError(f"{label} p_min {lo} exceeds p_max {hi}")


@dataclass(frozen=True)
class BacksteppingController:
    """Adaptive integral backstepping through the autopilot (module docstring).

    c1: virtual-rate gains per axis (ε, ψ, θ) [1/s]; c2: feedback gains on z2 [N s/rad];
    k: gains on z1 [N/rad] (the backstepping cross term); lam: integral gains λ [1/s²]
    (0: no integral action on that axis); gamma: adaptation gains for (P_ε,J, P_ε,G, P_ψ,
    P_θ); p_hat0: initial estimates (0 as in the paper's Sec. 4.1); p_min, p_max: the
    projection box (the inertia ratios are known to be positive). The autopilot options
    (limit [N], saturation, θ* derivative, command filter [rad/s], pitch limits [rad,
    rad/s]) are those of ``AutopilotController``; min_v1: thrust floor [N] (v1 ≥ min_v1);
    hold_when_saturated: χ and P̂ hold at a clipped sample (anti-windup; off, the law with
    λ = k = 0 is the paper's Eq. 11-12 sample for sample).

    Defaults (ours): Γ and P̂(0) = 0 the paper's; the pitch limit 0.62 rad and thrust floor
    0.01 N of the robust variant (without them the θ* of Eq. 6 flips on the 1 rad jumps and
    the initial errors, as the paper's controller does); c1, c2, k, λ from a 36-point grid
    (c1_ε ∈ {20, 40}, c1_θ ∈ {10, 16, 25}, c2_θ ∈ {1.5, 3, 5}, k_θ ∈ {2, 8}) over nominal,
    disturbances, initial-conditions, mass-x2 and realistic: the one point that kept control
    on all five with the lowest nominal σ_e. realistic is marginal: most neighbours lose it.
    """

    c1: tuple[float, float, float] = (20.0, 5.0, 25.0)
    c2: tuple[float, float, float] = (25.0, 5.5, 3.0)
    k: tuple[float, float, float] = (20.0, 1.0, 8.0)
    lam: tuple[float, float, float] = (4.0, 0.5, 0.0)
    gamma: tuple[float, float, float, float] = (4.5e-2, 0.3, 8e-3, 5e-2)
    p_hat0: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    p_min: tuple[float, float, float, float] = (0.0, -math.inf, 0.0, 0.0)
    p_max: tuple[float, float, float, float] = (math.inf,) * 4
    limit: float = 20.0
    saturation: str = "virtual"
    theta_derivative: str = "difference"
    filter_bandwidth: float = 50.0
    pitch_limit: float = 0.62
    pitch_rate_limit: float = math.inf
    min_v1: float = 0.01
    hold_when_saturated: bool = True
    name: str = "backstepping"

    signal_names = SIGNALS
    gain_shapes = (
        ("c1", 3, "positive"), ("c2", 3, "positive"), ("k", 3, "nonneg"), ("lam", 3, "nonneg"),
        ("gamma", 4, "nonneg"), ("p_hat0", 4, None),
    )  # fmt: skip

    def __post_init__(self):
        check_autopilot_options(self)
        for key in ("p_min", "p_max"):
            value = number_tuple(getattr(self, key), f"{self.name} controller {key}", 4,
                                 allow_inf=True)  # fmt: skip
            object.__setattr__(self, key, value)
        check_pairs(f"{self.name} controller", self.p_min, self.p_max)
        if not isinstance(self.hold_when_saturated, bool):
            raise ConfigError(f"{self.name} hold_when_saturated must be true or false, "
                              f"got {self.hold_when_saturated!r}")  # fmt: skip
        object.__setattr__(self, "min_v1", number(self.min_v1, f"{self.name} min_v1",
                                                  allow_inf=True))  # fmt: skip

    def init(self, dt: float) -> BacksteppingState:
        p0 = np.clip(np.array(self.p_hat0, float), self.p_min, self.p_max)
        return BacksteppingState(autopilot_vector(self, dt), np.zeros(MEMORY.size), np.zeros(3), p0)

    def step(self, t: float, y, ref, state: BacksteppingState):
        params = state.params
        memory, chi, p = state.memory.copy(), state.integral, state.p_hat
        dt = params[DT]
        eps, psi, theta, d_eps, d_psi, d_theta = (float(v) for v in y)
        c1, c2, k, lam = self.c1, self.c2, self.k, self.lam
        z1e, z2e, ae = axis_terms(eps, d_eps, ref[0], ref[2], ref[4], chi[0], c1[0], lam[0])
        z1p, z2p, ap = axis_terms(psi, d_psi, ref[1], ref[3], ref[5], chi[1], c1[1], lam[1])
        reg_g = -math.cos(eps)
        v1 = max(ae * p[0] + reg_g * p[1] - k[0] * z1e - c2[0] * z2e, self.min_v1)
        v2 = ap * p[2] - k[1] * z1p - c2[1] * z2p
        v1, v2, u1, theta_star, th_c, dth_c, ddth_c, sat = realise(params, memory, v1, v2, eps)
        z1t, z2t, at = axis_terms(theta, d_theta, th_c, dth_c, ddth_c, chi[2], c1[2], lam[2])
        u2, sat = limit_u2(params, at * p[3] - k[2] * z1t - c2[2] * z2t, sat)
        signals = (v1, v2, theta_star, sat, th_c, dth_c, ddth_c, z2e, z2p, z2t, *p, *chi)
        if sat == 0.0 or not self.hold_when_saturated:
            # The yaw's integral and estimate also hold while θ* is held at the pitch limit
            # (the yaw demand is then not realised).
            yaw = 0.0 if abs(theta_star) >= self.pitch_limit else 1.0
            chi = chi + dt * np.array((z1e, yaw * z1p, z1t))
            grad = np.array((ae * z2e, reg_g * z2e, yaw * ap * z2p, at * z2t))
            p = np.clip(p - dt * np.asarray(self.gamma) * grad, self.p_min, self.p_max)
        return (u1, u2), BacksteppingState(params, memory, chi, p), signals
