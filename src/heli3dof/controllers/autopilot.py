"""The decoupling autopilot shared by the controllers (Eqs. 5–6) and θ* derivative methods.

Virtual inputs v1 = cos θ · u1 and v2 = cos ε sin θ · u1 (Eq. 2) are realised by the thrust
u1 = S √(v1² + v2²/cos² ε) (Eq. 5, S = sgn v1, 0 when v1 = 0) and the pitch command
θ* = atan(v2 / (cos ε · v1)) (Eq. 6; ±π/2 with the sign of v2 when v1 = 0, 0 when both are 0).
"""

from __future__ import annotations

import math

import numpy as np

from .. import vmath
from ..jit import inline_njit, njit
from ..layout import Layout

#: θ* derivative methods: backward differences between samples, command filter, zero.
THETA_DERIVATIVES = ("difference", "filter", "zero")
#: Saturation placement: on (v1, v2, u2) as in Fig. 6e, on (u1, u2), or none.
SATURATIONS = ("virtual", "inputs", "none")


@inline_njit
def thrust_pitch_terms(v1, v2, cos_eps):
    """(u1, θ*) from the virtual inputs (Eqs. 5 and 6) [N, rad] and cos ε, branch-free (its
    cases as selects; atan from ``vmath``)."""
    zero = v1 == 0.0
    u1 = math.copysign(math.sqrt(v1 * v1 + v2 * v2 / (cos_eps * cos_eps)), v1)
    theta_star = vmath.atan(v2 / (cos_eps * (1.0 if zero else v1)))
    at_zero = 0.0 if v2 == 0.0 else math.copysign(0.5 * math.pi, v2)
    return (0.0 if zero else u1), (at_zero if zero else theta_star)


@njit(cache=True)
def thrust_and_pitch(v1, v2, eps):
    """(u1, θ*) from the virtual inputs (Eqs. 5 and 6) [N, rad]; cos from ``vmath``."""
    return thrust_pitch_terms(v1, v2, vmath.cos(eps))


@inline_njit
def clip(value, limit):
    """``value`` limited to ±``limit``; returns (clipped value, 1.0 if clipped else 0.0)."""
    out = limit if value > limit else (-limit if value < -limit else value)
    return out, 1.0 if (value > limit or value < -limit) else 0.0


def command_filter_matrices(bandwidth: float, dt: float) -> np.ndarray:
    """Exact zero-order-hold discretisation of the filter ω²/(s+ω)² acting on θ*.

    For the double pole at −ω, e^{A dt} = e^{−ω dt} [[1 + ω dt, dt], [−ω² dt, 1 − ω dt]] and
    the held input adds Γ = [1 − e^{−ω dt}(1 + ω dt), ω² dt e^{−ω dt}].
    Returns [Φ11, Φ12, Φ21, Φ22, Γ1, Γ2] for the state (θ_c, θ̇_c).
    """
    w, decay = bandwidth, math.exp(-bandwidth * dt)
    return np.array([
        decay * (1.0 + w * dt), decay * dt, -decay * w * w * dt, decay * (1.0 - w * dt),
        1.0 - decay * (1.0 + w * dt), decay * w * w * dt,
    ])  # fmt: skip


#: The autopilot block that starts every autopilot controller's parameter vector: the
#: saturation level [N] and placement (index into SATURATIONS), the θ* derivative method
#: (index into THETA_DERIVATIVES), dt [s], the command filter (``command_filter_matrices``),
#: its bandwidth [rad/s], the pitch limit [rad] and the rate limit on θ̇_c [rad/s].
AUTOPILOT = Layout(
    "autopilot", ("limit", 1), ("saturation", 1), ("theta_derivative", 1), ("dt", 1),
    ("filter", 6), ("filter_bandwidth", 1), ("pitch_limit", 1), ("pitch_rate_limit", 1),
)  # fmt: skip
#: The pitch-command memory that starts every autopilot controller's state: θ* and θ̇* of
#: the previous sample, the first-sample flag (0 until the first sample), the filter state.
MEMORY = Layout(
    "pitch-command memory", ("theta_star", 1), ("dtheta_star", 1), ("started", 1),
    ("theta_cmd", 1), ("dtheta_cmd", 1),
)  # fmt: skip
_LIMIT, _SATURATION, _METHOD, DT = (AUTOPILOT.at(f) for f in AUTOPILOT.names[:4])
_FILTER, _BANDWIDTH = AUTOPILOT.at("filter"), AUTOPILOT.at("filter_bandwidth")
_PITCH_LIMIT, _RATE_LIMIT = AUTOPILOT.at("pitch_limit"), AUTOPILOT.at("pitch_rate_limit")
_PREV, _PREV_RATE, STARTED, _CMD, _CMD_RATE = (MEMORY.at(f) for f in MEMORY.names)
_DIFFERENCE, _FILTERED = THETA_DERIVATIVES.index("difference"), THETA_DERIVATIVES.index("filter")
_VIRTUAL, _INPUTS, _NONE = (SATURATIONS.index(s) for s in ("virtual", "inputs", "none"))


if MEMORY.names != ["theta_star", "dtheta_star", "started", "theta_cmd", "dtheta_cmd"]:
    raise ImportError("autopilot: pitch_terms builds the MEMORY tuple in this order")


