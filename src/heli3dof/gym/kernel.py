"""The compiled step of N tracking environments: action → (u1, u2, θ*) → steppable plant →
reward and observation, with gymnasium's next-step autoreset, in one call.

Per environment i, ``what[i]`` says what the call does: RESET starts the plant again at
sample 0 (``stepper.begin``) and ignores the action, HOLD leaves the environment as it is,
STEP steps it: the action, clipped to its box, becomes physical by
``offset + scale · a`` and then the plant's input by the action mode:

- forces: (F_f, F_b) [N], u1 = F_f + F_b, u2 = F_f − F_b; no pitch command (the pitch error
  rule and e_θ are off);
- virtual: (v1, v2, u2) [N] through the autopilot of Eqs. 5–6 (``autopilot.realise``: the
  saturation, u1 and θ*, the pitch-command memory) and its limit on u2;
- residual: (Δu1, Δu2) [N] added to the built-in controller's (u1, u2), its θ* kept.

``stepper.advance`` holds (u1, u2) over the sample. The reward is −dt · cost with
cost = Σ w_a e_a² + Σ w_j c_j² (the integrands of Eq. 15): e = (ε − ε*, ψ − ψ*, θ − θ*) of
the true state at the sample reached, θ* the command held over the step; c = (v1, v2, u2),
the virtual inputs as applied (virtual mode) or those the applied thrust realises,
(v1, v2) = u1 (cos θ_p, cos ε sin θ_p) with θ_p = θ* (residual) or the measured θ (forces).
A loss of control adds −penalty · (time left in the episode) [s].
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..controllers.autopilot import limit_u2, realise
from ..controllers.dispatch import controller_step
from ..jit import njit
from ..sim.status import COMPLETED
from ..sim.stepper import advance, begin, hold, integrate, laned, lanes_for, measure

ACTION_MODES = ("forces", "virtual", "residual")
FORCES, VIRTUAL, RESIDUAL = range(3)
#: What a call does to each environment: step it, start a new episode, or leave it be.
STEP, RESET, HOLD = 0, 1, 2


class Agent(NamedTuple):
    """How actions act: the mode (index into ACTION_MODES), the box of the given action
    (low, high) and its map to SI units (offset, scale); the residual's controller (kind,
    parameters and initial state per row, state and signals per environment) and the
    autopilot (parameters per row, pitch-command memory per environment); the last action
    given, clipped (N, A)."""

    mode: int
    low: np.ndarray
    high: np.ndarray
    offset: np.ndarray
    scale: np.ndarray
    kind: int
    control_params: np.ndarray
    control_init: np.ndarray
    control_state: np.ndarray
    signals: np.ndarray
    autopilot: np.ndarray
    memory: np.ndarray
    last: np.ndarray


class Reward(NamedTuple):
    """Weights (6,) of e_ε², e_ψ², e_θ² [1/rad²] and v1², v2², u2² [1/N²], and the loss
    penalty per second of the episode left [1/s]."""

    weights: np.ndarray
    penalty: float


class Out(NamedTuple):
    """What a step returns per environment: observation (N, O), reward, terminated,
    truncated and the engine's status code."""

    obs: np.ndarray
    reward: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    status: np.ndarray


@njit(cache=True, inline="always")
def _clip(value, lo, hi):
    if value < lo:
        return lo
    if value > hi:
        return hi
    return value


@njit(cache=True, inline="always")
def _inputs(i, agent, y, ref_row):
    """(u1, u2, θ*, c1, c2, c3) from environment i's clipped action ``agent.last[i]``."""
    a = agent.last[i]
    x0 = agent.offset[0] + agent.scale[0] * a[0]
    x1 = agent.offset[1] + agent.scale[1] * a[1]
    if agent.mode == FORCES:
        u1, u2 = x0 + x1, x0 - x1
        return u1, u2, math.nan, u1 * math.cos(y[2]), u1 * math.cos(y[0]) * math.sin(y[2]), u2
    if agent.mode == VIRTUAL:
        x2 = agent.offset[2] + agent.scale[2] * a[2]
        params = agent.autopilot[i % agent.autopilot.shape[0]]
        v1, v2, u1, theta_star, _, _, _, sat = realise(params, agent.memory[i], x0, x1, y[0])
        u2, _ = limit_u2(params, x2, sat)
        return u1, u2, theta_star, v1, v2, u2
    sig = agent.signals[i]
    cp = agent.control_params[i % agent.control_params.shape[0]]
    u1, u2 = controller_step(agent.kind, cp, agent.control_state[i], y, ref_row, sig)
    u1, u2, theta_star = u1 + x0, u2 + x1, sig[2]
    c, s = math.cos(theta_star), math.sin(theta_star)
    return u1, u2, theta_star, u1 * c, u1 * math.cos(y[0]) * s, u2


@njit(cache=True, inline="always")
def _observe(i, e, k):
    """Environment i's observation at sample k (the tables indexed directly: no row views)."""
    obs, y, last, lo, hi = e.out.obs, e.plants.y, e.agent.last, e.obs_low, e.obs_high
    refs, q = e.tables.references, i % e.tables.references.shape[0]
    for j in range(6):
        obs[i, j] = _clip(y[i, j], lo[j], hi[j])
        obs[i, 6 + j] = _clip(refs[q, k, j], lo[6 + j], hi[6 + j])
    for j in range(last.shape[1]):
        a = last[i, j]
        obs[i, 12 + j] = a if math.isfinite(a) else 0.0


