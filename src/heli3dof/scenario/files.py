"""Scenario files (TOML): read (``load``, ``from_dict``) and written back (``scenario_document``,
``scenario_toml``), each the inverse of the other.

A scenario file may start from a preset (``base = "nominal"``) and override parts of it;
``[plant]``, ``[controller]``, ``[extensions]`` and ``[sensors]`` keys override single
fields, every other section replaces the base's section. Unknown keys, wrong types and
out-of-range values are ``ConfigError`` naming the key and what is valid.

``[controller]`` names a registry controller (``name = "pid"``, its gains as keys) or a user
class (``class = "module:Class"``, the other keys its keyword arguments), imported from the
current folder, ``PYTHONPATH``, the file's own folder or ``path`` (a folder, relative to the
file's; written by ``scenario_document`` when the module is not on ``sys.path``, so a dump
still runs once moved); importing it runs its code.

The document ``scenario_document`` writes is complete (no ``base``): top-level timing, x0
and seed; ``[plant]``, ``[limits]`` and each disturbance with every init field of its
dataclass; ``[controller]`` with ``name`` and every init field; ``[reference.<axis>]`` as at
most one ``steps`` table followed by ``sine`` tables (the only form the file schema has).
Any other Scenario field is written by the generic rule (a dataclass is a table of its init
fields, a tuple a list, a None field is left out so it keeps its default) under its own
name. Not covered: ``figure`` (not in the schema), references whose components are not
[Steps, Sine...] in that order, user controllers that are not dataclasses (a dataclass one
is written as ``class = "module:Class"`` with its init fields). ``scenario_document``
checks that reading the document back gives the same scenario and raises otherwise, so an
export never lies.
"""

from __future__ import annotations

import contextlib
import dataclasses
import numbers
import sys
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..controllers import make_controller
from ..controllers.registry import CONTROLLERS, class_spec
from ..errors import ConfigError, Heli3dofError
from ..model.disturbances import Disturbances, InputTorque, MeasurementOffset, StateJump
from ..model.params import PLANT_PRESETS, HeliParams, plant_from
from ..model.references import Reference, Sine, Steps
from ..sim.engine import Limits
from ..validate import integer, number, number_tuple
from .presets import PRESETS, preset
from .scenario import Scenario

if TYPE_CHECKING:
    from ..controllers.base import Controller


def _keys(
    table: dict,
    where: str,
    allowed: set[str] | None,
    required: set[str] | frozenset[str] = frozenset(),
) -> None:
    """``table`` is a table with no key beyond ``allowed`` (None: any key) and every key of
    ``required``."""
    if not isinstance(table, dict):
        raise ConfigError(f"{where} must be a table, got {table!r}")
    unknown = [] if allowed is None else sorted(set(table) - allowed)
    if unknown:
        raise ConfigError(f"unknown key(s) {unknown} in {where}; valid: {sorted(allowed or ())}")
    missing = sorted(required - set(table))
    if missing:
        raise ConfigError(f"missing key(s) {missing} in {where}")


def _build(cls: type[Any], table: dict, where: str):
    """Instantiate a dataclass from a table (the class checks the values), naming ``where``."""
    fields = [f for f in dataclasses.fields(cls) if f.init]
    required = {
        f.name for f in fields
        if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
    }  # fmt: skip
    _keys(table, where, {f.name for f in fields}, required)
    try:
        return cls(**table)
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from None


def _override(base, table: dict, where: str):
    """``base`` (a frozen dataclass) with the fields of ``table`` replaced."""
    _keys(table, where, {f.name for f in dataclasses.fields(base) if f.init})
    try:
        return dataclasses.replace(base, **table)
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from None


