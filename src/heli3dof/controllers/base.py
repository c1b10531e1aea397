"""The controller protocol and the shared machinery of the built-in (compiled) controllers.

Any object following ``Controller`` can drive the engine (in its plain-Python loop):

- ``name`` (str) labels its results; ``signal_names`` (a tuple of str) names what it records,
  and must start with ``COMMON_SIGNALS`` = v1, v2, θ* [N, N, rad] and a 0/1 saturation flag
  (the metrics of Eq. 15 and the loss-of-control rule read them);
- ``init(dt) -> state`` gives its initial state for the sample time ``dt`` [s];
- ``step(t, y, ref, state) -> (u, state, signals)`` at each sample: ``t`` [s], ``y`` the
  measured state (6,) [ε, ψ, θ, ε̇, ψ̇, θ̇], ``ref`` the reference row [ε*, ψ*, ε̇*, ψ̇*, ε̈*,
  ψ̈*]; it returns ``u`` = (u1, u2) [N], its next state and ``signals`` (one number per
  signal name).

``check_controller`` says what an object lacks. A controller that is a dataclass shows its
configuration in plots and summaries. Built-in controllers also expose
``kernel(dt) -> (kind, params, state0)`` so the engine can run them in its compiled loop;
their Python ``step`` calls the very same compiled function.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar, Protocol, runtime_checkable

import numpy as np

from ..errors import ConfigError
from ..validate import choice, number, number_tuple
from .autopilot import SATURATIONS, THETA_DERIVATIVES, command_filter_matrices

COMMON_SIGNALS = ("v1", "v2", "theta_star", "saturated")


@runtime_checkable
class Controller(Protocol):
    """What the engine needs of a controller (see the module docstring).

    Attributes:
        name: labels the controller's results (tables, file names, figures).
        signal_names: what ``step`` records, in order; it starts with ``COMMON_SIGNALS``
            (v1, v2, θ* [N, N, rad] and a 0/1 saturation flag), which the metrics of Eq. 15
            and the loss-of-control rule read.

    A frozen dataclass is the recommended form: its fields are the configuration shown in
    summaries, dumped by ``--dump-toml`` and swept by dotted paths (``controller.kp[0]``).
    """

    # read-only members: a frozen dataclass's fields and class attributes both qualify
    @property
    def name(self) -> str: ...

    @property
    def signal_names(self) -> tuple[str, ...]: ...

    def init(self, dt: float) -> Any:
        """The controller's initial state for the sample time ``dt`` [s]."""
        ...

    def step(self, t: float, y: np.ndarray, ref: np.ndarray, state: Any) -> tuple[Any, Any, Any]:
        """One sample: time ``t`` [s], measured state ``y`` (6,) = (ε, ψ, θ, ε̇, ψ̇, θ̇)
        in rad and rad/s, reference row ``ref`` (6,) = (ε*, ψ*, ε̇*, ψ̇*, ε̈*, ψ̈*); returns
        ``(u, state, signals)``: ``u`` = (u1, u2) [N], the next state and one number per
        signal name."""
        ...


def check_controller(obj, *, step: bool = False, dt: float = 0.01) -> None:
    """ConfigError listing everything ``obj`` lacks to follow ``Controller``.

    With ``step``, also call ``init(dt)`` and one ``step`` at hover (t = 0, y = 0, ref = 0)
    and check what it returns (two inputs, one number per signal name, finite), as
    Gymnasium's environment checker does; and warn (``Heli3dofWarning``) when ``obj`` is
    not a dataclass (its configuration then cannot be shown, dumped or swept).
    """
    if isinstance(obj, type):
        raise ConfigError(f"controller {obj.__qualname__!r} is a class; give an instance "
                          f"({obj.__qualname__}(...)) or its name")  # fmt: skip
    problems = []
    name = getattr(obj, "name", None)
    if not isinstance(name, str) or not name:
        problems.append("a `name` (a non-empty str)")
    signals = getattr(obj, "signal_names", None)
    if not isinstance(signals, tuple | list) or not all(isinstance(s, str) for s in signals):
        problems.append("`signal_names` (a tuple of str)")
    elif tuple(signals[:4]) != COMMON_SIGNALS:
        problems.append(f"`signal_names` starting with {COMMON_SIGNALS} (the metrics read them), "
                        f"got {tuple(signals[:4])}")  # fmt: skip
    for method, form in (("init", "init(dt) -> state"),
                         ("step", "step(t, y, ref, state) -> (u, state, signals)")):  # fmt: skip
        if not callable(getattr(obj, method, None)):
            problems.append(f"a method {form}")
    if problems:
        raise ConfigError(f"controller {obj!r} lacks " + "; ".join(problems))
    if not step:
        return
    import dataclasses

    from ..errors import warn

    if not dataclasses.is_dataclass(obj):
        warn(
            f"controller {obj.name!r} is not a dataclass: its configuration cannot be shown in "
            "summaries, dumped to a scenario file or swept",
        )
    state = call_user(obj, f"init(dt={dt:g})", obj.init, dt)
    output = call_user(obj, "step at hover", obj.step, 0.0, np.zeros(6), np.zeros(6), state)
    u1, u2, _, values = check_step(obj, output, 0)
    if not (math.isfinite(u1) and math.isfinite(u2) and np.all(np.isfinite(values))):
        raise ConfigError(f"controller {obj.name!r} step() at hover returned non-finite values")
    problem = _theta_star_problem(obj, dt)
    if problem:
        warn(f"controller {obj.name!r} {problem}")


