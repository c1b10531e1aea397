"""Sweep files (TOML): a base scenario, swept variables, controllers, runs and a master seed.

A sweep file looks like::

    name = "mass-mc"
    base = "nominal"                  # a preset, or a [scenario] table (scenario-file schema)
    controllers = ["adaptive", "adaptive-robust"]   # registry names (default: the base's)
    runs = 1000                       # Monte Carlo draws (per grid point if there is a grid)
    seed = 2024                       # master seed
    chunk_size = 1000                 # runs per chunk: one Parquet part, one task (optional)

    [vary]                            # Monte Carlo: one distribution per variable
    "plant.mass_factor" = { log-uniform = [0.5, 2.0] }
    "plant.L_a" = { percent = 10 }    # uniform within ±10 % of the base value
    "x0.eps" = { uniform = [-0.25, 0.25] }
    "disturbances.jumps[0].value" = { normal = [1.0, 0.2] }   # mean, standard deviation
    "sensors.delay" = { integers = [0, 2] }   # 0, 1 or 2, equally likely

    [grid]                            # maps: the Cartesian product of the value lists
    "controller.K[0]" = { values = [10.0, 25.0, 40.0] }
    "plant.mass_factor" = { linspace = [0.5, 2.0, 7] }        # start, stop, count

A variable is a path into the scenario: ``plant.<HeliParams field>`` or ``plant.mass_factor``
(masses and inertias scaled together, applied after the plant's other fields),
``x0.<axis>`` or ``x0[i]``, ``controller.<field>[i]`` (applied to every listed controller),
``reference.<eps|psi>[i].<field>[j]``, ``disturbances.<jumps|torques|offsets>[i].<field>``,
``extensions.<field>[i]`` and ``sensors.<field>[i]``. A controller may be a user class
(``"module:Class"``, imported from the current folder, ``PYTHONPATH`` or the sweep file's
folder); it has no compiled kernel, so its rows run one by one in the engine's Python loop
(and on Dask only if the module is importable on the workers). Only numbers are
swept; each value goes through ``dataclasses.replace``, so the classes' own validation
applies: bounds that the classes reject are errors when the spec is loaded, and draws they
reject (a normal's tail) are rows with success = false and "invalid sample: ...". A
``percent`` controller variable scales each controller's own base value, so its column holds
per-controller values. Each run's ``seed`` replaces the base scenario's (see sweep_sample).
Timing and limits are shared by a batch and cannot be swept.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import re
from dataclasses import dataclass

import numpy as np

from ..controllers import make_controller
from ..controllers.registry import check_names
from ..errors import ConfigError
from ..scenario import Scenario, from_file, preset
from ..scenario import from_dict as scenario_from_dict
from ..scenario.paths import apply, change_tree, parse_path, value_at
from ..validate import integer, number

#: Scenario fields a sweep runs as the scenario would (forwarded to ``simulate_batch``, or
#: not changing a run); a base scenario that sets any other field is refused.
FORWARDED = {
    "name", "description", "figure", "seed", "plant", "controller", "reference", "duration",
    "fs", "substeps", "x0", "disturbances", "limits", "extensions", "sensors",
}  # fmt: skip
DISTRIBUTIONS = ("uniform", "normal", "log-uniform", "percent", "integers")
GRIDS = ("values", "linspace")
TOP_KEYS = (
    "name", "description", "base", "scenario", "controllers", "runs", "seed", "chunk_size",
    "vary", "grid", "map",
)  # fmt: skip
DEFAULT_CHUNK = 1000
#: Most values one [grid] variable may take, and most runs a sweep may have.
MAX_GRID_VALUES = 100_000
MAX_RUNS = 10**10


@dataclass(frozen=True)
class Variable:
    """One swept number: ``path`` as written, ``steps`` (field names and tuple indices),
    ``kind`` (a distribution or ``values``) and its parameters (``values``: the grid)."""

    path: str
    steps: tuple
    kind: str
    params: tuple[float, ...]

    def transform(self, u: np.ndarray, base: float) -> np.ndarray:
        """Values from uniforms ``u`` in (0, 1); ``base`` is the base scenario's value."""
        a = self.params[0]
        if self.kind == "uniform":
            return a + (self.params[1] - a) * u
        if self.kind == "normal":
            from scipy.special import ndtri

            return a + self.params[1] * ndtri(u)
        if self.kind == "log-uniform":
            lo, hi = math.log(a), math.log(self.params[1])
            return np.exp(lo + (hi - lo) * u)
        if self.kind == "percent":
            return base * (1.0 + a / 100.0 * (2.0 * u - 1.0))
        if self.kind == "integers":  # each of a, a + 1, …, b with probability 1/(b − a + 1)
            return np.minimum(a + np.floor((self.params[1] - a + 1.0) * u), self.params[1])
        raise ConfigError(f"{self.path}: a grid variable has no distribution")  # pragma: no cover

    def probe_values(self, base: float) -> list[float]:
        """Values checked against the classes' validation when the spec is loaded: the
        bounds (the mean of a normal, whose tails may still give invalid runs)."""
        if self.kind == "normal":
            return [self.params[0]]
        if self.kind == "percent":
            return [base * (1.0 - self.params[0] / 100.0), base * (1.0 + self.params[0] / 100.0)]
        return list(self.params)