@inline_njit
def pitch_terms(a, theta_star, mem):
    """Pitch command (θ_c, θ̇_c, θ̈_c) for the pitch loop from θ* at this sample, and the new
    memory: ``a`` starts with AUTOPILOT (an array or a tuple), ``mem`` is the MEMORY tuple.
    "difference": θ_c = θ*, derivatives by backward differences (zero at the first sample);
    "filter": critically damped command filter, initialised at θ* on the first sample, its
    rate limited to the rate limit; "zero": θ_c = θ*, derivatives zero. Branch-free."""
    method, dt = a[_METHOD], a[DT]
    prev, prev_rate, cmd0, cmd_rate0 = mem[_PREV], mem[_PREV_RATE], mem[_CMD], mem[_CMD_RATE]
    first = mem[STARTED] == 0.0
    rate = 0.0 if first else (theta_star - prev) / dt
    accel = 0.0 if first else (rate - prev_rate) / dt
    pos = theta_star if first else cmd0
    vel = 0.0 if first else cmd_rate0
    w, f = a[_BANDWIDTH], _FILTER
    f_accel = w * w * (theta_star - pos) - 2.0 * w * vel
    cmd = a[f] * pos + a[f + 1] * vel + a[f + 4] * theta_star
    cmd_rate = a[f + 2] * pos + a[f + 3] * vel + a[f + 5] * theta_star
    cmd_rate = min(max(cmd_rate, -a[_RATE_LIMIT]), a[_RATE_LIMIT])
    difference, filtered = method == _DIFFERENCE, method == _FILTERED
    mem = (theta_star if difference else prev, rate if difference else prev_rate, 1.0,
           cmd if filtered else cmd0, cmd_rate if filtered else cmd_rate0)  # fmt: skip
    th_c = pos if filtered else theta_star
    dth_c = rate if difference else (vel if filtered else 0.0)
    ddth_c = accel if difference else (f_accel if filtered else 0.0)
    return th_c, dth_c, ddth_c, mem


@inline_njit
def _memory(mem):
    return mem[0], mem[1], mem[2], mem[3], mem[4]


@inline_njit
def _store_memory(mem, values):
    mem[0], mem[1], mem[2], mem[3], mem[4] = values


@njit(cache=True)
def pitch_command(params, theta_star, mem):
    """``pitch_terms`` on a parameter vector starting with AUTOPILOT; ``mem`` (MEMORY) is
    updated in place."""
    th_c, dth_c, ddth_c, values = pitch_terms(params, theta_star, _memory(mem))
    _store_memory(mem, values)
    return th_c, dth_c, ddth_c


@inline_njit
def realise_terms(a, mem, v1, v2, cos_eps, cos_limit):
    """Saturation, Eqs. 5–6 and the pitch command for the virtual inputs (v1, v2), given
    cos ε and cos θ_max (``a``: AUTOPILOT first, ``mem``: the MEMORY tuple). Branch-free: the
    placements and the pitch limit as selects.

    With a pitch limit θ_max (inf in the paper), |θ*| is held at θ_max and u1 then realises
    v1 alone (u1 = v1 / cos θ_max), so the yaw demand is what gives way.
    Returns (v1, v2, u1, θ*, θ_c, θ̇_c, θ̈_c, saturated, memory) with v1, v2 as applied.
    """
    limit, mode, pitch_limit = a[_LIMIT], a[_SATURATION], a[_PITCH_LIMIT]
    c1, f1 = clip(v1, limit)
    c2, f2 = clip(v2, limit)
    virtual = mode == _VIRTUAL
    v1 = c1 if virtual else v1
    v2 = c2 if virtual else v2
    sat = max(f1, f2) if virtual else 0.0
    u1, theta_star = thrust_pitch_terms(v1, v2, cos_eps)
    over = abs(theta_star) > pitch_limit
    u1 = v1 / cos_limit if over else u1
    theta_star = math.copysign(pitch_limit, theta_star) if over else theta_star
    cu1, fu1 = clip(u1, limit)
    inputs = mode == _INPUTS
    u1 = cu1 if inputs else u1
    sat = fu1 if inputs else sat
    th_c, dth_c, ddth_c, mem = pitch_terms(a, theta_star, mem)
    return v1, v2, u1, theta_star, th_c, dth_c, ddth_c, sat, mem


@inline_njit
def cos_limit(params):
    """cos θ_max of the pitch limit (1 when there is none: never used, and cos inf is NaN)."""
    limit = params[_PITCH_LIMIT]
    return math.cos(limit) if math.isfinite(limit) else 1.0


@njit(cache=True)
def realise(params, memory, v1, v2, eps):
    """``realise_terms`` with cos ε from ``vmath``; ``memory`` (MEMORY) is updated in place.
    Returns (v1, v2, u1, θ*, θ_c, θ̇_c, θ̈_c, saturated)."""
    out = realise_terms(params, _memory(memory), v1, v2, vmath.cos(eps), cos_limit(params))
    _store_memory(memory, out[8])
    return out[0], out[1], out[2], out[3], out[4], out[5], out[6], out[7]


@inline_njit
def limit_u2(params, u2, sat):
    """u2 clipped unless saturation is 'none'; returns (u2, saturated). Branch-free."""
    clipped, f = clip(u2, params[_LIMIT])
    on = params[_SATURATION] != _NONE
    return (clipped if on else u2), (max(sat, f) if on else sat)


@njit(cache=True)
def inputs_clipped(params, u1, sat) -> bool:
    """Whether the thrust u1 was clipped (saturation on the inputs)."""
    return params[_SATURATION] == _INPUTS and sat != 0.0 and abs(u1) == params[_LIMIT]
