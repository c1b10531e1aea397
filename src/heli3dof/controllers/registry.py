"""The controller registry: names → (class, defaults that make the named variant), and user
controllers addressed as ``module:Class``.

A name containing ``:`` is a user controller: ``module`` is imported (from the current folder,
``PYTHONPATH`` or the extra folders given, e.g. a scenario file's own folder) and ``Class``
is called with the keyword arguments; the object must follow ``base.Controller``
(``check_controller`` says what it lacks). It runs in the engine's Python loop and is reported
by its own ``name``. Importing a module runs its code: a scenario or sweep file that names
one is a program, to be trusted as such.
"""

from __future__ import annotations

import contextlib
import dataclasses
import importlib
import inspect
import re
import sys
from pathlib import Path
from typing import Any

from ..errors import ConfigError
from .adaptive import AdaptiveController
from .adaptive_lab import AdaptiveLabController
from .backstepping import BacksteppingController
from .base import check_controller
from .lqr import LQRController
from .nmpc import NMPCController
from .pid import PIDController
from .rbf_adaptive import RBFAdaptiveController
from .smc import SMCController

#: The robust variant of the paper's controller: the paper's structure with robust options
#: switched on. Projection box: the ratios J/L (Eq. 10) of any plant whose masses,
#: lengths and inertias lie within ±50 % of Table 1 (e.g. J_ψ/L_a ≥ 0.5·1.0348/(1.5·0.66)
#: = 0.52 and J_θ/L_h ≥ 0.5·0.0451/(1.5·0.17) = 0.088), and −20 ≤ G/L_a ≤ 0 (the arm hovers
#: within the ±20 N limit) — generic bounds, not the true plant. Jerk limit 5 rad/s³ on the
#: ψ̈_r of the yaw feedforward. Gains from a search against the targets with u2 chattering
#: penalised, then rounded; K_θ dt = 0.15 < 2 · 0.088, so the sampled pitch loop is stable
#: for the lightest plausible plant. T4 holds with each gain moved ±2 %; the disturbances
#: run (T1/T2) and T5 do not (see tests/test_adaptive_robust.py).
ROBUST = {
    "name": "adaptive-robust",
    "pitch_limit": 0.62,
    "min_v1": 0.01,
    "pause_when_saturated": True,
    "p_min": (0.52, -20.0, 0.52, 0.088),
    "p_max": (4.7, 0.0, 4.7, 0.8),
    "feedforward_rate_limit": 5.0,
    "eta": (10.0, 5.0, 20.0),
    "K": (55.0, 5.5, 15.0),
    "gamma": (17.0, 30.0, 1.1, 0.09),
}

#: Registry: name -> (class, defaults that make the named variant).
CONTROLLERS: dict[str, tuple[type[Any], dict[str, Any]]] = {
    "adaptive": (AdaptiveController, {}),
    "adaptive-robust": (AdaptiveController, ROBUST),
    "pid": (PIDController, {}),
    "smc": (SMCController, {"switching": "sign"}),
    "smc-boundary": (SMCController, {"switching": "boundary"}),
    "lqr": (LQRController, {}),
    "lqr-kalman": (LQRController, {"rates": "kalman"}),
    "adaptive-lab": (AdaptiveLabController, {}),
    "adaptive-lab-quanser": (
        AdaptiveLabController,
        {"model": "quanser", "name": "adaptive-lab-quanser"},
    ),
    "backstepping": (BacksteppingController, {}),
    "nmpc": (NMPCController, {}),
    "rbf-adaptive": (RBFAdaptiveController, {}),
}

