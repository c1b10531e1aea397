"""Search spaces: which numbers of a controller's configuration a study tunes, and where.

A space is a tuple of ``Param``: one number of the configuration dataclass, addressed by a
path relative to the controller (``"kp[0]"``, ``"pitch_horizon"``), with bounds and a scale
(log-uniform or uniform). It comes from one of, in this order:

1. ``--space SPACE.toml`` (or ``space=`` in Python), a ``[space]`` table of paths to one
   distribution each, in the sweep file's syntax::

       [space]
       "kp[0]" = { log-uniform = [100.0, 5000.0] }
       "kd" = { log-uniform = [1.0, 100.0] }     # a tuple field: each element, these bounds
       "ki[2]" = { uniform = [0.0, 10.0] }
       "delay_prior" = { integers = [0, 3] }

2. the controller class's hook ``tunable``: a tuple of field names, or a mapping of paths to
   ``(low, high)`` / ``(low, high, "log" | "uniform" | "integers")``; a classmethod or
   staticmethod returning either also works. This is how a user controller (``module:Class``)
   or a new built-in one names its gains;
3. the built-in table ``GAINS`` (the gains of each built-in controller: not its hardware
   limits, priors or design model);
4. every number and tuple of numbers of the dataclass (a user controller without a hook).

For fields named without bounds (2–4), each element with a finite, non-zero default d gets
a log-uniform range [d/RANGE, d·RANGE] (RANGE = 10: a decade each side; a negative default
a uniform range over the same magnitudes); elements at 0 or ±inf stay at their default.
Every bound is then tried on the controller (``dataclasses.replace``, so its own validation
runs): a bound it rejects is an error when the space is built, not a lost trial.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass
from pathlib import Path

from ..errors import ConfigError
from ..scenario.paths import apply, change_tree, describe

#: Half-width of the default range, as a factor around the default value.
RANGE = 10.0
SCALES = ("log-uniform", "uniform", "integers")


def _gains() -> dict:
    from ..controllers.adaptive import AdaptiveController
    from ..controllers.adaptive_lab import AdaptiveLabController
    from ..controllers.lqr import LQRController
    from ..controllers.pid import PIDController
    from ..controllers.smc import SMCController

    return {
        PIDController: ("kp", "ki", "kd"),
        LQRController: ("q", "r"),
        AdaptiveController: ("eta", "K", "gamma"),
        SMCController: ("lam", "K", "gamma", "k_max", "phi"),
        # the hand search's set (tools/search_adaptive_lab.py, now heli3dof tune)
        AdaptiveLabController: (
            "eta",
            "K",
            "theta_star_rate",
            "filter_bandwidth",
            "pitch_horizon",
            "feedforward_rate_limit",
        ),
    }


@dataclass(frozen=True)
class Param:
    """One tuned number: ``path`` relative to the controller (also its name in the study),
    ``steps`` (field names and indices), bounds ``low`` < ``high``, ``scale`` (one of
    ``SCALES``) and the controller's ``default`` value there."""

    path: str
    steps: tuple
    low: float
    high: float
    scale: str
    default: float

    def distribution(self):
        """The Optuna distribution of this parameter."""
        import optuna

        if self.scale == "integers":
            return optuna.distributions.IntDistribution(int(self.low), int(self.high))
        return optuna.distributions.FloatDistribution(
            self.low, self.high, log=self.scale == "log-uniform"
        )

    def clipped_default(self) -> float:
        """The default moved into [low, high] (where a search starts from)."""
        value = min(max(self.default, self.low), self.high)
        return int(round(value)) if self.scale == "integers" else value


@dataclass(frozen=True)
class Space:
    """The tuned numbers of one controller configuration (``base``)."""

    params: tuple[Param, ...]

    def __post_init__(self):
        if not self.params:
            raise ConfigError("the search space is empty: no number to tune")

    @property
    def names(self) -> list[str]:
        return [p.path for p in self.params]

    def distributions(self) -> dict:
        return {p.path: p.distribution() for p in self.params}

    def defaults(self) -> dict[str, float]:
        """The base configuration's values, moved into the bounds."""
        return {p.path: p.clipped_default() for p in self.params}

    def build(self, base, values: dict):
        """``base`` with ``values`` ({path: number}) set; ConfigError if the class rejects them."""
        by_path = {p.path: p for p in self.params}
        items = [(by_path[k].steps, v) for k, v in values.items()]
        return apply(base, change_tree(items))

    def describe(self) -> list[dict]:
        """One row per parameter (for tune.md and the study's attributes)."""
        return [
            {"path": p.path, "low": p.low, "high": p.high, "scale": p.scale, "default": p.default}
            for p in self.params
        ]


