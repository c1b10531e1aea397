"""LQR with integral action about hover, the controller of the Quanser lab manual.

Linearising Eq. 1 about ε = θ = 0 with the hover thrust u1₀ = −G/L_a gives, for the error
state z = [e_ε, e_ψ, θ, ė_ε, ė_ψ, θ̇, ∫e_ε, ∫e_ψ] and input δu = [u1 − u1₀, u2],
    ë_ε = (L_a/J_ε) δu1,   ë_ψ = (L_a u1₀/J_ψ) θ,   θ̈ = (L_h/J_θ) u2,
and δu = −K z with K = R⁻¹BᵀP from the continuous algebraic Riccati equation. The design
uses a *model* parameter set (the controller's knowledge), never the simulated plant.
Inputs are clipped at ±limit ("inputs") or not ("none"); the integrators hold while an
input is clipped. ``rates = "kalman"`` makes the controller estimate the state itself from
the measured angles (``estimator``: per-axis Kalman filters that know the commanded input
through the *model*, a rotor-lag and a delay prior), as a lab LQR does, instead of using the
sensor stage's rates. There is no θ* here: the recorded θ* equals θ (e_θ ≡ 0), so compare
this controller on the roll and yaw parts of σ_e.
"""

from __future__ import annotations

import functools
import math
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg

from ..errors import ConfigError
from ..jit import njit
from ..layout import Layout
from ..model.params import PLANT_PRESETS, HeliParams
from ..validate import choice, integer, number, number_tuple
from .autopilot import clip
from .base import KernelController
from .estimator import EST_PARAMS, EST_STATE, MAX_DELAY, commit, estimate, estimator_params
from .kinds import Kind

#: Signal rows: the virtual inputs (v1, v2) the thrust realises, θ (its θ*), saturated, the
#: error integrals of elevation and travel.
SIGNAL_ROWS = Layout(
    "lqr signals", ("v1", 1), ("v2", 1), ("theta_star", 1), ("saturated", 1), ("integral", 2)
)
SIGNALS = SIGNAL_ROWS.row_names(integral=("int_eps", "int_psi"))
_S_V1, _S_V2, _S_THETA_STAR, _S_SAT, _S_INT = (
    SIGNAL_ROWS.at(f) for f in ("v1", "v2", "theta_star", "saturated", "integral")
)
SATURATIONS = ("inputs", "none")
RATES = ("sensor", "kalman")
_CLIPPED = SATURATIONS.index("inputs")
#: Parameter vector: input limit [N], saturation mode (index into SATURATIONS), dt [s], hover
#: thrust u1₀ [N], the gain K (2, 8) row by row, whether to estimate the state, and the
#: estimator's block. State: the two error integrals, the estimator's state.
PARAMS = Layout(
    "lqr parameters", ("limit", 1), ("saturation", 1), ("dt", 1), ("hover", 1), ("gain", 16),
    ("estimate", 1), EST_PARAMS,
)  # fmt: skip
STATE = Layout("lqr state", ("integral", 2), EST_STATE)
_LIMIT, _MODE, _DT, _U10, _GAIN, _EST_ON = (PARAMS.at(f) for f in PARAMS.names[:6])
_EST, _EST_END = PARAMS.at(EST_PARAMS.names[0]), PARAMS.at(EST_PARAMS.names[0]) + EST_PARAMS.size
_INT, _ES = STATE.at("integral"), STATE.at(EST_STATE.names[0])
_ES_END = _ES + EST_STATE.size


def linearisation(model: HeliParams) -> tuple[np.ndarray, np.ndarray]:
    """(A (8, 8), B (8, 2)) of the error dynamics about hover (module docstring)."""
    a = np.zeros((8, 8))
    a[0, 3] = a[1, 4] = a[2, 5] = 1.0
    a[4, 2] = model.L_a * model.hover_thrust / model.J_psi
    a[6, 0] = a[7, 1] = 1.0
    b = np.zeros((8, 2))
    b[3, 0] = model.L_a / model.J_eps
    b[5, 1] = model.L_h / model.J_theta
    return a, b


def lqr_gain(model: HeliParams, q, r) -> tuple[np.ndarray, np.ndarray]:
    """(K (2, 8), P (8, 8)) minimising ∫ zᵀQz + δuᵀRδu dt for diagonal Q (8,), R (2,)."""
    k, p = _lqr_gain(model, tuple(map(float, q)), tuple(map(float, r)))
    return k.copy(), p.copy()