@dataclass(frozen=True)
class SweepSpec:
    """A parsed sweep file. ``runs`` draws per grid point (all runs when there is no grid);
    run i is grid point i % points and draw i // points."""

    name: str
    base: Scenario
    controllers: tuple[str, ...]
    vary: tuple[Variable, ...]
    grid: tuple[Variable, ...]
    runs: int
    seed: int
    chunk_size: int = DEFAULT_CHUNK
    map_axes: tuple[str, ...] = ()
    description: str = ""
    #: Folders a ``module:Class`` controller is imported from (the sweep file's).
    search: tuple[str, ...] = ()

    def __post_init__(self):
        if self.total_runs > MAX_RUNS:
            raise ConfigError(
                f"the sweep has {self.points} grid point(s) × {self.runs} draw(s) = "
                f"{self.total_runs:.3g} runs per controller, over {MAX_RUNS:.0e}"
            )

    @property
    def points(self) -> int:
        """Number of grid points (1 without a grid)."""
        return math.prod(len(v.params) for v in self.grid)

    @property
    def total_runs(self) -> int:
        return self.points * self.runs

    @property
    def variables(self) -> tuple[Variable, ...]:
        return self.grid + self.vary

    def with_runs(self, runs: int) -> SweepSpec:
        return dataclasses.replace(self, runs=integer(runs, "runs", minimum=1))

    def digest(self) -> str:
        """SHA-256 of everything that decides the rows (not chunking or name)."""
        key = (self.base, self.controllers, self.vary, self.grid, self.runs, self.seed)
        # an object without its own repr (a plain-Python controller) shows its memory
        # address, which changes in every process: leave it out, or a resume never matches
        text = re.sub(r" at 0x[0-9A-Fa-f]+>", ">", repr(key))
        return hashlib.sha256(text.encode()).hexdigest()

    def controller(self, name: str):
        """The registry controller ``name``, starting from the base's when it is the same."""
        return make_controller(name, base=self.base.controller, search=self.search)


# ---------------------------------------------------------------- parsing


def _keys(table, where: str, valid) -> None:
    if not isinstance(table, dict):
        raise ConfigError(f"{where} must be a table, got {table!r}")
    unknown = sorted(set(table) - set(valid))
    if unknown:
        raise ConfigError(f"unknown key(s) {unknown} in {where}; valid: {sorted(valid)}")


def _pair(value, where: str) -> tuple[float, float]:
    if not isinstance(value, list) or len(value) != 2:
        raise ConfigError(f"{where} must be a list of two numbers, got {value!r}")
    return number(value[0], f"{where}[0]"), number(value[1], f"{where}[1]")


