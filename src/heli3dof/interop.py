"""python-control interop (the ``control`` extra): the plant of Eq. 1 as a
``control.NonlinearIOSystem`` and its linearisation as a ``control.StateSpace``.

    J_ε ε̈ = G cos ε + L_a cos θ · u1,   J_ψ ψ̈ = L_a cos ε sin θ · u1,   J_θ θ̈ = L_h · u2

State ``x = [eps, psi, theta, deps, dpsi, dtheta]`` [rad, rad/s]; the inputs are chosen by
``inputs``:

- ``"forces"``: the rotor forces ``[F_front, F_back]`` [N] (u1 = F_f + F_b, u2 = F_f − F_b);
- ``"u"``: ``[u1, u2]`` [N], the total thrust and the thrust difference;
- ``"virtual"``: ``[v1, v2, u2]`` [N] with v1 = cos θ u1, v2 = cos ε sin θ u1 (Eq. 2), in
  which Eq. 1 reads J_ε ε̈ = G cos ε + L_a v1, J_ψ ψ̈ = L_a v2, J_θ θ̈ = L_h u2 (the form
  the paper's controller is designed in; the autopilot, Eqs. 5–6, maps v back to u).

The outputs are the full state. ``linearize`` is the exact Jacobian of these equations (no
finite differences) at hover or at any point; its states and inputs are deviations from
the operating point (``sys.operating_point``).
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from .errors import ConfigError, Heli3dofError
from .model.params import HeliParams

STATES = ("eps", "psi", "theta", "deps", "dpsi", "dtheta")
INPUTS = {"forces": ("F_front", "F_back"), "u": ("u1", "u2"), "virtual": ("v1", "v2", "u2")}


def _control():
    try:
        import control
    except ImportError:
        raise Heli3dofError("python-control is needed: pip install 'heli3dof[control]'") from None
    return control


def _inputs(inputs: str) -> tuple[str, ...]:
    if not isinstance(inputs, str) or inputs not in INPUTS:
        raise ConfigError(f"inputs {inputs!r} is not valid; valid: {list(INPUTS)}")
    return INPUTS[inputs]


def to_u(u, inputs: str, x=None) -> tuple[float, float]:
    """(u1, u2) [N] from an input vector of kind ``inputs`` (``"virtual"`` needs the state
    ``x``: u1 = S √(v1² + v2²/cos² ε), Eq. 5, S = sgn v1)."""
    u = np.asarray(u, float).reshape(-1)
    if inputs == "forces":
        return float(u[0] + u[1]), float(u[0] - u[1])
    if inputs == "u":
        return float(u[0]), float(u[1])
    c = math.cos(x[0])
    return math.copysign(math.hypot(u[0], u[1] / c), u[0]), float(u[2])


def dynamics(x, u, plant: HeliParams, inputs: str = "forces") -> np.ndarray:
    """dx/dt of Eq. 1 [rad/s, rad/s²] for input ``u`` of kind ``inputs`` (module docstring)."""
    _inputs(inputs)
    x = np.asarray(x, float)
    u = np.asarray(u, float).reshape(-1)
    eps, theta = x[0], x[2]
    if inputs == "virtual":
        v1, v2, u2 = u
        acc = (
            (plant.G * math.cos(eps) + plant.L_a * v1) / plant.J_eps,
            plant.L_a * v2 / plant.J_psi,
            plant.L_h * u2 / plant.J_theta,
        )
    else:
        u1, u2 = to_u(u, inputs)
        acc = (
            (plant.G * math.cos(eps) + plant.L_a * math.cos(theta) * u1) / plant.J_eps,
            plant.L_a * math.cos(eps) * math.sin(theta) * u1 / plant.J_psi,
            plant.L_h * u2 / plant.J_theta,
        )
    return np.concatenate([x[3:6], acc])


def hover_point(plant: HeliParams, inputs: str = "forces", eps: float = 0.0):
    """(x0, u0): the arm at rest at roll ``eps`` [rad] with θ = 0, held by the thrust
    u1 = −G cos ε / L_a (each rotor half of it), in the input kind ``inputs``."""
    u1 = -plant.G * math.cos(eps) / plant.L_a
    x0 = np.array([eps, 0.0, 0.0, 0.0, 0.0, 0.0])
    u0 = {"forces": (0.5 * u1, 0.5 * u1), "u": (u1, 0.0), "virtual": (u1, 0.0, 0.0)}[inputs]
    return x0, np.array(u0, float)


def jacobians(x, u, plant: HeliParams, inputs: str = "forces") -> tuple[np.ndarray, np.ndarray]:
    """(A (6, 6), B (6, m)): the exact partial derivatives of ``dynamics`` at (x, u)."""
    names = _inputs(inputs)
    x = np.asarray(x, float)
    eps, theta = x[0], x[2]
    se, ce, st, ct = math.sin(eps), math.cos(eps), math.sin(theta), math.cos(theta)
    je, jp, jt, la, lh = plant.J_eps, plant.J_psi, plant.J_theta, plant.L_a, plant.L_h
    a = np.zeros((6, 6))
    a[0, 3] = a[1, 4] = a[2, 5] = 1.0
    b = np.zeros((6, len(names)))
    a[3, 0] = -plant.G * se / je
    if inputs == "virtual":
        b[3, 0], b[4, 1], b[5, 2] = la / je, la / jp, lh / jt
        return a, b
    u1, _ = to_u(u, inputs)
    a[3, 2] = -la * st * u1 / je
    a[4, 0] = -la * se * st * u1 / jp
    a[4, 2] = la * ce * ct * u1 / jp
    du1 = np.array([la * ct / je, la * ce * st / jp, 0.0])  # ∂(ε̈, ψ̈, θ̈)/∂u1
    du2 = np.array([0.0, 0.0, lh / jt])
    if inputs == "u":
        b[3:, 0], b[3:, 1] = du1, du2
    else:  # u1 = F_f + F_b, u2 = F_f − F_b
        b[3:, 0], b[3:, 1] = du1 + du2, du1 - du2
    return a, b


def _plant(plant) -> HeliParams:
    """``plant`` (None: Table 1) checked to be a ``HeliParams`` whose dynamics are finite."""
    if plant is None:
        return HeliParams()
    if not isinstance(plant, HeliParams):
        got = f"the class {plant.__qualname__}" if isinstance(plant, type) else repr(plant)
        raise ConfigError(f"plant must be a HeliParams (HeliParams(), quanser_params(), a "
                          f"scenario's .plant), got {got:.80}")  # fmt: skip
    from .sim.checks import plant_values

    plant_values(plant)
    return plant


def _operating_point(at, plant, inputs: str, names) -> tuple[np.ndarray, np.ndarray]:
    """(x0, u0) of ``at`` (``linearize``), checked finite; a warning if it is not an
    equilibrium (the linear model then drops the drift dx/dt there)."""
    valid = "'hover', a roll angle in (-pi/2, pi/2) rad, or a pair (x (6,), u)"
    if isinstance(at, str) and at == "hover":
        return hover_point(plant, inputs)
    if isinstance(at, numbers.Real) and not isinstance(at, bool):
        if not abs(float(at)) < math.pi / 2:
            raise ConfigError(f"at = {at!r}: the arm hovers only at a roll angle in "
                              f"(-pi/2, pi/2) rad")  # fmt: skip
        return hover_point(plant, inputs, float(at))
    if not isinstance(at, list | tuple) or len(at) != 2:
        raise ConfigError(f"at must be {valid}, got {at!r:.80}")
    try:
        x0, u0 = (np.asarray(v, float).reshape(-1) for v in at)
    except (TypeError, ValueError):
        raise ConfigError(f"at = (x, u) must hold numbers, got {at!r:.80}") from None
    if x0.size != 6 or u0.size != len(names):
        raise ConfigError(f"at = (x, u) needs x of 6 and u of {len(names)} values "
                          f"({', '.join(names)}), got {x0.size} and {u0.size}")  # fmt: skip
    if not (np.isfinite(x0).all() and np.isfinite(u0).all()):
        raise ConfigError(f"at = (x, u) must be finite, got x = {x0.tolist()}, u = {u0.tolist()}")
    if inputs == "virtual" or abs(math.cos(x0[0])) > 1e-12:
        drift = dynamics(x0, u0, plant, inputs)
        if np.max(np.abs(drift)) > 1e-9:
            from .errors import warn

            warn(
                f"linearize: the operating point is not an equilibrium (dx/dt = "
                f"{np.round(drift, 6).tolist()}); the linear model describes deviations "
                f"from it and drops that drift"
            )  # fmt: skip
    return x0, u0


def linearize(plant: HeliParams | None = None, at="hover", inputs: str = "forces", *,
              name: str = "heli3dof"):  # fmt: skip
    """Eq. 1 linearised as a ``control.StateSpace`` with named states (``STATES``), inputs
    (``INPUTS[inputs]``) and outputs (the states).

    ``at``: ``"hover"`` (ε = θ = 0 at rest, ``hover_point``), a roll angle [rad] to hover
    at, or a pair (x (6,), u) of any operating point. States and inputs are deviations from
    it; ``sys.operating_point`` = {"x": x0, "u": u0}."""
    control = _control()
    plant = _plant(plant)
    names = _inputs(inputs)
    x0, u0 = _operating_point(at, plant, inputs, names)
    a, b = jacobians(x0, u0, plant, inputs)
    sys = control.ss(a, b, np.eye(6), np.zeros((6, len(names))), states=list(STATES),
                     inputs=list(names), outputs=list(STATES), name=name)  # fmt: skip
    sys.operating_point = {"x": x0, "u": u0}
    return sys


def to_nlsys(plant: HeliParams | None = None, inputs: str = "forces", *, name: str = "heli3dof"):
    """Eq. 1 as a ``control.NonlinearIOSystem`` (``updfcn(t, x, u, params)`` = ``dynamics``)
    with named states, inputs (``INPUTS[inputs]``) and the state as output, for
    python-control's simulation, linearisation and design tools. ``params`` may hold a
    ``plant`` (a ``HeliParams``) to simulate another plant."""
    control = _control()
    plant = _plant(plant)
    names = _inputs(inputs)

    def updfcn(t, x, u, params):
        return dynamics(x, u, (params or {}).get("plant", plant), inputs)

    return control.nlsys(updfcn, None, states=list(STATES), inputs=list(names),
                         outputs=list(STATES), name=name, params={"plant": plant})  # fmt: skip