@functools.lru_cache(maxsize=64)
def _lqr_gain(model: HeliParams, q: tuple, r: tuple) -> tuple[np.ndarray, np.ndarray]:
    """``lqr_gain``, solved once per design (a controller's validation and each ``kernel``
    call ask for the same gain; a Riccati solve is milliseconds, tens when the cores are
    busy)."""
    a, b = linearisation(model)
    try:
        with warnings.catch_warnings():  # degenerate weights: the ConfigError below says it
            warnings.simplefilter("ignore", RuntimeWarning)
            p = scipy.linalg.solve_continuous_are(a, b, np.diag(q), np.diag(r))
            k = np.linalg.solve(np.diag(r), b.T @ p)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise ConfigError(f"lqr weights q={tuple(q)}, r={tuple(r)}: no LQR gain ({exc})") from None
    if not (np.all(np.isfinite(k)) and np.all(np.isfinite(p))):
        raise ConfigError(f"lqr weights q={tuple(q)}, r={tuple(r)} give a non-finite gain")
    return k, p


@njit(cache=True)
def lqr_step(params, state, y, r, signals):
    """One sample of the LQR: returns (u1, u2), updates the integrators (and the estimator)."""
    est_params, est_state = params[_EST:_EST_END], state[_ES:_ES_END]
    measured = y  # the signals are of the measured angles, with or without the estimator
    if params[_EST_ON] != 0.0:
        x_hat = np.empty(6)
        estimate(est_params, est_state, y, x_hat)
        y = x_hat
    z = np.empty(8)
    z[0], z[1], z[2] = y[0] - r[0], y[1] - r[1], y[2]
    z[3], z[4], z[5] = y[3] - r[2], y[4] - r[3], y[5]
    z[6], z[7] = state[_INT], state[_INT + 1]
    du1, u2 = 0.0, 0.0
    for j in range(8):
        du1 -= params[_GAIN + j] * z[j]
        u2 -= params[_GAIN + 8 + j] * z[j]
    u1 = params[_U10] + du1
    sat = 0.0
    if params[_MODE] == _CLIPPED:
        u1, f1 = clip(u1, params[_LIMIT])
        u2, f2 = clip(u2, params[_LIMIT])
        sat = max(f1, f2)
    signals[_S_V1] = math.cos(measured[2]) * u1
    signals[_S_V2] = math.cos(measured[0]) * math.sin(measured[2]) * u1
    signals[_S_THETA_STAR], signals[_S_SAT] = measured[2], sat
    signals[_S_INT], signals[_S_INT + 1] = state[_INT], state[_INT + 1]
    if sat == 0.0:
        state[_INT] += params[_DT] * z[0]
        state[_INT + 1] += params[_DT] * z[1]
    if params[_EST_ON] != 0.0:
        commit(est_params, est_state, y, 0.5 * (u1 + u2), 0.5 * (u1 - u2))
    return u1, u2