#: The probes of ``check_controller``'s θ* check: a pitched arm at rest, and a yaw error.
PROBE_PITCH = 0.3  # [rad]


def _theta_star_problem(obj, dt: float) -> str | None:
    """Why the θ* that ``obj`` records looks inconsistent with the pitch (None if it does
    not): σ_e and the loss rule read e_θ = θ − θ*, so a controller that commands no pitch must
    record θ* = θ and say ``pitch_command = False``."""
    k = tuple(obj.signal_names).index("theta_star")

    def theta_star(y, ref):
        try:
            output = obj.step(0.0, np.asarray(y, float), np.asarray(ref, float), obj.init(dt))
            return float(check_step(obj, output, 0)[3][k])
        except Exception:  # the hover step passed; a probe is only advice
            return math.nan

    pitched = theta_star([0, 0, PROBE_PITCH, 0, 0, 0], np.zeros(6))
    yawing = theta_star(np.zeros(6), [0, PROBE_PITCH, 0, 0, 0, 0])
    if not getattr(obj, "pitch_command", True):
        if math.isfinite(pitched) and abs(pitched - PROBE_PITCH) > 1e-9:
            return (f"sets pitch_command = False but records θ* = {pitched:.3g} rad at θ = "
                    f"{PROBE_PITCH} rad: a controller without a pitch command records θ* = θ "
                    "(y[2]), so that e_θ = θ − θ* is 0")  # fmt: skip
        return None
    if pitched == 0.0 and yawing == 0.0:
        return (
            "records θ* = 0 both at a pitched arm (θ = 0.3 rad) and with a yaw error of 0.3 "
            "rad: σ_e and the loss rule read e_θ = θ − θ*, so its whole pitch would count as "
            "tracking error. If it commands no pitch, record θ* = θ (y[2]) and set the "
            "class attribute pitch_command = False (docs: Python API, the contract)"
        )
    return None


def call_user(controller, what: str, func, *args):
    """``func(*args)`` of a controller: an exception it raises (``sys.exit`` included, not
    Ctrl-C) becomes one ConfigError naming the controller, the call ``what`` and the error."""
    try:
        return func(*args)
    except (ConfigError, KeyboardInterrupt):
        raise
    except (Exception, SystemExit) as exc:
        label = getattr(controller, "name", None) or type(controller).__qualname__
        raise ConfigError(
            f"controller {label!r} raised {type(exc).__name__} in {what}: {exc}"
        ) from None


class Guarded:
    """A controller whose ``init`` and ``step`` report an exception as ``call_user`` does
    (the engine's Python loop runs every plain-Python controller through one)."""

    def __init__(self, controller):
        self.controller = controller
        self.name, self.signal_names = controller.name, controller.signal_names

    def init(self, dt):
        return call_user(self.controller, f"init(dt={dt:g})", self.controller.init, dt)

    def step(self, t, y, ref, state):
        return call_user(self.controller, f"step at t = {t:.4g} s", self.controller.step, t, y,
                         ref, state)  # fmt: skip


def has_kernel(controller) -> bool:
    """Whether ``controller`` runs in the compiled loop: its class defines a method
    ``kernel(dt)`` (a dataclass field named ``kernel`` is configuration, not that method)."""
    return callable(getattr(type(controller), "kernel", None))


def check_step(controller, output, k: int) -> tuple[float, float, Any, np.ndarray]:
    """(u1, u2, state, signals) from what ``controller.step`` returned at sample ``k``, or a
    ConfigError saying what the protocol expects."""
    where = f"controller {controller.name!r} step() at sample {k}"
    if not isinstance(output, tuple | list) or len(output) != 3:
        raise ConfigError(f"{where} must return (u, state, signals), got {output!r:.80}")
    u, state, signals = output
    try:
        u = np.asarray(u, float).reshape(-1)
        signals = np.asarray(signals, float).reshape(-1)
    except (TypeError, ValueError):
        raise ConfigError(f"{where}: u and signals must be numbers, got {u!r:.60}") from None
    if u.size != 2:
        raise ConfigError(f"{where} returned u with {u.size} values; u is (u1, u2) [N]")
    expected = len(controller.signal_names)
    if signals.size != expected:
        raise ConfigError(
            f"{where} returned {signals.size} signals for {expected} signal_names "
            f"{tuple(controller.signal_names)}"
        )
    if np.isfinite(u).all() and not np.isfinite(signals[:4]).all():
        bad = [n for n, v in zip(COMMON_SIGNALS, signals[:4], strict=False) if not np.isfinite(v)]
        raise ConfigError(
            f"{where} recorded non-finite {', '.join(bad)} ({signals[:4].tolist()}) with a "
            f"finite u: v1, v2, theta_star and saturated must be finite (the metrics read them)"
        )
    return float(u[0]), float(u[1]), state, signals