def parse_variable(path: str, table, section: str) -> Variable:
    """The variable at dotted ``path`` from its ``table`` (one distribution of [vary] or one
    grid of [grid], by ``section``); ConfigError naming what is valid."""
    where = f"[{section}] {path!r}"
    kinds = DISTRIBUTIONS if section == "vary" else GRIDS
    if not isinstance(table, dict) or len(table) != 1 or next(iter(table)) not in kinds:
        other = GRIDS if section == "vary" else DISTRIBUTIONS
        hint = ""
        if isinstance(table, dict) and set(table) & set(other):
            hint = f" ({'grids go in [grid]' if section == 'vary' else 'distributions in [vary]'})"
        raise ConfigError(
            f"{where} must be a table with one of {list(kinds)}, got {table!r}{hint}; "
            f"e.g. {{ {kinds[0]} = [..] }}"
        )
    kind, value = next(iter(table.items()))
    at = f"{where}.{kind}"
    params: tuple[float, ...]
    if kind in ("uniform", "log-uniform"):
        lo, hi = _pair(value, at)
        if not lo < hi:
            raise ConfigError(f"{at} needs low < high, got {value!r}")
        if kind == "log-uniform" and not lo > 0:
            raise ConfigError(f"{at} needs 0 < low < high, got {value!r}")
        params = (lo, hi)
    elif kind == "normal":
        mean, std = _pair(value, at)
        if not std > 0:
            raise ConfigError(f"{at} is [mean, standard deviation > 0], got {value!r}")
        params = (mean, std)
    elif kind == "percent":
        params = (number(value, at, positive=True),)
    elif kind == "integers":
        if not isinstance(value, list) or len(value) != 2:
            raise ConfigError(f"{at} must be [low, high] (integers), got {value!r}")
        lo, hi = (integer(v, f"{at}[{i}]", minimum=-(2**53)) for i, v in enumerate(value))
        if not lo < hi:
            raise ConfigError(f"{at} needs low < high, got {value!r}")
        params = (float(lo), float(hi))
    elif kind == "values":
        if not isinstance(value, list) or not value:
            raise ConfigError(f"{at} must be a non-empty list of numbers, got {value!r}")
        params = tuple(number(v, f"{at}[{i}]") for i, v in enumerate(value))
        if len(set(params)) != len(params):
            raise ConfigError(f"{at} has repeated values: {list(params)}")
    else:  # linspace
        if not isinstance(value, list) or len(value) != 3:
            raise ConfigError(f"{at} must be [start, stop, count], got {value!r}")
        start, stop = number(value[0], f"{at}[0]"), number(value[1], f"{at}[1]")
        count = integer(value[2], f"{at}[2] (count)", minimum=2)
        if count > MAX_GRID_VALUES:
            raise ConfigError(f"{at}: count {count} is over {MAX_GRID_VALUES} values")
        if start == stop:
            raise ConfigError(f"{at} needs start != stop, got {value!r}")
        kind, params = "values", tuple(np.linspace(start, stop, count).tolist())
    return Variable(path, parse_path(path), kind, params)


def _base(data: dict, search=()) -> Scenario:
    if "base" in data and "scenario" in data:
        raise ConfigError('give either base = "<preset>" or a [scenario] table, not both')
    if "base" in data:
        return preset(data["base"])
    if "scenario" in data:
        table = data["scenario"]
        if not isinstance(table, dict):
            raise ConfigError(f"[scenario] must be a table, got {table!r}")
        try:
            return scenario_from_dict(table, default_name=data.get("name", "sweep"), search=search)
        except ConfigError as exc:
            raise ConfigError(f"[scenario]: {exc}") from None
    raise ConfigError('a sweep needs a base scenario: base = "<preset>" or a [scenario] table')


def _check_base(base: Scenario) -> Scenario:
    """``base``, unless it sets a field that the batch engine would not run as ``run()``."""
    default = Scenario(base.name)
    unsupported = sorted(
        f.name
        for f in dataclasses.fields(base)
        if f.name not in FORWARDED and getattr(base, f.name) != getattr(default, f.name)
    )
    if unsupported:
        raise ConfigError(f"sweeps cannot run scenario field(s) {unsupported} yet")
    return base


