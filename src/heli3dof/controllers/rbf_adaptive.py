"""rbf-adaptive: backstepping with RBF neural networks for the unmodelled dynamics.

Method: robust adaptive RBF neural-network control of the 3-DOF helicopter, backstepping as the
framework and radial basis function networks approximating what the model misses (Zou and Zheng
2015; Chen et al. 2016 use an RBF network the same way, as a disturbance observer). Written here
from that structure; the sources' own gains are for their rigs, so the defaults are ours.

Per axis the controller knows a prior model (``model``, a name in ``PLANT_PRESETS``: the ratios
P₀ = [J_ε/L_a, G/L_a, J_ψ/L_a, J_θ/L_h] of Eq. 10) and writes the truth as
    a ẍ = u + b φ(x) + f(ξ),
f collecting every mismatch (wrong inertia × acceleration, wrong gravity term, friction, rotor
lag). With the backstepping variables of ``backstepping`` (z1, χ, α, z2, α̇) the law is
    u = Υᵀ P₀ − Ŵᵀ h(ξ) − k z1 − c2 z2,
    dŴ/dt = Γ_w (h(ξ) z2 − σ Ŵ)                   (σ-modification keeps Ŵ bounded)
with h the Gaussian basis h_j = exp(−|ξ̄ − c_j|² / (2 w²)) on the normalised inputs
ξ̄ = (x / s_x, ẋ / s_v, α̇ / s_a), centres c_j on the grid {−1, 0, 1}³ (27 nodes) plus a
constant node (a bias: constant torques, gravity error). With V = ½ k (λ χ² + z1²) + ½ a z2²
+ ½ W̃ᵀ Γ_w⁻¹ W̃ (W̃ = Ŵ − W, f = Wᵀh + δ) the law gives V̇ ≤ −k c1 z1² − c2 z2² + z2 δ
− σ W̃ᵀŴ: the errors are uniformly ultimately bounded (a residual set set by δ and σ).

Through the paper's autopilot (saturation of v1, v2, u2 at ±limit, θ* and its derivatives),
for the reason ``backstepping`` gives; the recorded θ* is the autopilot's. Thrust floor and
pitch limit as the robust variant of the paper's controller (``min_v1``, ``pitch_limit``).
The networks' weights hold while a signal is clipped (the yaw's also while θ* is held).
Plain Python: it runs in the engine's Python loop.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from ..model.params import PLANT_PRESETS
from ..validate import choice, number, number_tuple
from .autopilot import DT, MEMORY, limit_u2, realise
from .backstepping import autopilot_vector, axis_terms, rate_limited
from .base import COMMON_SIGNALS, check_autopilot_options

SIGNALS = (
    *COMMON_SIGNALS,
    "theta_cmd", "dtheta_cmd", "ddtheta_cmd", "z2_eps", "z2_psi", "z2_theta",
    "f_eps", "f_psi", "f_theta", "W_norm",
)  # fmt: skip

#: Centres of the Gaussian nodes on the normalised inputs (27), then the constant node.
CENTRES = np.array(list(itertools.product((-1.0, 0.0, 1.0), repeat=3)))
NODES = CENTRES.shape[0] + 1


def basis(xi: np.ndarray, width: float) -> np.ndarray:
    """h(ξ̄): the Gaussian nodes at ``CENTRES`` of width ``width`` and a constant 1, (NODES,)
    for one normalised input ξ̄ (3,), (m, NODES) for m of them (m, 3)."""
    xi = np.asarray(xi, float)
    d2 = ((CENTRES - xi[..., None, :]) ** 2).sum(axis=-1)
    h = np.ones((*xi.shape[:-1], NODES))
    h[..., :-1] = np.exp(d2 * (-0.5 / (width * width)))
    return h


@dataclass(frozen=True)
class RBFState:
    """Explicit state: the autopilot block (never changed), its pitch-command memory, the
    integrals χ [rad s], the weights Ŵ (3, NODES) [N] of the three networks, the prior P₀
    (never changed) and the yaw feedforward's last α̇_ψ [rad/s²] (NaN before the first
    sample)."""

    params: np.ndarray
    memory: np.ndarray
    integral: np.ndarray
    weights: np.ndarray
    prior: tuple
    feedforward: float = math.nan


@dataclass(frozen=True)
class RBFAdaptiveController:
    """Backstepping with RBF networks per axis (module docstring).

    model: the prior (a name in PLANT_PRESETS); c1 [1/s], c2 [N s/rad], k [N/rad], lam
    [1/s²] per axis (ε, ψ, θ): the backstepping gains; gamma_w: learning rates Γ_w per axis
    [1/s]; sigma: σ-modification [1/s]; scales: (s_x [rad], s_v [rad/s], s_a [rad/s²]) that
    normalise the network inputs; width: the Gaussians' width (normalised units); min_v1:
    thrust floor [N]; feedforward_rate_limit: bound on the rate of the α̇_ψ in the yaw
    feedforward Υ_ψ P₀ [rad/s³] (as the robust variant's jerk limit: a reference step would
    otherwise throw θ* to the pitch limit in one sample); the autopilot options are those of
    ``AutopilotController``.
    """

    model: str = "paper"
    c1: tuple[float, float, float] = (40.0, 5.0, 20.0)
    c2: tuple[float, float, float] = (25.0, 5.5, 5.0)
    k: tuple[float, float, float] = (20.0, 1.0, 10.0)
    lam: tuple[float, float, float] = (4.0, 0.5, 0.0)
    gamma_w: tuple[float, float, float] = (20.0, 5.0, 0.5)
    sigma: float = 0.05
    scales: tuple[float, float, float] = (0.5, 1.0, 5.0)
    width: float = 1.0
    min_v1: float = 0.01
    feedforward_rate_limit: float = 5.0
    limit: float = 20.0
    saturation: str = "virtual"
    theta_derivative: str = "difference"
    filter_bandwidth: float = 50.0
    pitch_limit: float = 0.62
    pitch_rate_limit: float = math.inf
    name: str = "rbf-adaptive"

    signal_names = SIGNALS
    gain_shapes = (
        ("c1", 3, "positive"), ("c2", 3, "positive"), ("k", 3, "nonneg"), ("lam", 3, "nonneg"),
        ("gamma_w", 3, "nonneg"), ("scales", 3, "positive"),
    )  # fmt: skip

    def __post_init__(self):
        check_autopilot_options(self)
        label = f"{self.name} controller"
        choice(self.model, f"{label} model", list(PLANT_PRESETS))
        put = object.__setattr__
        put(self, "sigma", number(self.sigma, f"{label} sigma", nonneg=True))
        put(self, "width", number(self.width, f"{label} width", positive=True))
        put(self, "min_v1", number(self.min_v1, f"{label} min_v1", allow_inf=True))
        rate = number(self.feedforward_rate_limit, f"{label} feedforward_rate_limit",
                      positive=True, allow_inf=True)  # fmt: skip
        put(self, "feedforward_rate_limit", rate)
        number_tuple(self.scales, f"{label} scales", 3, positive=True)

    def prior(self) -> np.ndarray:
        """P₀ = [J_ε/L_a, G/L_a, J_ψ/L_a, J_θ/L_h] of the prior model (Eq. 10)."""
        return PLANT_PRESETS[self.model].regressor_params()

    def init(self, dt: float) -> RBFState:
        return RBFState(
            autopilot_vector(self, dt),
            np.zeros(MEMORY.size),
            np.zeros(3),
            np.zeros((3, NODES)),
            tuple(self.prior().tolist()),
        )

    def step(self, t: float, y, ref, state: RBFState):
        params, memory = state.params, state.memory.copy()
        chi, w = state.integral, state.weights
        dt = params[DT]
        eps, psi, theta, d_eps, d_psi, d_theta = (float(v) for v in y)
        c1, c2, k, lam, p0 = self.c1, self.c2, self.k, self.lam, state.prior
        sx, sv, sa = self.scales
        z1e, z2e, ae = axis_terms(eps, d_eps, ref[0], ref[2], ref[4], chi[0], c1[0], lam[0])
        z1p, z2p, ap = axis_terms(psi, d_psi, ref[1], ref[3], ref[5], chi[1], c1[1], lam[1])
        he, hp = basis(np.array(((eps, d_eps, ae), (psi, d_psi, ap))) / (sx, sv, sa), self.width)
        fe, fp = float(w[0] @ he), float(w[1] @ hp)
        v1 = ae * p0[0] - math.cos(eps) * p0[1] - fe - k[0] * z1e - c2[0] * z2e
        v1 = max(v1, self.min_v1)
        ff = (
            ap
            if math.isnan(state.feedforward)
            else rate_limited(ap, state.feedforward, self.feedforward_rate_limit * dt)
        )
        v2 = ff * p0[2] - fp - k[1] * z1p - c2[1] * z2p
        v1, v2, u1, theta_star, th_c, dth_c, ddth_c, sat = realise(params, memory, v1, v2, eps)
        z1t, z2t, at = axis_terms(theta, d_theta, th_c, dth_c, ddth_c, chi[2], c1[2], lam[2])
        ht = basis(np.array((theta / sx, d_theta / sv, at / sa)), self.width)
        ft = float(w[2] @ ht)
        u2, sat = limit_u2(params, at * p0[3] - ft - k[2] * z1t - c2[2] * z2t, sat)
        signals = (v1, v2, theta_star, sat, th_c, dth_c, ddth_c, z2e, z2p, z2t, fe, fp, ft,
                   float(np.sqrt((w * w).sum())))  # fmt: skip
        if sat == 0.0:
            yaw = 0.0 if abs(theta_star) >= self.pitch_limit else 1.0
            chi = chi + dt * np.array((z1e, yaw * z1p, z1t))
            grad = np.stack((he * z2e, yaw * hp * z2p, ht * z2t))
            w = w + dt * np.asarray(self.gamma_w)[:, None] * (grad - self.sigma * w)
        return (u1, u2), RBFState(params, memory, chi, w, state.prior, ff), signals