# ---------------------------------------------------------------- building


def _walk(controller, steps: tuple, path: str, who: str):
    """The value at ``steps`` inside ``controller``; ConfigError naming what is there."""
    obj = controller
    for i, step in enumerate(steps):
        here = describe(steps[:i]) or "the controller"
        if isinstance(step, int):
            if not isinstance(obj, tuple) or step >= len(obj):
                size = f"{len(obj)} items" if isinstance(obj, tuple) else "not a list"
                raise ConfigError(f"{who}: parameter {path!r} is not tunable: {here} is {size}")
            obj = obj[step]
            continue
        if not dataclasses.is_dataclass(obj) or step not in _fields(obj):
            valid = _fields(obj) if dataclasses.is_dataclass(obj) else []
            raise ConfigError(
                f"{who}: parameter {path!r} is not tunable: no field {step!r} in {here}; "
                f"fields: {valid}"
            )
        obj = getattr(obj, step)
    return obj


def _is_number(value) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _fields(obj) -> list[str]:
    return [f.name for f in dataclasses.fields(obj) if f.init and f.name != "name"]


def _parse_path(path: str, who: str) -> tuple:
    from ..scenario.paths import parse_path

    if not isinstance(path, str) or not path:
        raise ConfigError(f"{who}: a parameter is a non-empty path such as 'kp[0]', got {path!r}")
    try:
        return parse_path(f"controller.{path}")[1:]
    except ConfigError:
        raise ConfigError(
            f"{who}: cannot parse parameter {path!r}; write a field name and "
            f"[index], e.g. 'kp[0]' or 'pitch_horizon'"
        ) from None


def _elements(controller, steps: tuple, path: str, who: str) -> list[tuple[str, tuple, float]]:
    """(path, steps, value) of the number at ``steps``, or of each element of a tuple of
    numbers there; ConfigError for anything else."""
    obj = _walk(controller, steps, path, who)
    if isinstance(obj, tuple) and obj and all(map(_is_number, obj)):
        return [(f"{path}[{i}]", (*steps, i), v) for i, v in enumerate(obj)]
    if not _is_number(obj):
        kind = (
            "a list of non-numbers"
            if isinstance(obj, tuple)
            else (f"{type(obj).__name__} {obj!r}, not a number")
        )
        raise ConfigError(f"{who}: parameter {path!r} is not tunable: it is {kind}")
    return [(path, steps, obj)]


def _default_bounds(value: float) -> tuple[float, float, str] | None:
    """The range around a default, or None when the number stays fixed (0, ±inf)."""
    value = float(value)
    if value == 0.0 or not math.isfinite(value):
        return None
    if value > 0:
        return value / RANGE, value * RANGE, "log-uniform"
    return value * RANGE, value / RANGE, "uniform"


def _bounds(table, where: str) -> tuple[float, float, str]:
    """(low, high, scale) of a ``{ log-uniform = [lo, hi] }`` table or a (lo, hi[, scale])."""
    if isinstance(table, dict):
        if len(table) != 1 or next(iter(table)) not in SCALES:
            raise ConfigError(f"{where} must be a table with one of {list(SCALES)}, got {table!r}")
        scale, value = next(iter(table.items()))
    elif isinstance(table, list | tuple) and len(table) in (2, 3):
        scale = table[2] if len(table) == 3 else "uniform"
        scale = {"log": "log-uniform"}.get(scale, scale)
        value = table[:2]
    else:
        raise ConfigError(
            f"{where} must be {{ log-uniform = [low, high] }} (or uniform, integers), "
            f"or (low, high[, scale]), got {table!r}"
        )
    if scale not in SCALES:
        raise ConfigError(f"{where}: scale {scale!r} is not valid; valid: {list(SCALES)}")
    if not isinstance(value, list | tuple) or len(value) != 2:
        raise ConfigError(f"{where}.{scale} must be [low, high], got {value!r}")
    lo, hi = value
    for v in (lo, hi):
        if isinstance(v, bool) or not isinstance(v, numbers.Real) or not math.isfinite(v):
            raise ConfigError(f"{where}.{scale} needs finite numbers, got {list(value)!r}")
    if not lo < hi:
        raise ConfigError(
            f"{where}.{scale}: inverted or empty bounds {list(value)!r} (need low < high)"
        )
    if scale == "log-uniform" and not lo > 0:
        raise ConfigError(f"{where}.log-uniform needs 0 < low < high, got {list(value)!r}")
    if scale == "integers" and not (float(lo).is_integer() and float(hi).is_integer()):
        raise ConfigError(f"{where}.integers needs integer bounds, got {list(value)!r}")
    return float(lo), float(hi), scale


