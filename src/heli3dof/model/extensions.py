"""What a laboratory helicopter adds to Eq. 1 (the paper's Assumptions 4–5 leave it out).

Every extension is off by default; with all of them off the engine integrates Eq. 1 with the
paper's integrator (``plant.rk4_step``), so results are bit for bit those of the ideal plant.
With any of them on, the extended model is integrated by classic RK4 on the state
[ε, ψ, θ, ε̇, ψ̇, θ̇, F_f, F_b]:

    J_ε ε̈ = G cos ε + L_a cos θ (F_f + F_b) + τ_ε − f_ε(ε̇) [− J_ψ sin ε cos ε ψ̇²]
    J_ψ c ψ̈ = L_a cos ε sin θ (F_f + F_b) + τ_ψ − f_ψ(ψ̇)   [c = cos² ε, + 2 J_ψ c tan ε ε̇ ψ̇]
    J_θ θ̈ = L_h (F_f − F_b) + τ_θ − f_θ(θ̇)
    τ_r Ḟ_f = F_f,cmd − F_f,  τ_r Ḟ_b = F_b,cmd − F_b        (rotor lag; F = F_cmd if τ_r = 0)

- friction f(ω) = b ω + c tanh(ω / ω_s): viscous b [N m s/rad] and Coulomb c [N m], the sign
  function smoothed over ω_s [rad/s] so that RK4 stays accurate through ω = 0;
- actuators: each rotor's commanded force F_cmd = (u1 ± u2)/2 is produced by a motor voltage
  V = F_cmd / K_f held within the amplifier's limits, so F_cmd is clipped to K_f · [V_lo, V_hi];
- joint stops on roll/elevation and pitch (yaw/travel turns freely): after every substep an
  angle past its stop is put back on the stop and its outward rate reversed and scaled by the
  restitution (0: the joint stops dead); the run goes on at the stop;
- gyroscopic terms (bracketed above): Lagrange's equations for point masses on the arm, whose
  inertia about the vertical axis is J_ψ cos² ε (the arm's distance to the travel axis is
  L cos ε), give the centrifugal term on ε̈, the Coriolis term on ψ̈ and the 1/cos² ε on the
  yaw input. Derived here for the point-mass case, in the manner of the Lagrangian 3-DOF
  helicopter model of Kiefer, Graichen & Kugi (IEEE TCST 18(4), 944–952, 2010). They conserve
  the energy ½J_ε ε̇² + ½J_ψ cos²ε ψ̇² + ½J_θ θ̇² − G sin ε and the travel momentum
  J_ψ cos²ε ψ̇ when nothing else acts (pinned by tests).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import vmath
from ..errors import ConfigError
from ..jit import inline_njit, njit, specialised
from ..layout import Layout
from ..validate import number, number_tuple
from .params import GRAVITY, INV_J_EPS, INV_J_PSI, INV_J_THETA, PITCH_GAIN, ROLL_GAIN, YAW_GAIN

#: ``PlantExtensions.vector()``: whether any extension is on, friction per axis, the Coulomb
#: smoothing velocity, the rotor lag, the per-rotor force limits [N], each joint stop as
#: (on, low, high), the restitution and the gyroscopic flag.
VECTOR = Layout(
    "plant extensions", ("on", 1), ("viscous", 3), ("coulomb", 3), ("coulomb_velocity", 1),
    ("rotor_lag", 1), ("force_low", 1), ("force_high", 1), ("roll_stops", 3),
    ("pitch_stops", 3), ("restitution", 1), ("gyroscopic", 1),
)  # fmt: skip
_ON, _VISC, _COUL, _WS, _LAG, _FLO, _FHI, _ROLL_STOPS, _PITCH_STOPS, _RESTITUTION, _GYRO = (
    VECTOR.at(f) for f in VECTOR.names
)


def _stops(value, where: str):
    if value is None:
        return None
    lo, hi = number_tuple(value, where, 2)
    if not -0.5 * math.pi < lo < hi < 0.5 * math.pi:
        raise ConfigError(f"{where} must be (low, high) with -π/2 < low < high < π/2, got {value}")
    return lo, hi


@dataclass(frozen=True)
class PlantExtensions:
    """Friction, rotor lag, motor voltage limits, joint stops and gyroscopic terms.

    viscous, coulomb: per axis (ε, ψ, θ) [N m s/rad], [N m]; coulomb_velocity ω_s [rad/s];
    rotor_lag τ_r [s] (0: none); thrust_constant K_f [N/V] with voltage_limits (V_lo, V_hi)
    [V] per motor (None: forces as commanded); roll_stops, pitch_stops (low, high) [rad]
    (None: none); restitution at the stops (0…1); gyroscopic: the terms of the module
    docstring.
    """

    viscous: tuple[float, float, float] = (0.0, 0.0, 0.0)
    coulomb: tuple[float, float, float] = (0.0, 0.0, 0.0)
    coulomb_velocity: float = 0.01
    rotor_lag: float = 0.0
    thrust_constant: float | None = None
    voltage_limits: tuple[float, float] = (-24.0, 24.0)
    roll_stops: tuple[float, float] | None = None
    pitch_stops: tuple[float, float] | None = None
    restitution: float = 0.0
    gyroscopic: bool = False

    def __post_init__(self):
        def put(name, value):
            object.__setattr__(self, name, value)

        put("viscous", number_tuple(self.viscous, "extensions.viscous", 3, nonneg=True))
        put("coulomb", number_tuple(self.coulomb, "extensions.coulomb", 3, nonneg=True))
        put("coulomb_velocity", number(self.coulomb_velocity, "extensions.coulomb_velocity",
                                       positive=True))  # fmt: skip
        put("rotor_lag", number(self.rotor_lag, "extensions.rotor_lag", nonneg=True))
        if self.thrust_constant is not None:
            put("thrust_constant", number(self.thrust_constant, "extensions.thrust_constant",
                                          positive=True))  # fmt: skip
        lo, hi = number_tuple(self.voltage_limits, "extensions.voltage_limits", 2)
        if not lo < hi:
            raise ConfigError(f"extensions.voltage_limits needs low < high, got {(lo, hi)}")
        put("voltage_limits", (lo, hi))
        put("roll_stops", _stops(self.roll_stops, "extensions.roll_stops"))
        put("pitch_stops", _stops(self.pitch_stops, "extensions.pitch_stops"))
        restitution = number(self.restitution, "extensions.restitution", nonneg=True)
        if restitution > 1.0:
            raise ConfigError(f"extensions.restitution must be in [0, 1], got {restitution}")
        put("restitution", restitution)
        if not isinstance(self.gyroscopic, bool):
            raise ConfigError(
                f"extensions.gyroscopic must be true or false, got {self.gyroscopic!r}"
            )

    @property
    def active(self) -> bool:
        """Whether any extension is on (else the engine integrates Eq. 1 as the paper)."""
        return (
            any(self.viscous) or any(self.coulomb) or self.rotor_lag > 0
            or self.thrust_constant is not None or self.roll_stops is not None
            or self.pitch_stops is not None or self.gyroscopic
        )  # fmt: skip

    def force_limits(self) -> tuple[float, float]:
        """Per-rotor force range [N] that the motor voltage limits allow."""
        if self.thrust_constant is None:
            return -math.inf, math.inf
        low, high = (self.thrust_constant * v for v in self.voltage_limits)
        return low, high

    def vector(self) -> np.ndarray:
        """Parameters for the compiled model (``VECTOR``)."""

        def stops(value):
            return (0.0, 0.0, 0.0) if value is None else (1.0, *value)

        return VECTOR.pack(
            on=float(self.active), viscous=self.viscous, coulomb=self.coulomb,
            coulomb_velocity=self.coulomb_velocity, rotor_lag=self.rotor_lag,
            force_low=self.force_limits()[0], force_high=self.force_limits()[1],
            roll_stops=stops(self.roll_stops), pitch_stops=stops(self.pitch_stops),
            restitution=self.restitution, gyroscopic=float(self.gyroscopic),
        )  # fmt: skip


@inline_njit
def rotor_forces(u1, u2):
    """The rotor forces (F_f, F_b) [N] that give the thrust u1 = F_f + F_b and the
    differential u2 = F_f − F_b [N]."""
    return 0.5 * (u1 + u2), 0.5 * (u1 - u2)


@njit(cache=True)
def actuate(u1, u2, ext):
    """Commanded rotor forces (F_f, F_b) [N] within the motor limits, and 1.0 if clipped."""
    f_front, f_back = rotor_forces(u1, u2)
    lo, hi = ext[_FLO], ext[_FHI]
    clipped = 1.0 if (f_front < lo or f_front > hi or f_back < lo or f_back > hi) else 0.0
    return min(max(f_front, lo), hi), min(max(f_back, lo), hi), clipped


@njit(cache=True)
def command_rotors(z, k, u1, u2, ext, aux):
    """Rotor commands (F_f, F_b) for sample k from (u1, u2) through the motor limits.

    Lagging rotors (z[6:8]) start at the first command; ``aux`` (3,) gets the forces applied
    at the sample's start [N] and 1.0 if the limits clipped the command.
    """
    cmd_front, cmd_back, aux[2] = actuate(u1, u2, ext)
    if k == 0:
        z[6], z[7] = cmd_front, cmd_back
    aux[0], aux[1] = (z[6], z[7]) if ext[_LAG] > 0.0 else (cmd_front, cmd_back)
    return cmd_front, cmd_back


@inline_njit
def friction(rate, viscous, coulomb, velocity):
    """f(ω) = b ω + c tanh(ω / ω_s) [N m] at the rate ω [rad/s]; tanh from ``vmath``
    (branch-free, so the lane kernel ``sim.lanes`` vectorises the same arithmetic)."""
    return viscous * rate + coulomb * vmath.tanh(rate / velocity)


def _make_rates(sincos, tag):
    """``rates`` with sin and cos from ``sincos``: one definition, two builds (guarded, and
    the unguarded core of the lane kernel, whose caller checks the range)."""

    @inline_njit(cache=False)
    @specialised(tag)
    def rates(z, cmd_front, cmd_back, t0, t1, t2, p, e):
        """dz/dt (an 8-tuple) of the extended state z = (ε, ψ, θ, ε̇, ψ̇, θ̇, F_f, F_b) (a
        tuple) with the rotor commands [N] and torques [N m] held, plant p (``params.VECTOR``)
        and extensions e (``VECTOR``), arrays or tuples. The options as selects, no branch:
        inlined into a loop over lanes, it vectorises."""
        lag = e[_LAG]
        lagging = lag > 0
        f_front = z[6] if lagging else cmd_front
        f_back = z[7] if lagging else cmd_back
        u1, u2 = f_front + f_back, f_front - f_back
        s_eps, c_eps = sincos(z[0])
        s_theta, c_theta = sincos(z[2])
        d_eps, d_psi, d_theta = z[3], z[4], z[5]
        ws = e[_WS]
        dd_eps = p[GRAVITY] * c_eps + p[ROLL_GAIN] * c_theta * u1
        dd_eps += (t0 - friction(d_eps, e[_VISC], e[_COUL], ws)) * p[INV_J_EPS]
        fr_psi = friction(d_psi, e[_VISC + 1], e[_COUL + 1], ws)
        dd_psi = p[YAW_GAIN] * c_eps * s_theta * u1 + (t1 - fr_psi) * p[INV_J_PSI]
        gyro = e[_GYRO] != 0.0
        gyro_eps = dd_eps - (p[INV_J_EPS] / p[INV_J_PSI]) * s_eps * c_eps * d_psi * d_psi
        gyro_psi = dd_psi / (c_eps * c_eps) + 2.0 * (s_eps / c_eps) * d_eps * d_psi
        dd_eps = gyro_eps if gyro else dd_eps
        dd_psi = gyro_psi if gyro else dd_psi
        fr_theta = friction(d_theta, e[_VISC + 2], e[_COUL + 2], ws)
        dd_theta = p[PITCH_GAIN] * u2 + (t2 - fr_theta) * p[INV_J_THETA]
        r_front = (cmd_front - z[6]) / lag if lagging else 0.0
        r_back = (cmd_back - z[7]) / lag if lagging else 0.0
        return d_eps, d_psi, d_theta, dd_eps, dd_psi, dd_theta, r_front, r_back

    return rates


rates_guarded = _make_rates(vmath.sincos, 0)
rates_core = _make_rates(vmath.sincos_core, 1)


@njit(cache=True, error_model="numpy")
def derivatives(z, cmd_front, cmd_back, tau, p, ext, out):
    """d/dt of the extended state z = [ε, ψ, θ, ε̇, ψ̇, θ̇, F_f, F_b] into ``out`` (8,)."""
    r = rates_guarded(_tuple8(z), cmd_front, cmd_back, tau[0], tau[1], tau[2], p, ext)
    out[0], out[1], out[2], out[3], out[4], out[5], out[6], out[7] = r


@inline_njit
def _tuple8(z):
    return z[0], z[1], z[2], z[3], z[4], z[5], z[6], z[7]


@inline_njit
def stop(angle, rate, on, lo, hi, restitution):
    """(angle [rad], rate [rad/s]) after one joint stop (lo, hi) [rad] (``on`` 0: none): an
    angle past the stop is put back on it and its outward rate reversed and scaled by the
    restitution. Branch-free (selects), so the lane kernel vectorises it; NaN passes."""
    below = (on != 0.0) & (angle < lo)
    above = (on != 0.0) & (angle > hi)
    outward = (below & (rate < 0.0)) | (above & (rate > 0.0))
    rate = -restitution * rate if outward else rate
    angle = lo if below else (hi if above else angle)
    return angle, rate


@njit(cache=True)
def apply_stops(z, ext):
    """Joint stops on ε and θ (see the module docstring); z is changed in place."""
    for angle, at in ((0, _ROLL_STOPS), (2, _PITCH_STOPS)):
        z[angle], z[angle + 3] = stop(z[angle], z[angle + 3], ext[at], ext[at + 1],
                                      ext[at + 2], ext[_RESTITUTION])  # fmt: skip


@inline_njit
def _stage(z, c, r):
    """z + c r of two 8-tuples (the RK4 stage state)."""
    return (z[0] + c * r[0], z[1] + c * r[1], z[2] + c * r[2], z[3] + c * r[3],
            z[4] + c * r[4], z[5] + c * r[5], z[6] + c * r[6], z[7] + c * r[7])  # fmt: skip


@inline_njit
def _update(z, w, r1, r2, r3, r4):
    """The RK4 update z + w (r1 + 2 r2 + 2 r3 + r4) of 8-tuples (constant indices only: a
    tuple index passed as an argument compiles to a call, and a loop over lanes stays
    scalar)."""
    return (
        z[0] + w * (r1[0] + 2.0 * r2[0] + 2.0 * r3[0] + r4[0]),
        z[1] + w * (r1[1] + 2.0 * r2[1] + 2.0 * r3[1] + r4[1]),
        z[2] + w * (r1[2] + 2.0 * r2[2] + 2.0 * r3[2] + r4[2]),
        z[3] + w * (r1[3] + 2.0 * r2[3] + 2.0 * r3[3] + r4[3]),
        z[4] + w * (r1[4] + 2.0 * r2[4] + 2.0 * r3[4] + r4[4]),
        z[5] + w * (r1[5] + 2.0 * r2[5] + 2.0 * r3[5] + r4[5]),
        z[6] + w * (r1[6] + 2.0 * r2[6] + 2.0 * r3[6] + r4[6]),
        z[7] + w * (r1[7] + 2.0 * r2[7] + 2.0 * r3[7] + r4[7]),
    )


@inline_njit
def _bad_angles(z):
    """How many of ε, θ of the stage state z are outside the core sin/cos range."""
    return (1 if abs(z[0]) > vmath.SINCOS_MAX else 0) + (1 if abs(z[2]) > vmath.SINCOS_MAX else 0)


def _make_rk4(rates, tag):
    """``rk4`` on the derivatives ``rates``: one definition, two builds."""

    @inline_njit(cache=False)
    @specialised(tag)
    def rk4_extended(z, cmd_front, cmd_back, t0, t1, t2, p, e, h):
        """One classic RK4 step of ``h`` [s] from the extended state tuple z (commands [N]
        and torques [N m] held; plant p, extensions e), then the joint stops; returns (the
        new state tuple, how many sin/cos arguments were outside the core's range)."""
        k = 0.5 * h
        r1 = rates(z, cmd_front, cmd_back, t0, t1, t2, p, e)
        z2 = _stage(z, k, r1)
        r2 = rates(z2, cmd_front, cmd_back, t0, t1, t2, p, e)
        z3 = _stage(z, k, r2)
        r3 = rates(z3, cmd_front, cmd_back, t0, t1, t2, p, e)
        z4 = _stage(z, h, r3)
        r4 = rates(z4, cmd_front, cmd_back, t0, t1, t2, p, e)
        eps, psi, theta, d_eps, d_psi, d_theta, f_front, f_back = _update(z, h / 6.0, r1, r2,
                                                                          r3, r4)  # fmt: skip
        rest, ro, pi = e[_RESTITUTION], _ROLL_STOPS, _PITCH_STOPS
        eps, d_eps = stop(eps, d_eps, e[ro], e[ro + 1], e[ro + 2], rest)
        theta, d_theta = stop(theta, d_theta, e[pi], e[pi + 1], e[pi + 2], rest)
        bad = _bad_angles(z) + _bad_angles(z2) + _bad_angles(z3) + _bad_angles(z4)
        return (eps, psi, theta, d_eps, d_psi, d_theta, f_front, f_back), bad

    return rk4_extended


rk4_extended_guarded = _make_rk4(rates_guarded, 0)
rk4_extended_core = _make_rk4(rates_core, 1)


@njit(cache=True, error_model="numpy")
def rk4_step_extended(z, cmd_front, cmd_back, tau, p, ext, h, work=None):
    """One classic RK4 step of ``h`` [s] on z (8,) in place (commands and τ held), then the
    joint stops (``rk4_extended_guarded``; ``work``: unused, for callers that pass scratch)."""
    out, _ = rk4_extended_guarded(_tuple8(z), cmd_front, cmd_back, tau[0], tau[1], tau[2], p,
                                  ext, h)  # fmt: skip
    z[0], z[1], z[2], z[3], z[4], z[5], z[6], z[7] = out