def _check_variable(spec: SweepSpec, var: Variable) -> None:
    """Resolve the path for every controller and try its extreme values on the base."""
    targets = (
        [(n, spec.controller(n)) for n in spec.controllers]
        if var.steps[0] == "controller"
        else [(None, spec.base)]
    )
    for name, obj in targets:
        steps = var.steps[1:] if name else var.steps
        where = ("controller",) if name else ()
        try:
            base = value_at(obj, steps, var.path, where)
        except ConfigError as exc:
            raise ConfigError(f"{exc} (controller {name!r})" if name else str(exc)) from None
        for value in var.probe_values(base):
            try:
                apply(obj, change_tree([(steps, value)]))
            except ConfigError as exc:
                who = f" for controller {name!r}" if name else ""
                raise ConfigError(f"variable {var.path!r} = {value!r}{who}: {exc}") from None


def from_dict(data: dict, *, default_name: str = "sweep", search=()) -> SweepSpec:
    """A sweep spec from a parsed TOML document (see the module docstring); ``search``:
    folders to import ``module:Class`` controllers from."""
    _keys(data, "the sweep file", TOP_KEYS)
    for key in ("name", "description"):
        if key in data and not isinstance(data[key], str):
            raise ConfigError(f"{key} must be a string, got {data[key]!r}")
    search = tuple(str(f) for f in search)
    base = _check_base(_base(data, search))
    names = data.get("controllers", [base.controller.name])
    if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
        raise ConfigError(f"controllers must be a non-empty list of names, got {names!r}")
    check_names(names, search)
    if len(set(names)) != len(names):
        raise ConfigError(f"controllers lists a name twice: {names}")
    sections = {}
    for section in ("vary", "grid"):
        table = data.get(section, {})
        if not isinstance(table, dict):
            raise ConfigError(f"[{section}] must be a table of variables, got {table!r}")
        sections[section] = tuple(parse_variable(p, t, section) for p, t in table.items())
    variables = sections["grid"] + sections["vary"]
    if not variables:
        raise ConfigError("a sweep needs at least one variable in [vary] or [grid]")
    seen: dict = {}
    for v in variables:
        if v.steps in seen:
            raise ConfigError(f"variables {seen[v.steps]!r} and {v.path!r} are the same number")
        seen[v.steps] = v.path
    if "runs" in data:
        runs = integer(data["runs"], "runs", minimum=1)
    elif sections["grid"]:
        runs = 1
    else:
        raise ConfigError("runs (the number of Monte Carlo draws) is required without a [grid]")
    if "seed" not in data:
        raise ConfigError("seed (the master seed, an integer >= 0) is required")
    grid_paths = [v.path for v in sections["grid"]]
    axes = data.get("map", grid_paths[:2])
    if not isinstance(axes, list) or not all(a in grid_paths for a in axes) or len(axes) > 2:
        raise ConfigError(f"map must list one or two [grid] variables of {grid_paths}, got {axes}")
    spec = SweepSpec(
        name=data.get("name", default_name),
        base=base,
        controllers=tuple(names),
        vary=sections["vary"],
        grid=sections["grid"],
        runs=runs,
        seed=integer(data["seed"], "seed", minimum=0),
        chunk_size=integer(data.get("chunk_size", DEFAULT_CHUNK), "chunk_size", minimum=1),
        map_axes=tuple(axes),
        description=data.get("description", ""),
        search=search,
    )
    for v in variables:
        _check_variable(spec, v)
    return spec


def load(path) -> SweepSpec:
    """A sweep spec from a TOML file; syntax errors become ConfigError with the file name."""
    return from_file(path, from_dict, "sweep file")


def grid_values(spec: SweepSpec, points: np.ndarray) -> list[np.ndarray]:
    """Per [grid] variable, its values at grid ``points`` (indices; the last [grid] variable
    varies fastest)."""
    if not spec.grid:
        return []
    index = np.unravel_index(points, [len(v.params) for v in spec.grid])
    return [np.asarray(v.params)[i] for v, i in zip(spec.grid, index, strict=True)]