class Envs(NamedTuple):
    """Everything one compiled step reads and writes for a set of environments: the actions
    (N, A) and what to do with each (N,) int8, the agent, the plants' tables and state, the
    timing, the reward, the observation bounds and the outputs."""

    actions: np.ndarray
    what: np.ndarray
    agent: Agent
    tables: object
    plants: object
    timing: object
    reward: Reward
    obs_low: np.ndarray
    obs_high: np.ndarray
    out: Out


@njit(cache=True)
def _reset_one(i, e):
    """Environment i starts a new episode (a call, not inlined: it is rare, and inlined with
    the extended plant's step it made the laned loop ≈ 15 % slower)."""
    a, out = e.agent, e.out
    out.status[i] = begin(i, e.tables, e.plants, e.timing)
    a.control_state[i] = a.control_init[i % a.control_init.shape[0]]
    a.memory[i] = 0.0
    a.last[i] = 0.0
    out.reward[i] = 0.0
    out.terminated[i] = False
    out.truncated[i] = False
    _observe(i, e, 0)


@njit(cache=True, inline="always")
def _act(i, e):
    """Environment i's action clipped into ``agent.last[i]``; its (u1, u2, θ*, c1, c2, c3)."""
    a = e.agent
    refs = e.tables.references[i % e.tables.references.shape[0]]
    for j in range(a.last.shape[1]):
        a.last[i, j] = _clip(e.actions[i, j], a.low[j], a.high[j])
    return _inputs(i, a, e.plants.y[i], refs[e.plants.k[i]])


@njit(cache=True, inline="always")
def _settle(i, e, status, theta_star, c1, c2, c3):
    """Reward, flags and observation of environment i after its plant's step (``status``);
    the tables indexed directly, as in ``_observe``."""
    plants, out, dt, w = e.plants, e.out, e.timing.dt, e.reward.weights
    refs, q = e.tables.references, i % e.tables.references.shape[0]
    k, n, z = plants.k[i], refs.shape[1], plants.z
    e_eps, e_psi = z[i, 0] - refs[q, k, 0], z[i, 1] - refs[q, k, 1]
    e_theta = 0.0 if math.isnan(theta_star) else z[i, 2] - theta_star
    cost = w[0] * e_eps * e_eps + w[1] * e_psi * e_psi + w[2] * e_theta * e_theta
    effort = w[3] * c1 * c1 + w[4] * c2 * c2 + w[5] * c3 * c3
    if math.isfinite(effort):
        cost += effort
    value = -dt * cost
    lost = status != COMPLETED
    if lost:
        value -= e.reward.penalty * (n - 1 - k) * dt
    out.status[i] = status
    out.reward[i] = value
    out.terminated[i] = lost
    out.truncated[i] = not lost and k == n - 1
    _observe(i, e, k)


@njit(cache=True)
def _advance_alone(i, e, u1, u2, theta_star):
    """``stepper.advance`` of environment i (a call, not inlined, as ``_reset_one``)."""
    return advance(i, u1, u2, theta_star, e.tables, e.plants, e.timing)


@njit(cache=True, nogil=True)
def step(e):
    """Every environment of ``e`` (module docstring), without the GIL, in blocks of
    ``lanes.LANES``: each environment of a block gets its inputs; those on the ideal plant
    (``stepper.laned``) are held (``stepper.hold``), integrate together in SIMD lanes
    (``stepper.integrate``) and are measured (``stepper.measure``); the others (the extended
    plant: rotor lag, friction, stops, motor limits) step alone through ``stepper.advance``,
    as before lanes. Both give the same bits. Then each is rewarded and observed. ``core``
    runs one call per thread on chunks of environments whose arrays are views of their own
    (numba counts the references to an array's memory atomically; threads slicing one shared
    array per environment and sample fight over that counter, which made a prange version
    slower than one thread; numba's prange also takes no nested tuples of arrays)."""
    N = e.actions.shape[0]
    lanes = lanes_for(N)
    L = lanes.on.shape[0]
    held = np.zeros((L, 4))  # θ*, c1, c2, c3 of each lane, from its action to its reward
    codes, todo = np.zeros(L, np.int64), np.zeros(L, np.bool_)
    for first in range(0, N, L):
        m = min(L, N - first)
        lanes.on[:] = False
        for j in range(m):
            i = first + j
            todo[j] = e.what[i] == STEP
            if e.what[i] == RESET:
                _reset_one(i, e)
            if not todo[j]:
                continue
            u1, u2, theta_star, c1, c2, c3 = _act(i, e)
            if laned(i, e.tables, e.plants):
                codes[j] = hold(i, j, u1, u2, theta_star, e.tables, e.plants, e.timing, lanes)
            else:
                codes[j] = _advance_alone(i, e, u1, u2, theta_star)
            held[j, 0], held[j, 1], held[j, 2], held[j, 3] = theta_star, c1, c2, c3
        if lanes.on.any():
            integrate(lanes, e.timing)
        for j in range(m):
            if todo[j]:
                i = first + j
                if lanes.on[j]:
                    codes[j] = measure(i, j, e.tables, e.plants, e.timing, lanes)
                _settle(i, e, codes[j], held[j, 0], held[j, 1], held[j, 2], held[j, 3])
