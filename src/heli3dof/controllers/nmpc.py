"""nmpc: nonlinear model predictive control on Eq. 1 with the input limits (CasADi).

Model (the controller's design model ``model``, a name in ``PLANT_PRESETS``; never the simulated
plant), on x = [ε, ψ, θ, ε̇, ψ̇, θ̇], u = (u1, u2), with an estimated acceleration offset d:
    ε̈ = (G cos ε + L_a cos θ u1) / J_ε + d_ε,   ψ̈ = L_a cos ε sin θ u1 / J_ψ + d_ψ,
    θ̈ = L_h u2 / J_θ + d_θ.
Optimal control problem at each sample (horizon N intervals, the first one sample dt long, the
others ``interval`` [s]; inputs held on each interval; one RK4 step per interval):
    min_U  Σ_{i=1..N} w_i ‖Q^½ (x_i − x*_i)‖² + ‖R^½ (u_{i−1} − u_h)‖² + ‖S^½ (u_{i−1} − u_{i−2})‖²
    s.t.   x_{i+1} = RK4(x_i, u_i, h_i),  |u1|, |u2| ≤ limit,
           lo ≤ (u1 ± u2)/2 ≤ hi   (per-rotor force limits ``motor_limits``, the lab plant),
       plus an optional soft pitch bound ρ Σ max(|θ_i| − θ_max, 0)² (off: ρ = 0),
x*_i = [ε*, ψ*, 0, ε̇*, ψ̇*, 0] at the interval ends, u_h = (−G/L_a, 0) the hover input,
u_{−1} the input applied at the previous sample, w_i = 1 and w_N = ``terminal``.
Reference preview: the controller sees only the reference row (r, ṙ, r̈) of this sample;
``preview = "filter"`` extends it as the output of the critically damped prefilter
ω²/(s+ω)² (ω = ``preview_bandwidth``) whose input is the constant c = r + (r̈ + 2ω ṙ)/ω²
(exact for the paper's filtered steps), ``"hold"`` holds r.

Solver: real-time iteration (Diehl, Bock and Schlöder 2005): one Gauss-Newton SQP step per
sample from the previous plan (warm start), the Jacobian of the condensed (single-shooting)
residuals by CasADi's algorithmic differentiation, the dense QP in the 2N input moves solved
by DAQP (Arnström, Bemporad and Axehill 2022) through ``casadi.conic`` (box bounds and the
motor rows), all in one CasADi function per (configuration, dt). Offset-free:
d̂ += κ (ẏ − ẋ_pred) / dt on the three rates (the model's one-sample prediction against the
measurement), clipped to ±``d_max``.

No θ* here: the pitch is an internal state of the plan, so the recorded θ* equals θ (e_θ ≡ 0,
``pitch_command = False`` as for LQR); compare it on σ_e of roll and yaw. CasADi is the extra
``nmpc`` (imported when the controller first runs). Plain Python: the engine's Python loop.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from ..errors import ConfigError
from ..model.params import PLANT_PRESETS
from ..validate import choice, integer, number, number_tuple
from .base import COMMON_SIGNALS

SIGNALS = (*COMMON_SIGNALS, "d_eps", "d_psi", "d_theta", "qp_status", "plan_theta")
PREVIEWS = ("filter", "hold")
#: QP solvers through ``casadi.conic`` and their options (quiet, no exception on failure).
#: DAQP (dense active set) is the default: stateless between calls, so two runs from one
#: state repeat bit for bit. CasADi's qpOASES hot-starts from its previous call (hidden
#: state: results repeat to ~1e-12 only); qrqp is CasADi's own (slower).
QP_SOLVERS = {
    "qpoases": {"printLevel": "none", "error_on_fail": False},
    "qrqp": {"print_iter": False, "print_header": False, "error_on_fail": False},
    "daqp": {"error_on_fail": False},
}


def _casadi():
    try:
        import casadi
    except ImportError:
        raise ConfigError("controller 'nmpc' needs CasADi: pip install 'heli3dof[nmpc]'") from None
    return casadi


@dataclass(frozen=True)
class NMPCState:
    """Explicit state: the sample time dt [s], the plan U (2N,) [N], the offset estimate d̂
    (3,) [rad/s²], the model's prediction of the next measured state (6,) (NaN before the
    first sample) and the input applied last (2,) [N]."""

    dt: float
    plan: np.ndarray
    offset: np.ndarray
    predicted: np.ndarray
    applied: np.ndarray


@dataclass(frozen=True)
class NMPCController:
    """Nonlinear MPC by real-time iteration (module docstring).

    model: the design model (a name in PLANT_PRESETS); horizon: N intervals; interval: length
    of intervals 2..N [s]; q: weights on [e_ε, e_ψ, θ, ė_ε, ė_ψ, θ̇] [1/rad², s²/rad²]; r: on
    (u1 − u_h, u2) [1/N²]; s: on the input moves [1/N²]; terminal: weight factor of the last
    interval; limit: |u1|, |u2| bound [N] (the paper's ±20); motor_limits: (lo, hi) per-rotor
    force [N] or None (no rotor rows; the Quanser rig's is (−2.85, 2.85)); preview: "filter"
    or "hold" with preview_bandwidth ω [rad/s]; offset_gain κ (0: no offset estimate) and
    d_max [rad/s²] per axis; pitch_max θ_max [rad] and pitch_weight ρ [1/rad²]: the soft
    pitch bound; regularisation μ added to the Gauss-Newton Hessian; qp_solver: "daqp" (the
    default), "qpoases" or "qrqp" (see ``QP_SOLVERS``).
    """

    model: str = "paper"
    horizon: int = 20
    interval: float = 0.05
    q: tuple[float, ...] = (200.0, 60.0, 0.0, 2.0, 20.0, 0.02)
    r: tuple[float, float] = (0.01, 0.01)
    s: tuple[float, float] = (0.02, 0.02)
    terminal: float = 5.0
    limit: float = 20.0
    motor_limits: tuple[float, float] | None = None
    preview: str = "filter"
    preview_bandwidth: float = 2.0
    offset_gain: float = 0.05
    d_max: tuple[float, float, float] = (5.0, 5.0, 20.0)
    pitch_max: float = 0.6
    pitch_weight: float = 0.0
    regularisation: float = 1e-6
    qp_solver: str = "daqp"
    name: str = field(default="nmpc")

    signal_names = SIGNALS
    pitch_command = False  # no θ*: the recorded θ* is θ (e_θ ≡ 0)

    def __post_init__(self):
        label = f"{self.name} controller"
        put = object.__setattr__
        choice(self.model, f"{label} model", list(PLANT_PRESETS))
        put(self, "horizon", integer(self.horizon, f"{label} horizon", minimum=2))
        if self.horizon > 200:
            raise ConfigError(f"{label} horizon must be <= 200, got {self.horizon}")
        put(self, "interval", number(self.interval, f"{label} interval", positive=True))
        put(self, "q", number_tuple(self.q, f"{label} q", 6, nonneg=True))
        put(self, "r", number_tuple(self.r, f"{label} r", 2, nonneg=True))
        put(self, "s", number_tuple(self.s, f"{label} s", 2, nonneg=True))
        put(self, "terminal", number(self.terminal, f"{label} terminal", nonneg=True))
        put(self, "limit", number(self.limit, f"{label} limit", positive=True))
        if self.motor_limits is not None:
            lo, hi = number_tuple(self.motor_limits, f"{label} motor_limits", 2)
            if not lo < hi:
                raise ConfigError(f"{label} motor_limits need lo < hi, got {(lo, hi)}")
            put(self, "motor_limits", (lo, hi))
        choice(self.preview, f"{label} preview", PREVIEWS)
        choice(self.qp_solver, f"{label} qp_solver", QP_SOLVERS)
        bandwidth = number(self.preview_bandwidth, f"{label} preview_bandwidth", positive=True)
        put(self, "preview_bandwidth", bandwidth)
        put(self, "offset_gain", number(self.offset_gain, f"{label} offset_gain", nonneg=True))
        if self.offset_gain > 1.0:
            raise ConfigError(f"{label} offset_gain must be <= 1, got {self.offset_gain}")
        put(self, "d_max", number_tuple(self.d_max, f"{label} d_max", 3, nonneg=True))
        put(self, "pitch_max", number(self.pitch_max, f"{label} pitch_max", positive=True))
        put(self, "pitch_weight", number(self.pitch_weight, f"{label} pitch_weight", nonneg=True))
        put(self, "regularisation", number(self.regularisation, f"{label} regularisation",
                                           positive=True))  # fmt: skip

    def durations(self, dt: float) -> np.ndarray:
        """Interval lengths h_i [s]: dt, then ``interval`` (N − 1 times)."""
        return np.array([dt] + [self.interval] * (self.horizon - 1))

    def hover(self) -> float:
        """The design model's hover thrust −G/L_a [N]."""
        return PLANT_PRESETS[self.model].hover_thrust

    def init(self, dt: float) -> NMPCState:
        number(dt, "dt", positive=True)
        plan = np.tile((self.hover(), 0.0), self.horizon)
        with _quiet():  # qpOASES prints a banner when it is built and first run
            _solver(self, float(dt))(plan, np.zeros(11 + 4 * self.horizon))
        applied = np.array((self.hover(), 0.0))
        return NMPCState(float(dt), plan, np.zeros(3), np.full(6, np.nan), applied)

    def preview_rows(self, ref, dt: float) -> np.ndarray:
        """(N, 4) reference [ε*, ψ*, ε̇*, ψ̇*] at the interval ends (module docstring)."""
        tau = np.cumsum(self.durations(dt))[:, None]
        r, dr, ddr = np.asarray(ref[0:2], float), np.asarray(ref[2:4], float), ref[4:6]
        if self.preview == "hold":
            return np.hstack((np.broadcast_to(r, (tau.size, 2)), np.zeros((tau.size, 2))))
        w = self.preview_bandwidth
        x0 = -(np.asarray(ddr, float) + 2.0 * w * dr) / (w * w)  # r − c
        decay = np.exp(-w * tau)
        pos = (x0 + (dr + w * x0) * tau) * decay
        vel = (dr - w * (dr + w * x0) * tau) * decay
        return np.hstack((r - x0 + pos, vel))

    def step(self, t: float, y, ref, state: NMPCState):
        y = np.asarray(y, float)
        dt = state.dt
        solve = _solver(self, dt)
        offset = state.offset
        if np.all(np.isfinite(state.predicted)) and self.offset_gain > 0.0:
            innovation = (y[3:] - state.predicted[3:]) / dt
            offset = np.clip(offset + self.offset_gain * innovation, -np.array(self.d_max),
                             self.d_max)  # fmt: skip
        p = np.concatenate((y, offset, state.applied, self.preview_rows(ref, dt).ravel()))
        out = np.asarray(solve(state.plan, p)).ravel()
        n = 2 * self.horizon
        plan, predicted, status, plan_theta = out[:n], out[n : n + 6], out[n + 6], out[n + 7]
        if not np.all(np.isfinite(plan)):  # a failed QP: keep the previous plan
            plan, status = state.plan, -1.0
        u1, u2 = float(plan[0]), float(plan[1])
        lim = self.limit - 1e-9
        sat = float(abs(u1) >= lim or abs(u2) >= lim or self._motor_bound(u1, u2))
        e, th = y[0], y[2]
        signals = (math.cos(th) * u1, math.cos(e) * math.sin(th) * u1, th, sat, *offset,
                   status, plan_theta)  # fmt: skip
        return (u1, u2), NMPCState(dt, plan, offset, predicted, np.array((u1, u2))), signals

    def _motor_bound(self, u1: float, u2: float) -> bool:
        if self.motor_limits is None:
            return False
        lo, hi = self.motor_limits
        f, b = 0.5 * (u1 + u2), 0.5 * (u1 - u2)
        return min(f, b) <= lo + 1e-9 or max(f, b) >= hi - 1e-9


@contextlib.contextmanager
def _quiet():
    """sys.stdout and file descriptor 1 sent to the null device (a C library's banner, which
    CasADi may route through Python's stdout), then restored."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null, contextlib.redirect_stdout(null):
            os.dup2(null.fileno(), 1)
            yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)


@lru_cache(maxsize=16)
def problem(controller: NMPCController, dt: float):
    """The optimal control problem of ``controller`` at sample time ``dt``: (the CasADi
    function (U (2N), p) -> (residuals r, ∂r/∂U), the motor rows A (2N, 2N), their bounds
    (lo, hi) [N]), with p = [y (6), d̂ (3), u_prev (2), preview (4N)]; the cost is ½‖r‖²."""
    ca = _casadi()
    m = PLANT_PRESETS[controller.model]
    N, h = controller.horizon, controller.durations(dt)
    hover = m.hover_thrust

    x = ca.SX.sym("x", 6)
    u = ca.SX.sym("u", 2)
    d = ca.SX.sym("d", 3)
    acc = ca.vertcat(
        (m.G * ca.cos(x[0]) + m.L_a * ca.cos(x[2]) * u[0]) / m.J_eps + d[0],
        m.L_a * ca.cos(x[0]) * ca.sin(x[2]) * u[0] / m.J_psi + d[1],
        m.L_h * u[1] / m.J_theta + d[2],
    )
    f = ca.Function("f", [x, u, d], [ca.vertcat(x[3:], acc)])
    hs = ca.SX.sym("h")
    k1 = f(x, u, d)
    k2 = f(x + 0.5 * hs * k1, u, d)
    k3 = f(x + 0.5 * hs * k2, u, d)
    k4 = f(x + hs * k3, u, d)
    rk4 = ca.Function("rk4", [x, u, d, hs], [x + hs / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)])

    U = ca.SX.sym("U", 2 * N)
    P = ca.SX.sym("p", 11 + 4 * N)
    y0, d0, u_prev, refs = P[:6], P[6:9], P[9:11], ca.reshape(P[11:], 4, N)
    q, r, s = (np.sqrt(np.asarray(v)) for v in (controller.q, controller.r, controller.s))
    res, xi, last = [], y0, u_prev
    for i in range(N):
        ui = U[2 * i : 2 * i + 2]
        xi = rk4(xi, ui, d0, h[i])
        w = math.sqrt(controller.terminal) if i == N - 1 else 1.0
        target = ca.vertcat(refs[0, i], refs[1, i], 0.0, refs[2, i], refs[3, i], 0.0)
        excess = ca.fmax(ca.fabs(xi[2]) - controller.pitch_max, 0.0)
        res += [w * q * (xi - target), r * (ui - np.array((hover, 0.0))), s * (ui - last),
                math.sqrt(controller.pitch_weight) * excess]  # fmt: skip
        last = ui
    res = ca.vertcat(*res)
    residual = ca.Function("residual", [U, P], [res, ca.jacobian(res, U)])
    step = ca.Function("step", [P, U], [rk4(P[:6], U[:2], P[6:9], dt)])
    a = np.zeros((2 * N, 2 * N))
    for i in range(N):
        a[2 * i, 2 * i : 2 * i + 2] = (0.5, 0.5)
        a[2 * i + 1, 2 * i : 2 * i + 2] = (0.5, -0.5)
    big = 1e9
    return residual, step, a, controller.motor_limits or (-big, big)


@lru_cache(maxsize=16)
def _solver(controller: NMPCController, dt: float):
    """The CasADi function (U (2N), p) -> [U⁺ (2N), x̂(t + dt) (6), QP status, θ̂(t + dt)]
    of one real-time iteration of ``problem``: the Gauss-Newton QP in ΔU solved once."""
    ca = _casadi()
    residual, step, a, (lo, hi) = problem(controller, dt)
    n = a.shape[0]
    qp = ca.conic(
        "qp", controller.qp_solver, {"h": ca.Sparsity.dense(n, n), "a": ca.DM(a).sparsity()},
        QP_SOLVERS[controller.qp_solver],
    )  # fmt: skip
    Um, Pm = ca.MX.sym("U", n), ca.MX.sym("p", 11 + controller.horizon * 4)
    rv, J = residual(Um, Pm)
    H = ca.mtimes(J.T, J) + controller.regularisation * ca.MX.eye(n)
    g = ca.mtimes(J.T, rv)
    lim, A = controller.limit, ca.DM(a)
    sol = qp(
        h=H, g=g, a=A, lbx=-lim - Um, ubx=lim - Um,
        lba=lo - ca.mtimes(A, Um), uba=hi - ca.mtimes(A, Um),
    )  # fmt: skip
    Unew = Um + sol["x"]
    x_next = step(Pm, Unew)
    status = ca.MX(0.0)  # conic's status is no expression: a non-finite U⁺ marks a failure
    return ca.Function("rti", [Um, Pm], [ca.vertcat(Unew, x_next, status, x_next[2])])