#: One line per registry name, for ``heli3dof list`` and the docs.
DESCRIPTIONS = {
    "adaptive": "the paper's adaptive inverse-dynamics controller as printed (Eqs. 7-12)",
    "adaptive-robust": "the paper's structure with thrust floor, pitch limit, pause, "
    "projection, yaw jerk limit, retuned gains (ours)",
    "pid": "PID per axis through the same autopilot (ours; the paper gives no equations)",
    "smc": "adaptive sliding-mode control through the autopilot, sign switching (ours; the "
    "paper gives no equations for Li et al. 2015b)",
    "smc-boundary": "the same SMC with a boundary layer (saturation instead of sign)",
    "lqr": "LQR with integral action about hover on a design model (Quanser lab manual)",
    "lqr-kalman": "the LQR with its own Kalman estimator of angles and rates",
    "adaptive-lab": "the paper's structure made for the lab plant: state estimate, lag-aware "
    "pitch loop, thrust allocation within the motor limits (ours)",
    "adaptive-lab-quanser": "adaptive-lab with the Quanser parameters as its prior",
    "backstepping": "adaptive integral backstepping through the autopilot (after Gao and Fang "
    "2012; plain Python)",
    "nmpc": "nonlinear MPC on Eq. 1 with the input limits, real-time iteration with CasADi "
    "(extra nmpc; plain Python)",
    "rbf-adaptive": "backstepping with RBF networks for the unmodelled dynamics (after Zou and "
    "Zheng 2015; plain Python)",
}

#: Options renamed so that each has one name everywhere: old name → new name. An old name
#: is refused, naming the new one, where the controller has the new one (``renamed``).
RENAMED = {
    "min_thrust": "min_v1_fraction",  # adaptive-lab's thrust floor, a fraction of hover [-]
    "v1_min": "min_v1",  # the thrust floor [N]
    "ff_rate": "feedforward_rate_limit",  # the yaw feedforward's jerk limit [rad/s³]
    "p_lo": "p_min",  # the projection box of P̂
    "p_hi": "p_max",
}


def renamed(controller, key: str) -> str | None:
    """The new name of option ``key`` if it is an old one (``RENAMED``) and ``controller``
    (a dataclass or its class) has the new one, else None."""
    new = RENAMED.get(key)
    if new is None or not dataclasses.is_dataclass(controller):
        return None
    return new if any(f.name == new for f in dataclasses.fields(controller)) else None


def refuse_renamed(controller, keys, where: str) -> None:
    """ConfigError for the first of ``keys`` that is an old option name of ``controller``."""
    for key in keys:
        new = renamed(controller, key)
        if new is not None:
            raise ConfigError(f"{where}: option {key!r} was renamed to {new!r}")


_USER = re.compile(r"[A-Za-z_][\w.]*:[A-Za-z_][\w.]*")


def is_user_controller(name) -> bool:
    """Whether ``name`` addresses a user controller (``module:Class``)."""
    return isinstance(name, str) and ":" in name


def valid_names() -> str:
    return f"{sorted(CONTROLLERS)} or 'module:Class'"


@contextlib.contextmanager
def _search_path(folders):
    """``sys.path`` with the current folder and ``folders`` appended while importing."""
    extra = [str(Path(f).resolve()) for f in (".", *folders)]
    added = [p for p in dict.fromkeys(extra) if p not in sys.path]
    sys.path.extend(added)
    try:
        yield
    finally:
        for p in added:
            with contextlib.suppress(ValueError):
                sys.path.remove(p)


def controller_class(spec: str, search=()) -> type:
    """The class named by ``spec`` = ``module:Class`` (``Class`` may be dotted), importing
    ``module`` from the current folder, ``sys.path`` and the folders ``search``."""
    if not isinstance(spec, str) or not _USER.fullmatch(spec):
        raise ConfigError(f"controller {spec!r}: a user controller is 'module:Class', "
                          f"e.g. 'examples.my_controller:PD'")  # fmt: skip
    module_name, qualname = spec.split(":")
    with _search_path(search):
        try:
            obj = importlib.import_module(module_name)
        except ImportError as exc:
            where = ", ".join(["the current folder", "PYTHONPATH", *map(str, search)])
            raise ConfigError(
                f"controller {spec!r}: cannot import {module_name!r} ({exc}); searched {where}"
            ) from None
        except KeyboardInterrupt:
            raise
        except (Exception, SystemExit) as exc:  # a SyntaxError, a module that raises or exits
            raise ConfigError(
                f"controller {spec!r}: importing {module_name!r} raised {_describe(exc)}"
            ) from None
    for part in qualname.split("."):
        if not hasattr(obj, part):
            raise ConfigError(f"controller {spec!r}: module {module_name!r} has no {qualname!r}")
        obj = getattr(obj, part)
    if not isinstance(obj, type):
        raise ConfigError(
            f"controller {spec!r}: {qualname!r} is a {type(obj).__name__}, not a class; name "
            f"a class whose instances follow the controller protocol"
        )
    return obj