def _plant(table: dict, base: HeliParams) -> HeliParams:
    fields = {f.name for f in dataclasses.fields(HeliParams)}
    _keys(table, "[plant]", fields | {"preset", "mass_factor"})
    table = dict(table)
    plant = base
    if "preset" in table:
        name = table.pop("preset")
        if not isinstance(name, str) or name not in PLANT_PRESETS:
            raise ConfigError(f"[plant].preset {name!r} is unknown; valid: {sorted(PLANT_PRESETS)}")
        plant = plant_from(name)
    factor = table.pop("mass_factor", None)
    overrides = {k: number(v, f"[plant].{k}") for k, v in table.items()}
    try:
        plant = dataclasses.replace(plant, **overrides)
        return (
            plant
            if factor is None
            else plant.with_mass_factor(number(factor, "[plant].mass_factor"))
        )
    except ConfigError as exc:
        raise ConfigError(f"[plant]: {exc}") from None


def _controller(table: dict, base, search=()):
    _keys(table, "[controller]", None)  # make_controller checks the gains
    gains = dict(table)
    try:
        if "class" in gains:
            spec = gains.pop("class")
            if not isinstance(spec, str) or ":" not in spec:
                raise ConfigError(f"class must be 'module:Class', got {spec!r}")
            if "path" in gains:  # the folder the module is imported from (--dump-toml writes it)
                folder = gains.pop("path")
                if not isinstance(folder, str) or not folder.strip():
                    raise ConfigError(f"path must be a folder to import {spec!r} from, got "
                                      f"{folder!r}")  # fmt: skip
                here = Path(search[0]) if search else Path(".")
                search = (*search, here / Path(folder).expanduser())
            return make_controller(spec, base=base, search=search, **gains)
        return make_controller(gains.pop("name", base.name), base=base, **gains)
    except ConfigError as exc:
        raise ConfigError(f"[controller]: {exc}") from None


def _reference(table: dict) -> Reference:
    _keys(table, "[reference]", {"eps", "psi"})
    axes = {}
    for axis, spec in table.items():
        where = f"[reference.{axis}]"
        _keys(spec, where, {"steps", "sine"})
        parts = []
        if "steps" in spec:
            parts.append(_build(Steps, spec["steps"], f"{where}.steps"))
        sines = spec.get("sine", [])
        for i, s in enumerate(sines if isinstance(sines, list) else [sines]):
            parts.append(_build(Sine, s, f"{where}.sine[{i}]"))
        axes[axis] = tuple(parts)
    return Reference(**axes)


def _disturbances(table: dict) -> Disturbances:
    kinds = {"jumps": StateJump, "torques": InputTorque, "offsets": MeasurementOffset}
    _keys(table, "[disturbances]", set(kinds))
    out = {}
    for key, items in table.items():
        if not isinstance(items, list):
            raise ConfigError(
                f"[disturbances].{key} must be an array of tables ([[disturbances.{key}]])"
            )
        out[key] = tuple(
            _build(kinds[key], d, f"[[disturbances.{key}]] #{i + 1}") for i, d in enumerate(items)
        )
    return Disturbances(**out)


TOP_KEYS = {
    "name", "description", "base", "duration", "fs", "substeps", "x0", "seed",
    "plant", "controller", "reference", "disturbances", "limits", "extensions", "sensors",
}  # fmt: skip


def _string(value, key: str) -> str:
    if not isinstance(value, str):
        raise ConfigError(f"{key} must be a string, got {value!r}")
    return value


#: The checks of the top-level scalar keys (shared by files and ``paths.override``).
TOP_CHECKS: dict[str, Callable] = {
    "name": _string,
    "description": _string,
    "duration": lambda v, k: number(v, k, positive=True),
    "fs": lambda v, k: number(v, k, positive=True),
    "substeps": lambda v, k: integer(v, k, minimum=1),
    "seed": lambda v, k: integer(v, k, minimum=0),
    "x0": lambda v, k: number_tuple(v, k, 6),
}