def _probe(controller, param: Param, who: str) -> None:
    for bound in (param.low, param.high):
        value = int(bound) if param.scale == "integers" else bound
        try:
            apply(controller, change_tree([(param.steps, value)]))
        except ConfigError as exc:
            raise ConfigError(
                f"{who}: bound {param.path} = {bound!r} is rejected by the controller: {exc}"
            ) from None


def _hook(controller):
    hook = getattr(type(controller), "tunable", None)
    return hook() if callable(hook) else hook


def controller_label(controller) -> str:
    return f"controller {getattr(controller, 'name', type(controller).__name__)!r}"


def space_for(controller, table=None) -> Space:
    """The search space of ``controller`` (a configuration dataclass): from ``table``
    ({path: bounds}, e.g. a space file's [space]) if given, else its class's ``tunable``
    hook, the built-in ``GAINS`` or every number (see the module docstring)."""
    who = controller_label(controller)
    if not dataclasses.is_dataclass(controller):
        raise ConfigError(
            f"{who} is not a dataclass: its numbers cannot be tuned (make it a "
            f"frozen dataclass, see docs/tune.md)"
        )
    source = table if table is not None else _hook(controller)
    if source is None:
        source = _gains().get(type(controller))
    fallback = source is None  # every number of the dataclass; other fields are skipped
    if fallback:
        source = tuple(_fields(controller))
    if isinstance(source, str) or not isinstance(source, dict | list | tuple):
        raise ConfigError(
            f"{who}: a space is a table of paths to bounds or a list of field names, got {source!r}"
        )
    entries = source.items() if isinstance(source, dict) else ((n, None) for n in source)
    params: list[Param] = []
    for path, bounds in entries:
        steps = _parse_path(path, who)
        where = f"space {path!r}"
        try:
            elements = _elements(controller, steps, path, who)
        except ConfigError:
            if fallback:
                continue
            raise
        for name, sub, value in elements:
            if bounds is None:
                found = _default_bounds(value)
                if found is None:
                    continue
                lo, hi, scale = found
                if isinstance(value, numbers.Integral):
                    lo, hi, scale = math.floor(lo), math.ceil(hi), "integers"
            else:
                lo, hi, scale = _bounds(bounds, where)
            params.append(Param(name, sub, lo, hi, scale, float(value)))
    seen = set()
    for p in params:
        if p.steps in seen:
            raise ConfigError(f"{who}: parameter {p.path!r} is named twice in the space")
        seen.add(p.steps)
    if not params:
        raise ConfigError(
            f"{who}: the search space is empty (every named number is 0 or "
            f"infinite, or none was named); give bounds with --space"
        )
    for p in params:
        _probe(controller, p, who)
    return Space(tuple(params))


def read_space(path) -> dict:
    """The [space] table of a space file (TOML)."""
    from ..scenario import read_toml

    data = read_toml(path, "space file")
    unknown = sorted(set(data) - {"space"})
    if unknown:
        raise ConfigError(
            f"unknown key(s) {unknown} in space file {Path(path).name}; valid: ['space']"
        )
    table = data.get("space")
    if not isinstance(table, dict):
        raise ConfigError(
            f"space file {Path(path).name} needs a [space] table of parameters, got {table!r}"
        )
    if not table:
        raise ConfigError(f"space file {Path(path).name}: the [space] table is empty")
    return table