@dataclass(frozen=True)
class KernelState:
    """Explicit state of a built-in controller: its parameter vector and its memory."""

    params: np.ndarray
    memory: np.ndarray


class KernelController:
    """Mixin giving a built-in controller the plain-Python protocol on top of ``kernel``."""

    kind: int
    signal_names: tuple[str, ...]

    def kernel(self, dt: float) -> tuple[int, np.ndarray, np.ndarray]:  # pragma: no cover
        raise NotImplementedError

    def init(self, dt: float) -> KernelState:
        _, params, memory = self.kernel(dt)
        return KernelState(params, memory)

    def step(self, t: float, y, ref, state: KernelState):
        from .dispatch import controller_step

        memory = state.memory.copy()
        signals = np.zeros(len(self.signal_names))
        u = controller_step(
            self.kind, state.params, memory, np.asarray(y, float), np.asarray(ref, float), signals
        )
        return np.array(u), KernelState(state.params, memory), signals


class AutopilotOptions(Protocol):
    """The fields ``check_autopilot_options`` checks."""

    @property
    def gain_shapes(self) -> tuple: ...
    @property
    def name(self) -> str: ...
    @property
    def limit(self) -> float: ...
    @property
    def saturation(self) -> str: ...
    @property
    def theta_derivative(self) -> str: ...
    @property
    def filter_bandwidth(self) -> float: ...


def check_autopilot_options(controller: AutopilotOptions) -> None:
    """``AutopilotController``'s checks of its gains (``gain_shapes``) and options, made
    tuples and floats in place; backstepping and RBF, which have those fields without
    subclassing it, call it too."""
    label = f"{controller.name} controller"
    for key, n, sign in controller.gain_shapes:
        checks = {sign: True} if sign else {}
        value = number_tuple(getattr(controller, key), f"{label} {key}", n, **checks)
        object.__setattr__(controller, key, value)
    for key in ("limit", "filter_bandwidth", "pitch_limit", "pitch_rate_limit"):
        scalar = number(getattr(controller, key), f"{label} {key}", positive=True, allow_inf=True)
        object.__setattr__(controller, key, scalar)
    if math.isinf(controller.limit) or math.isinf(controller.filter_bandwidth):
        raise ConfigError(f"{label} limit and filter_bandwidth must be finite")
    choice(controller.saturation, "saturation", SATURATIONS)
    choice(controller.theta_derivative, "theta_derivative", THETA_DERIVATIVES)


@dataclass(frozen=True)
class AutopilotController(KernelController):
    """Options shared by the controllers that act through the autopilot (Eqs. 5–6).

    limit: saturation level [N]; saturation: where it acts (``SATURATIONS``);
    theta_derivative: θ* derivative method (``THETA_DERIVATIVES``); filter_bandwidth:
    command filter ω [rad/s]; pitch_limit: bound on |θ*| [rad] and pitch_rate_limit: bound
    on the filtered command's rate [rad/s] (robust options; inf, i.e. off, in the paper).
    Subclasses list their gains in ``gain_shapes``.
    """

    limit: float = 20.0
    saturation: str = "virtual"
    theta_derivative: str = "difference"
    filter_bandwidth: float = 50.0
    pitch_limit: float = math.inf
    pitch_rate_limit: float = math.inf

    #: (gain name, number of values, "positive" | "nonneg" | None) for ``__post_init__``.
    gain_shapes: ClassVar[tuple] = ()

    if TYPE_CHECKING:  # each subclass names itself (a field; smc: a property)

        @property
        def name(self) -> str: ...

    def __post_init__(self):
        check_autopilot_options(self)

    def autopilot_fields(self, dt: float) -> dict:
        """The fields of the AUTOPILOT block that starts the parameter vector."""
        return dict(
            limit=self.limit, saturation=SATURATIONS.index(self.saturation),
            theta_derivative=THETA_DERIVATIVES.index(self.theta_derivative), dt=dt,
            filter=command_filter_matrices(self.filter_bandwidth, dt),
            filter_bandwidth=self.filter_bandwidth, pitch_limit=self.pitch_limit,
            pitch_rate_limit=self.pitch_rate_limit,
        )  # fmt: skip