def from_dict(data: dict, *, default_name: str = "custom", search=()) -> Scenario:
    """A scenario from a parsed TOML document (see the module docstring); ``search``: extra
    folders to import a ``[controller] class`` from (a file's own folder)."""
    _keys(data, "the scenario file", TOP_KEYS)
    base = preset(data["base"]) if "base" in data else Scenario(default_name)
    changes: dict = {"name": data.get("name", default_name if "base" not in data else base.name)}
    for key, check in TOP_CHECKS.items():
        if key in data:
            changes[key] = check(data[key], key)
    if "plant" in data:
        changes["plant"] = _plant(data["plant"], base.plant)
    if "controller" in data:
        changes["controller"] = _controller(data["controller"], base.controller, search)
    if "reference" in data:
        changes["reference"] = _reference(data["reference"])
    if "disturbances" in data:
        changes["disturbances"] = _disturbances(data["disturbances"])
    if "limits" in data:
        changes["limits"] = _build(Limits, data["limits"], "[limits]")
    for key in ("extensions", "sensors"):
        if key in data:
            changes[key] = _override(getattr(base, key), data[key], f"[{key}]")
    return dataclasses.replace(base, **changes)


#: Largest scenario or sweep file read [bytes].
MAX_FILE_SIZE = 1_000_000


