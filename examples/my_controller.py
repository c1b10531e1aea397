"""Your own controller: a PD law in plain Python through the paper's decoupling autopilot.

Run it from the repository root (the current folder is searched for ``module:Class``):

    heli3dof run nominal --controller examples.my_controller:PD
    heli3dof run nominal --controller examples.my_controller:PD --set controller.kp[1]=30
    heli3dof compare nominal --controllers adaptive,pid,examples.my_controller:PD

or name it in a scenario file (``[controller] class = "examples.my_controller:PD"``, the other
keys are its keyword arguments), or from Python:

    import heli3dof
    from examples.my_controller import PD
    result = heli3dof.run("nominal", controller=PD(kp=(60.0, 25.0, 100.0)))

A controller is any object with ``name``, ``signal_names``, ``init(dt)`` and
``step(t, y, ref, state)`` (the ``heli3dof.Controller`` protocol). Making it a frozen
dataclass is what lets heli3dof show its configuration in summaries, write it back with
``--dump-toml`` and sweep its fields (``controller.kp[0]``). ``heli3dof.check_controller(PD(),
step=True)`` says what an object lacks.

A plain-Python ``step`` runs in the engine's Python loop (about 30 times slower than the
compiled built-in controllers). ``compiled(dt)`` below gives the same law as a ``numba.njit``
step on arrays (``heli3dof.CompiledStep``): the engine then runs PD in its compiled loops, in
``simulate_batch`` and in sweeps at the built-ins' speed, after checking it against ``step``
on a short closed loop (docs: Python API, "At compiled speed"). ``python=True``
(``heli3dof.run(..., python=True)``) runs ``step`` instead.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from heli3dof import CompiledStep
from heli3dof.controllers.autopilot import thrust_and_pitch

#: pd_step's parameter vector: kp (3) [N/rad], kd (3) [N s/rad], hover [N], limit [N].
KP, KD, HOVER, LIMIT = 0, 3, 6, 7


@numba.njit(cache=True)
def pd_step(params, state, y, r, signals):
    """PD.step on arrays, compiled: returns (u1, u2) [N] and writes the four signals (v1, v2
    [N], θ* [rad], saturated). A PD has no state (``state`` is empty)."""
    kp, kd, limit = params[KP : KP + 3], params[KD : KD + 3], params[LIMIT]
    v1 = params[HOVER] * math.cos(y[0]) - kp[0] * (y[0] - r[0]) - kd[0] * (y[3] - r[2])
    v2 = -kp[1] * (y[1] - r[1]) - kd[1] * (y[4] - r[3])
    v1c, v2c = min(max(v1, -limit), limit), min(max(v2, -limit), limit)
    u1, theta_star = thrust_and_pitch(v1c, v2c, y[0])
    u2 = -kp[2] * (y[2] - theta_star) - kd[2] * y[5]
    u2c = min(max(u2, -limit), limit)
    signals[0], signals[1], signals[2] = v1c, v2c, theta_star
    signals[3] = 1.0 if (v1c != v1 or v2c != v2 or u2c != u2) else 0.0
    return u1, u2c


@dataclass(frozen=True)
class PD:
    """PD per axis through the autopilot, with a hover-thrust feedforward (an example)."""

    #: Proportional gains (roll ε, yaw ψ, pitch θ) [N/rad].
    kp: tuple[float, float, float] = (60.0, 20.0, 100.0)
    #: Derivative gains on the rate errors [N s/rad].
    kd: tuple[float, float, float] = (15.0, 9.0, 7.0)
    #: Thrust that holds the arm level [N]: what *you* believe −G/L_a is (Table 1 gives
    #: 4.41 N); without an integrator, an error in it leaves a roll offset of Δ/kp[0] rad.
    hover: float = 4.4
    #: Saturation of v1, v2 and u2 [N] (the paper's ±20).
    limit: float = 20.0
    #: The name results, tables and file names carry.
    name: str = "pd"

    # Not a field (no annotation): what step() records. It must start with v1, v2, θ* and a
    # 0/1 saturation flag; the metrics of Eq. 15 and the loss-of-control rule read them.
    signal_names = ("v1", "v2", "theta_star", "saturated")

    def init(self, dt: float):
        """The controller's state: a PD has none (return anything; it is passed back)."""
        return None

    def step(self, t: float, y: np.ndarray, ref: np.ndarray, state):
        """One sample. ``y`` = measured [ε, ψ, θ, ε̇, ψ̇, θ̇] [rad, rad/s]; ``ref`` = [ε*, ψ*,
        ε̇*, ψ̇*, ε̈*, ψ̈*]. Returns ((u1, u2) [N], state, signals)."""
        eps, psi, theta, deps, dpsi, dtheta = y
        # Virtual inputs of Eq. 2: v1 acts on roll, v2 on yaw (through the pitch θ).
        v1 = self.hover * math.cos(eps) - self.kp[0] * (eps - ref[0]) - self.kd[0] * (deps - ref[2])
        v2 = -self.kp[1] * (psi - ref[1]) - self.kd[1] * (dpsi - ref[3])
        v1c, v2c = np.clip((v1, v2), -self.limit, self.limit)
        # The autopilot (Eqs. 5-6): thrust u1 and the pitch θ* that realise (v1, v2).
        u1, theta_star = thrust_and_pitch(v1c, v2c, eps)
        # The pitch loop tracks θ* (its derivatives taken as zero here).
        u2 = -self.kp[2] * (theta - theta_star) - self.kd[2] * dtheta
        u2c = min(max(u2, -self.limit), self.limit)
        saturated = float(v1c != v1 or v2c != v2 or u2c != u2)
        return (u1, u2c), state, (v1c, v2c, theta_star, saturated)

    def compiled(self, dt: float) -> CompiledStep:
        """The same law compiled: ``pd_step`` with this configuration's gains as its params."""
        params = np.array([*self.kp, *self.kd, self.hover, self.limit])
        return CompiledStep(pd_step, params)
