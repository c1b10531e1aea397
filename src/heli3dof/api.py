"""The Python facade: ``heli3dof.run``, ``compare``, ``sweep``, ``load_scenario``, ``presets``
and ``controllers`` (re-exported, lazily, by ``import heli3dof``).

Every function takes what the command line takes: a preset name or a scenario file, a
controller by registry name, ``module:Class`` or as an object, and overrides as dotted paths
(``heli3dof.run("nominal", **{"plant.M_h": 1.6})``) or as keyword shortcuts named after the
scenario's fields (``duration=5.0``, ``seed=3``, ``plant=HeliParams(M_h=1.6)``,
``disturbances=Disturbances(...)``) and ``mass_factor=2.0`` (``plant.mass_factor``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .errors import ConfigError

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

    from .controllers.base import Controller
    from .scenario.scenario import Scenario
    from .sim.result import SimResult
    from .studies.compare import Comparison
    from .sweep.spec import SweepSpec


def load_scenario(path: str | Path) -> Scenario:
    """A scenario from a scenario file (``.toml``), or from the JSON summary that
    ``heli3dof run --out`` writes (its ``scenario_toml`` rebuilds the run exactly)."""
    from .scenario import from_dict, load

    path = Path(path)
    if path.suffix == ".json":
        import json
        import tomllib

        try:
            text = json.loads(path.read_text(encoding="utf-8")).get("scenario_toml")
        except (OSError, ValueError, AttributeError) as exc:
            raise ConfigError(f"{path}: not a heli3dof run summary ({exc})") from None
        if not isinstance(text, str):
            raise ConfigError(f"{path}: the summary holds no scenario_toml")
        return from_dict(tomllib.loads(text), default_name=path.stem, search=(path.parent,))
    return load(path)


def build_scenario(
    scenario: str | Path | Scenario = "nominal",
    controller: str | Controller | None = None,
    **overrides: Any,
) -> Scenario:
    """The scenario a ``run`` would simulate: ``scenario`` (a preset name, a file, or a
    ``Scenario``) with ``controller`` and the ``overrides`` applied (module docstring)."""
    from .controllers import make_controller
    from .scenario import Scenario, resolve

    if isinstance(scenario, Scenario):
        s = scenario
    elif isinstance(scenario, str | Path):
        s = resolve(str(scenario))
    else:
        raise ConfigError(f"scenario must be a preset name, a file or a Scenario, got {scenario!r}")
    if isinstance(controller, str):
        s = dataclasses.replace(s, controller=make_controller(controller, base=s.controller))
    elif controller is not None:
        from .controllers.base import check_controller

        check_controller(controller)
        s = dataclasses.replace(s, controller=controller)
    return _overridden(s, overrides)


def _overridden(s: Scenario, overrides: Mapping[str, Any]) -> Scenario:
    from .scenario.paths import override

    fields = {f.name for f in dataclasses.fields(s)}
    objects, paths = {}, {}
    for key, value in overrides.items():
        current = getattr(s, key, None) if key in fields else None
        if key == "mass_factor":
            paths["plant.mass_factor"] = value
        elif key == "controller":
            objects[key] = _controller_object(value, s)
        elif dataclasses.is_dataclass(current):
            objects[key] = _object_of(key, value, type(current))
        elif "." in key or "[" in key or key in fields:
            paths[key] = value
        else:
            raise ConfigError(
                f"unknown override {key!r}: give a dotted path (**{{'plant.M_h': 1.6}}) or "
                f"a scenario field {sorted(fields)} or mass_factor"
            )
    if objects:
        s = dataclasses.replace(s, **objects)
    return override(s, paths) if paths else s


def _object_of(key: str, value, cls: type):
    """``value`` for the scenario field ``key`` that holds a ``cls`` (validated by ``cls``)."""
    if isinstance(value, cls):
        return value
    name = cls.__name__
    if isinstance(value, type):
        got = f"the class {value.__qualname__}; give an instance ({value.__qualname__}(...))"
    else:
        got = f"{type(value).__name__} {value!r:.60}"
    raise ConfigError(f"{key} must be a {name}, got {got}; or set one of its fields by a dotted "
                      f"path, e.g. **{{'{key}.<field>': value}}")  # fmt: skip


def _controller_object(value, s: Scenario):
    from .controllers import make_controller
    from .controllers.base import check_controller

    if isinstance(value, str):
        return make_controller(value, base=s.controller)
    check_controller(value)
    return value


def run(
    scenario: str | Path | Scenario = "nominal",
    controller: str | Controller | None = None,
    *,
    python: bool = False,
    **overrides: Any,
) -> SimResult:
    """Simulate one closed loop and return its ``SimResult``.

    ``scenario``: a preset name (``heli3dof.presets()``), a scenario file or a ``Scenario``;
    ``controller``: a registry name (``heli3dof.list_controllers()``), ``"module:Class"`` or a
    ``Controller`` object (default: the scenario's); ``overrides``: dotted paths or
    keyword shortcuts (module docstring); ``python``: run a built-in controller in the
    plain-Python loop (bit-identical, slower).

    >>> r = heli3dof.run("nominal", "pid", duration=5.0, **{"plant.M_h": 1.6})
    >>> r.metrics()["sigma_e"], r.to_pandas()
    """
    return build_scenario(scenario, controller, **overrides).run(python=python)


def compare(
    scenarios: str | Path | Scenario | Iterable = ("nominal",),
    controllers: str | Iterable[str] | None = None,
    *,
    out: str | Path | None = None,
    **overrides: Any,
) -> Comparison:
    """Run every controller on every scenario (``heli3dof compare``): a ``Comparison``
    with ``results`` by (scenario, controller), table ``rows`` and ``to_pandas()``.

    ``controllers``: registry names or ``module:Class`` (a list, or "a,b,c"; default the
    six of ``studies.compare.DEFAULT_CONTROLLERS``); ``overrides`` as for ``run`` (a
    ``controller.`` path acts on every controller); ``out``: also write compare.csv,
    compare.md and the figures there."""
    from .controllers.registry import check_names
    from .studies.compare import DEFAULT_CONTROLLERS, run_comparison, write_comparison

    if isinstance(scenarios, str | Path) or not isinstance(scenarios, Iterable):
        scenarios = [scenarios]
    built = [build_scenario(s) for s in scenarios]
    names: tuple[str, ...]
    if controllers is None:
        names = DEFAULT_CONTROLLERS
    else:
        if isinstance(controllers, str):
            controllers = controllers.split(",")
        names = check_names(n.strip() for n in controllers if n.strip())
    rest = {k: v for k, v in overrides.items() if not _is_ctrl(k)}
    built = [_overridden(s, rest) for s in built]
    ctrl = {k: v for k, v in overrides.items() if _is_ctrl(k)}
    comparison = run_comparison(built, names, overrides=ctrl)
    if out is not None:
        write_comparison(comparison, out)
    return comparison


def _is_ctrl(path: str) -> bool:
    return path.split(".")[0].split("[")[0] == "controller"


def _toml_value(value) -> str:
    import tomli_w

    return tomli_w.dumps({"v": value}).split("=", 1)[1].strip()


def sweep_spec(spec: str | Path | SweepSpec, overrides=()) -> tuple[SweepSpec, str | None]:
    """A sweep spec (a sweep file's path or a ``SweepSpec``) with ``overrides`` (dotted paths
    or "PATH=VALUE" strings) applied to its base scenario, and the text that reproduces it
    (the file's; with overrides, the file with its base resolved and overridden; None for
    a ``SweepSpec`` object)."""
    from .sweep.spec import SweepSpec, from_dict, load

    if isinstance(overrides, Mapping):
        overrides = [f"{k}={_toml_value(v)}" for k, v in overrides.items()]
    overrides = list(overrides)
    if isinstance(spec, SweepSpec):
        if overrides:
            from .scenario.paths import override

            spec = dataclasses.replace(spec, base=override(spec.base, overrides))
        return spec, None
    path = Path(spec)
    loaded = load(path)
    if not overrides:
        return loaded, path.read_text(encoding="utf-8")
    import tomli_w

    from .scenario import read_toml, scenario_document
    from .scenario.paths import override

    if any(_is_ctrl(o.split("=", 1)[0]) for o in overrides) and (
        loaded.base.controller.name not in loaded.controllers
    ):
        raise ConfigError(
            f"--set controller.… acts on the base scenario's controller "
            f"{loaded.base.controller.name!r}, which the sweep does not run "
            f"({list(loaded.controllers)})"
        )
    data = read_toml(path, "sweep file")
    data.pop("base", None)
    data["scenario"] = scenario_document(override(loaded.base, overrides))
    header = f"# {path} with {' '.join('--set ' + o for o in overrides)}, resolved\n"
    text = header + tomli_w.dumps(data)
    return from_dict(data, default_name=path.stem, search=(path.parent,)), text


def sweep_rows(
    spec: str | Path | SweepSpec,
    out: str | Path | None = None,
    *,
    runs: int | None = None,
    resume: bool = False,
    workers: int | None = None,
    progress=None,
    **overrides: Any,
) -> pd.DataFrame:
    """Run a sweep file (or ``SweepSpec``) and return its rows as a ``pandas.DataFrame``
    (one per run and controller: the swept values, success, message, σ_e, σ_c, …).

    ``out``: run into that folder as ``heli3dof sweep --out`` does (Parquet parts, summary,
    figures; ``resume`` completes it); without it the rows are computed in memory.
    ``runs`` overrides the draws; ``overrides`` apply to the base scenario (as ``--set``)."""
    import pandas as pd

    spec, text = sweep_spec(spec, overrides)
    if runs is not None:
        spec = spec.with_runs(runs)
    if out is not None:
        from .sweep import read_rows, run_sweep

        run_sweep(spec, out, resume=resume, workers=workers, progress=progress, spec_text=text)
        return read_rows(out).to_pandas()
    from .sweep.chunk import run_chunk

    parts = [
        pd.DataFrame(run_chunk(spec, a, min(a + spec.chunk_size, spec.total_runs)))
        for a in range(0, spec.total_runs, spec.chunk_size)
    ]
    return pd.concat(parts, ignore_index=True)


def list_presets() -> dict[str, str]:
    """The scenario presets: name → description (``heli3dof list``)."""
    from .scenario import PRESETS

    return {name: s.description for name, s in PRESETS.items()}


def list_controllers() -> dict[str, str]:
    """The registry's controllers: name → one-line description (``heli3dof list
    --controllers``); any ``module:Class`` works too."""
    from .controllers.registry import CONTROLLERS, describe

    return {name: describe(name) for name in CONTROLLERS}