def read_toml(path, what: str = "scenario file") -> dict:
    """A parsed TOML file. A missing file, something other than a regular file (a folder, a
    FIFO), a file over ``MAX_FILE_SIZE``, text that is not UTF-8 and a syntax error are each
    a ``ConfigError`` naming the file."""
    path = Path(path)
    try:
        if not path.exists():
            raise ConfigError(f"{what} {str(path)!r} does not exist")
        if not path.is_file():
            raise ConfigError(f"{what} {str(path)!r} is not a regular file")
        if path.stat().st_size > MAX_FILE_SIZE:
            raise ConfigError(f"{what} {str(path)!r} is over {MAX_FILE_SIZE} bytes")
        return tomllib.loads(path.read_bytes().decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: invalid TOML: {exc}") from None
    except OSError as exc:
        raise ConfigError(f"{what} {str(path)!r}: {exc.strerror or exc}") from None


def load(path) -> Scenario:
    """A scenario from a TOML file (see ``read_toml`` for the errors); a ``[controller]
    class`` is imported from the current folder, ``PYTHONPATH`` or the file's folder."""
    return from_file(path, from_dict)


def from_file(path, build, what: str = "scenario file"):
    """``build(document, default_name=the file's stem, search=(the file's folder,))`` on the
    TOML file at ``path``; its ``ConfigError`` names the file."""
    data = read_toml(path, what)
    try:
        return build(data, default_name=Path(path).stem, search=(Path(path).parent,))
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None


def configured(name_or_path: str, controller: str | None = None, overrides=None) -> Scenario:
    """``resolve(name_or_path)`` with ``controller`` (a registry name or module:Class, built
    on the scenario's own configuration) and ``overrides`` (``PATH=VALUE`` strings, as
    ``--set``) applied: the scenario of a command line."""
    from ..controllers import make_controller
    from .paths import override

    scenario = resolve(name_or_path)
    if controller:
        scenario = dataclasses.replace(
            scenario, controller=make_controller(controller, base=scenario.controller)
        )
    return override(scenario, overrides) if overrides else scenario


def resolve(name_or_path: str) -> Scenario:
    """A preset by name, or a scenario file by path (``*.toml``, or any existing path)."""
    if name_or_path in PRESETS and not Path(name_or_path).exists():
        return preset(name_or_path)
    if name_or_path.endswith(".toml") or Path(name_or_path).exists():
        return load(name_or_path)
    return preset(name_or_path)


# ---------------------------------------------------------------- writing

#: Scenario fields that the file schema does not have and that do not change a run.
NOT_EXPORTED = ("figure",)
_TOP = ("name", "description", "duration", "fs", "substeps", "x0", "seed")


def _dump(value, where: str):
    """``value`` as TOML-ready data by the generic rule."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {
            f.name: _dump(getattr(value, f.name), f"{where}.{f.name}")
            for f in dataclasses.fields(value)
            if f.init and getattr(value, f.name) is not None
        }
    if isinstance(value, tuple | list):
        return [_dump(v, f"{where}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, dict):
        return {str(k): _dump(v, f"{where}.{k}") for k, v in value.items()}
    if isinstance(value, bool | str):
        return value
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, numbers.Real):
        return float(value)
    raise ConfigError(f"cannot export {where} = {value!r} to a scenario file")


def _dump_controller(controller: Controller) -> dict:
    if not dataclasses.is_dataclass(controller):
        raise ConfigError(f"cannot export controller {controller!r}: not a dataclass")
    table = _dump(controller, "controller")
    entry = CONTROLLERS.get(controller.name)
    registered = entry[0] if entry is not None else None
    if type(controller) is registered:
        table.pop("name", None)
        return {"name": controller.name, **table}
    spec = class_spec(controller)
    if spec.startswith("__main__:") or "<locals>" in spec:
        raise ConfigError(f"cannot export controller {spec!r}: define it in an importable module")
    if "path" in table:
        raise ConfigError(f"cannot export controller {spec!r}: its field 'path' would be read as "
                          f"the folder to import it from")  # fmt: skip
    folder = _import_root(type(controller))
    return {"class": spec, **({"path": str(folder)} if folder else {}), **table}


def _import_root(cls) -> Path | None:
    """The folder ``cls``'s top-level module is imported from, if it is not on ``sys.path``
    (e.g. a scenario file's own folder): a dumped scenario then imports it from anywhere."""
    module = sys.modules.get(cls.__module__)
    file = getattr(module, "__file__", None)
    if not file:
        return None
    root = Path(file).resolve().parent
    for _ in range(cls.__module__.count(".") + (Path(file).name == "__init__.py")):
        root = root.parent
    on_path = set()
    for p in sys.path:
        with contextlib.suppress(OSError):
            on_path.add(Path(p or ".").resolve())
    return None if root in on_path else root


def _dump_reference(reference) -> dict:
    out = {}
    for f in dataclasses.fields(reference):
        parts = getattr(reference, f.name)
        if not parts:
            continue
        steps = [p for p in parts if isinstance(p, Steps)]
        sines = [p for p in parts if isinstance(p, Sine)]
        ordered = not steps or parts[0] is steps[0]
        if len(steps) + len(sines) != len(parts) or len(steps) > 1 or not ordered:
            raise ConfigError(
                f"cannot export reference.{f.name}: a scenario file holds one steps table "
                f"then sines, got {parts!r}"
            )
        axis = {"steps": _dump(steps[0], "steps")} if steps else {}
        if sines:
            axis["sine"] = [_dump(s, "sine") for s in sines]
        out[f.name] = axis
    return out


def scenario_document(scenario) -> dict:
    """The scenario-file document of ``scenario`` (checked to read back to the same run)."""
    doc: dict = {k: _dump(getattr(scenario, k), k) for k in _TOP}
    if not doc["description"]:
        del doc["description"]
    doc["plant"] = _dump(scenario.plant, "plant")
    doc["controller"] = _dump_controller(scenario.controller)
    doc["reference"] = _dump_reference(scenario.reference)
    doc["disturbances"] = {
        k: v for k, v in _dump(scenario.disturbances, "disturbances").items() if v
    }
    done = {*_TOP, "plant", "controller", "reference", "disturbances", *NOT_EXPORTED}
    for f in dataclasses.fields(scenario):
        if f.name not in done:
            doc[f.name] = _dump(getattr(scenario, f.name), f.name)
    try:
        back = from_dict(doc)
    except ConfigError as exc:
        raise Heli3dofError(f"the exported scenario does not read back: {exc}") from None
    expected = dataclasses.replace(scenario, **{k: getattr(back, k) for k in NOT_EXPORTED})
    if back != expected:
        bad = [
            f.name
            for f in dataclasses.fields(scenario)
            if getattr(back, f.name) != getattr(expected, f.name)
        ]
        raise Heli3dofError(f"the exported scenario reads back different in {bad}")
    return doc


def scenario_toml(scenario, header: str = "") -> str:
    """``scenario`` as the text of a scenario file (needs tomli-w, the ``sweep`` extra)."""
    try:
        import tomli_w
    except ImportError:
        raise Heli3dofError(
            "writing scenario files needs tomli-w: pip install 'heli3dof[sweep]'"
        ) from None
    lines = "".join(f"# {line}\n" for line in header.splitlines())
    return lines + tomli_w.dumps(scenario_document(scenario))