@dataclass(frozen=True)
class LQRController(KernelController):
    """LQR with integral action designed on the ``model`` preset (a name in PLANT_PRESETS),
    or on any ``plant`` (a ``HeliParams``, the controller's design model; see ``design``).

    q: diagonal state weights for [e_ε, e_ψ, θ, ė_ε, ė_ψ, θ̇, ∫e_ε, ∫e_ψ] (the Quanser
    manual's values, reordered); r: input weights for (δu1, u2) [1/N²]; limit [N];
    saturation: "inputs" or "none"; rates: "sensor" (the sensor stage's) or "kalman" (the
    estimator of ``estimator`` inside the controller, with the priors rotor_lag_prior [s],
    delay_prior [samples], counts_prior, noise_prior [rad], the gyroscopic terms, and the
    process-noise PSDs accel_psd, dist_psd; its force limits are none).
    """

    model: str = "paper"
    q: tuple[float, ...] = (100.0, 10.0, 1.0, 0.0, 2.0, 0.0, 10.0, 0.1)
    r: tuple[float, float] = (0.05, 0.05)
    limit: float = 20.0
    saturation: str = "inputs"
    rates: str = "sensor"
    rotor_lag_prior: float = 0.03
    delay_prior: int = 1
    counts_prior: tuple[int, int, int] = (4096, 8192, 4096)
    noise_prior: tuple[float, float, float] = (5e-4, 5e-4, 5e-4)
    accel_psd: tuple[float, float, float] = (1e-3, 1e-3, 1e-3)
    dist_psd: tuple[float, float, float] = (1e-2, 1e-2, 1e-2)
    plant: HeliParams | None = None
    name: str = field(default="lqr", init=False)

    kind = Kind.LQR
    signal_names = SIGNALS
    pitch_command = False  # no θ*: the recorded θ* is θ (e_θ ≡ 0)

    @classmethod
    def design(cls, plant: HeliParams | None = None, Q=None, R=None, **options) -> LQRController:
        """The LQR designed on ``plant`` (the design model; default Table 1) with the
        diagonal weights ``Q`` (8: [e_ε, e_ψ, θ, ė_ε, ė_ψ, θ̇, ∫e_ε, ∫e_ψ]) and ``R`` (2:
        (δu1, u2) [1/N²]), vectors or diagonal matrices (default: the class's ``q``, ``r``);
        ``options`` are the other fields. ``gain()`` is then ``control.lqr`` of
        ``linearisation(plant)`` with those weights."""
        weights: dict[str, Any] = {}
        for key, value, n in (("q", Q, 8), ("r", R, 2)):
            if value is None:
                continue
            m = np.asarray(value, float)
            if m.ndim == 2:
                if m.shape != (n, n) or np.any(m != np.diag(np.diag(m))):
                    raise ConfigError(f"lqr {key.upper()} must be diagonal ({n}, {n}) or ({n},)")
                m = np.diag(m)
            weights[key] = tuple(m.reshape(-1).tolist())
        if plant is not None and not isinstance(plant, HeliParams):
            raise ConfigError(f"lqr plant must be a HeliParams, got {plant!r}")
        return cls(plant=plant, **weights, **options)

    def design_model(self) -> HeliParams:
        """The parameters the gain is designed on: ``plant`` if given, else ``model``'s."""
        return self.plant if self.plant is not None else PLANT_PRESETS[self.model]

    def __post_init__(self):
        choice(self.model, "lqr model", list(PLANT_PRESETS))
        if isinstance(self.plant, dict):  # a scenario file's [controller.plant] table
            try:
                object.__setattr__(self, "plant", HeliParams(**self.plant))
            except TypeError as exc:
                raise ConfigError(f"lqr plant: {exc}") from None
        if self.plant is not None and not isinstance(self.plant, HeliParams):
            raise ConfigError(f"lqr plant must be a HeliParams or a table, got {self.plant!r}")
        object.__setattr__(self, "q", number_tuple(self.q, "lqr q", 8, nonneg=True))
        object.__setattr__(self, "r", number_tuple(self.r, "lqr r", 2, positive=True))
        object.__setattr__(self, "limit", number(self.limit, "lqr limit", positive=True))
        choice(self.saturation, "lqr saturation", SATURATIONS)
        choice(self.rates, "lqr rates", RATES)
        put = object.__setattr__
        put(self, "name", "lqr" if self.rates == "sensor" else "lqr-kalman")
        put(self, "rotor_lag_prior", number(self.rotor_lag_prior, "lqr rotor_lag_prior",
                                            nonneg=True))  # fmt: skip
        put(self, "delay_prior", integer(self.delay_prior, "lqr delay_prior"))
        if not self.delay_prior <= MAX_DELAY:
            raise ConfigError(f"lqr delay_prior must be <= {MAX_DELAY}, got {self.delay_prior}")
        counts = self.counts_prior
        if isinstance(counts, str) or not isinstance(counts, list | tuple) or len(counts) != 3:
            raise ConfigError(f"lqr counts_prior needs 3 integers, got {counts!r}")
        put(self, "counts_prior", tuple(integer(c, "lqr counts_prior") for c in counts))
        for key in ("noise_prior", "accel_psd", "dist_psd"):
            checks = {"nonneg": True} if key == "noise_prior" else {"positive": True}
            put(self, key, number_tuple(getattr(self, key), f"lqr {key}", 3, **checks))
        a, b = linearisation(self.design_model())
        worst = float(np.max(np.linalg.eigvals(a - b @ self.gain()).real))
        if not worst < -1e-9:
            raise ConfigError(
                f"lqr weights q={self.q}, r={self.r} do not stabilise the linearised model "
                f"(largest closed-loop Re λ = {worst:.3g}); weight the integrators and angles"
            )

    def gain(self) -> np.ndarray:
        """K (2, 8) of the design."""
        return lqr_gain(self.design_model(), self.q, self.r)[0]

    def kernel(self, dt: float) -> tuple[int, np.ndarray, np.ndarray]:
        model = self.design_model()
        est = np.zeros(EST_PARAMS.size)  # unused with the sensor stage's rates
        if self.rates == "kalman":
            est = estimator_params(
                dt, model=model, gyroscopic=True, rotor_lag=self.rotor_lag_prior,
                force_limits=(-math.inf, math.inf), delay=self.delay_prior,
                quanta=[2.0 * math.pi / c if c else 0.0 for c in self.counts_prior],
                noise_std=self.noise_prior, accel_psd=self.accel_psd, dist_psd=self.dist_psd,
                dist_max=(5.0, 5.0, 20.0),
            )  # fmt: skip
        params = PARAMS.pack(
            limit=self.limit, saturation=SATURATIONS.index(self.saturation), dt=dt,
            hover=model.hover_thrust, gain=self.gain(), estimate=float(self.rates == "kalman"),
            **EST_PARAMS.unpack(est),
        )  # fmt: skip
        return self.kind, params, np.zeros(STATE.size)
