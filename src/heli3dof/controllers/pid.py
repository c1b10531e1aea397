"""PID baseline through the same autopilot (ours: the paper gives no PID equations).

Per axis • with error e = • − •* (θ* from Eq. 6 for the pitch loop):
    v1 = −K_p e_ε − K_i ∫e_ε − K_d d_ε,   v2 = … ψ …,   u2 = … θ − θ_c …
where d = •̇ (derivative on the measurement, the default: no kick at reference steps) or
d = ė (derivative on the error). Default gains (ours, documented in the report):
- roll K_p = K_ε η_ε = 1000, the paper's feedback part, with K_i = 1000 (integral time
  1 s: the integrator must build the hover thrust the adaptive controller learns as P̂_ε,2);
- yaw K_p = 20, K_i = 4 (5 s); pitch K_p = 100, no integrator (Eq. 1c has no steady load);
- derivative times K_d/K_p of 0.1 s (roll, pitch) and 0.5 s (yaw).
Yaw and pitch gains were picked from a grid (yaw 5–30, pitch 20–100) with roll fixed, as a
design that keeps control in all six paper presets; the pitch loop (√(100 L_h/J_θ) ≈ 19
rad/s) is then well above the yaw loop (√(20 L_a/J_ψ) ≈ 3.6 rad/s). Anti-windup by
conditional integration: an axis's integrator holds while its output is clipped and the
error would drive it further into the limit.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..jit import njit
from ..layout import Layout
from ..validate import choice
from .autopilot import AUTOPILOT, DT, MEMORY, inputs_clipped, limit_u2, realise
from .base import AutopilotController
from .kinds import Kind

#: Signal rows: v1, v2, θ*, saturated, θ_c, the error integrals per axis.
SIGNAL_ROWS = Layout(
    "pid signals", ("v1", 1), ("v2", 1), ("theta_star", 1), ("saturated", 1), ("theta_cmd", 1),
    ("integral", 3),
)  # fmt: skip
SIGNALS = SIGNAL_ROWS.row_names(integral=("int_eps", "int_psi", "int_theta"))
_S_V1, _S_V2, _S_THETA_STAR, _S_SAT, _S_CMD, _S_INT = (
    SIGNAL_ROWS.at(f) for f in ("v1", "v2", "theta_star", "saturated", "theta_cmd", "integral")
)
DERIVATIVES = ("measurement", "error")
#: Parameter vector: the autopilot block, gains per axis (ε, ψ, θ), the derivative mode.
PARAMS = Layout("pid parameters", AUTOPILOT, ("kp", 3), ("ki", 3), ("kd", 3), ("derivative", 1))
#: State: the pitch-command memory, then the integrals of the errors per axis.
STATE = Layout("pid state", MEMORY, ("integral", 3))
_KP, _KI, _KD, _DMODE = (PARAMS.at(f) for f in ("kp", "ki", "kd", "derivative"))
_INT = STATE.at("integral")
_MEMORY = MEMORY.size


@njit(cache=True)
def _pid(params, state, axis, e, rate, rate_ref):
    d = rate if params[_DMODE] == 0.0 else rate - rate_ref
    return (
        -params[_KP + axis] * e - params[_KI + axis] * state[_INT + axis] - params[_KD + axis] * d
    )


@njit(cache=True)
def _integrate(state, axis, e, raw, clipped, dt):
    """Conditional integration: hold while clipped and integrating would push further."""
    if not (clipped and (-e) * raw > 0.0):
        state[_INT + axis] += e * dt


@njit(cache=True)
def pid_step(params, state, y, r, signals):
    """One sample of the PID autopilot: returns (u1, u2), updates ``state``, writes ``signals``."""
    dt = params[DT]
    e_e, e_p = y[0] - r[0], y[1] - r[1]
    raw1 = _pid(params, state, 0, e_e, y[3], r[2])
    raw2 = _pid(params, state, 1, e_p, y[4], r[3])
    v1, v2, u1, theta_star, th_c, dth_c, _, sat = realise(params, state[:_MEMORY], raw1, raw2, y[0])
    e_t = y[2] - th_c
    raw_u2 = _pid(params, state, 2, e_t, y[5], dth_c)
    u2, sat = limit_u2(params, raw_u2, sat)
    signals[_S_V1], signals[_S_V2], signals[_S_THETA_STAR] = v1, v2, theta_star
    signals[_S_SAT], signals[_S_CMD] = sat, th_c
    for i in range(3):
        signals[_S_INT + i] = state[_INT + i]
    # With saturation on (u1, u2) the roll and yaw outputs are clipped through u1.
    thrust_clipped = inputs_clipped(params, u1, sat)
    _integrate(state, 0, e_e, raw1, raw1 != v1 or thrust_clipped, dt)
    _integrate(state, 1, e_p, raw2, raw2 != v2 or thrust_clipped, dt)
    _integrate(state, 2, e_t, raw_u2, raw_u2 != u2, dt)
    return u1, u2


@dataclass(frozen=True)
class PIDController(AutopilotController):
    """PID per axis through the autopilot; gains per axis (ε, ψ, θ).

    kp [N/rad], ki [N/(rad s)], kd [N s/rad]; derivative: "measurement" or "error".
    """

    kp: tuple[float, float, float] = (1000.0, 20.0, 100.0)
    ki: tuple[float, float, float] = (1000.0, 4.0, 0.0)
    kd: tuple[float, float, float] = (100.0, 10.0, 10.0)
    derivative: str = "measurement"
    name: str = field(default="pid", init=False)

    kind = Kind.PID
    signal_names = SIGNALS
    gain_shapes = (("kp", 3, "nonneg"), ("ki", 3, "nonneg"), ("kd", 3, "nonneg"))

    def __post_init__(self):
        super().__post_init__()
        choice(self.derivative, "pid derivative", DERIVATIVES)

    def kernel(self, dt: float) -> tuple[int, np.ndarray, np.ndarray]:
        params = PARAMS.pack(
            **self.autopilot_fields(dt), kp=self.kp, ki=self.ki, kd=self.kd,
            derivative=DERIVATIVES.index(self.derivative),
        )  # fmt: skip
        return self.kind, params, np.zeros(STATE.size)