def _describe(exc: BaseException) -> str:
    """``Type: message`` of an exception (a SyntaxError with its file and line; sys.exit)."""
    if isinstance(exc, SyntaxError):
        return f"SyntaxError: {exc.msg} ({exc.filename}, line {exc.lineno})"
    if isinstance(exc, SystemExit):
        return f"SystemExit (it called sys.exit({exc.code!r}))"
    return f"{type(exc).__name__}: {exc}"


def class_spec(controller) -> str:
    """``module:Class`` of a controller's type (what a scenario file's ``class`` holds)."""
    cls = type(controller)
    return f"{cls.__module__}:{cls.__qualname__}"


def _tuples(value):
    """Lists (a TOML array) as tuples, nested: frozen dataclasses then compare and hash."""
    return tuple(map(_tuples, value)) if isinstance(value, list | tuple) else value


def _user_controller(spec: str, base, search, gains: dict):
    cls = controller_class(spec, search)
    gains = {k: _tuples(v) for k, v in gains.items()}
    if isinstance(base, cls) and not gains:
        return base
    try:  # an unknown gain, checked before the class's own code runs
        inspect.signature(cls).bind_partial(**gains)
    except TypeError as exc:
        raise ConfigError(f"controller {spec!r}: {exc} (gains given: {sorted(gains)})") from None
    except ValueError:  # no signature to check: the call says
        pass
    start = None
    if isinstance(base, cls) and dataclasses.is_dataclass(base) and not isinstance(base, type):
        start = base
    try:
        controller = cls(**gains) if start is None else dataclasses.replace(start, **gains)
    except KeyboardInterrupt:
        raise
    except ConfigError as exc:
        raise ConfigError(f"controller {spec!r}: {exc}") from None
    except (Exception, SystemExit) as exc:
        kind, _, text = _describe(exc).partition(": ")
        raise ConfigError(f"controller {spec!r} raised {kind} in {cls.__qualname__}(...)"
                          + (f": {text}" if text else "")) from None  # fmt: skip
    check_controller(controller)
    return controller


def make_controller(name: str, /, base=None, *, search=(), **gains):
    """The controller ``name`` with ``gains`` set, starting from ``base`` when it is of that
    type (else from the named defaults); unknown names and gains are ``ConfigError``.

    ``name`` is a registry name or ``module:Class`` (a user controller: the class called
    with ``gains``, lists made tuples; ``search``: extra folders to import it from)."""
    if is_user_controller(name):
        return _user_controller(name, base, search, gains)
    if not isinstance(name, str) or name not in CONTROLLERS:
        raise ConfigError(f"unknown controller name {name!r}; valid: {valid_names()}")
    cls, defaults = CONTROLLERS[name]
    valid = sorted(f.name for f in dataclasses.fields(cls) if f.init and f.name != "name")
    unknown = sorted(set(gains) - set(valid))
    refuse_renamed(cls, unknown, f"controller {name!r}")
    if unknown:
        raise ConfigError(f"unknown gain(s) {unknown} for controller {name!r}; valid: {valid}")
    start = base if isinstance(base, cls) and base.name == name else cls(**defaults)
    return dataclasses.replace(start, **gains)


def check_names(names, search=()) -> tuple[str, ...]:
    """``names`` (registry names or ``module:Class``) checked: each resolves to a controller."""
    names = tuple(names)
    if not names:
        raise ConfigError(f"unknown controller(s) [] (none given); valid: {valid_names()}")
    unknown = [n for n in names if not is_user_controller(n) and n not in CONTROLLERS]
    if unknown:
        raise ConfigError(f"unknown controller(s) {unknown}; valid: {valid_names()}")
    for n in names:
        if is_user_controller(n):
            make_controller(n, search=search)
    return names


def describe(name: str) -> str:
    """One line about the controller ``name`` (a user class: its docstring's first line)."""
    if name in DESCRIPTIONS:
        return DESCRIPTIONS[name]
    doc = (controller_class(name).__doc__ or "").strip()
    return doc.splitlines()[0] if doc else "user controller"
