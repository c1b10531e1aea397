"""Dotted paths into a scenario's frozen dataclasses: ``"reference.psi[0].levels[1]"``.

``parse_path`` turns a path into steps (field names and tuple indices), ``value_at`` reads
the number there, and ``apply`` rebuilds the dataclasses along a set of changes through
``dataclasses.replace``, so every class's own validation runs. ``plant.mass_factor`` is a
virtual field: the masses and inertias scaled together, after the plant's other fields.
Sweeps and command-line overrides use the same paths.
"""

from __future__ import annotations

import dataclasses
import re
import typing

from ..controllers.registry import refuse_renamed
from ..errors import ConfigError
from ..model.disturbances import STATE_AXES
from .scenario import Scenario

#: Scenario fields a path may start from.
ROOTS = ("plant", "x0", "controller", "reference", "disturbances", "extensions", "sensors")
MASS_FACTOR = "mass_factor"
_SEGMENT = re.compile(r"([A-Za-z_]\w*)((?:\[\d+\])*)")


def parse_path(path: str) -> tuple:
    """``"reference.psi[0].levels[1]"`` → ("reference", "psi", 0, "levels", 1)."""
    if not isinstance(path, str) or not path:
        raise ConfigError(f"a variable must be a non-empty string path, got {path!r}")
    steps: list = []
    for part in path.split("."):
        m = _SEGMENT.fullmatch(part)
        if not m:
            raise ConfigError(
                f"variable {path!r}: cannot parse {part!r}; write field names and [index], "
                f"e.g. 'plant.M_h', 'x0[0]', 'reference.psi[0].levels[1]'"
            )
        steps.append(m.group(1))
        steps += [int(i) for i in re.findall(r"\[(\d+)\]", m.group(2))]
    if steps[0] not in ROOTS:
        raise ConfigError(f"variable {path!r}: unknown root {steps[0]!r}; valid: {list(ROOTS)}")
    if steps[0] == "x0" and len(steps) == 2 and steps[1] in STATE_AXES:
        steps[1] = STATE_AXES.index(steps[1])
    return tuple(steps)


def _fields(obj) -> list[str]:
    return [f.name for f in dataclasses.fields(obj) if f.init and f.name != "name"]


def describe(steps) -> str:
    out = ""
    for s in steps:
        out += f"[{s}]" if isinstance(s, int) else (f".{s}" if out else s)
    return out


def value_at(obj, steps: tuple, path: str, where: tuple = ()):
    """The value at ``steps`` inside ``obj``; ConfigError naming what is valid there."""
    if not steps:
        if isinstance(obj, bool) or not isinstance(obj, int | float):
            kind = "a list" if isinstance(obj, tuple) else repr(obj)
            hint = f"; pick one item, e.g. {path}[0]" if isinstance(obj, tuple) else ""
            raise ConfigError(f"variable {path!r}: {describe(where)} is {kind}, not a number{hint}")
        return float(obj)
    step, rest = steps[0], steps[1:]
    here = describe(where) or "the scenario"
    if isinstance(step, int):
        if not isinstance(obj, tuple):
            raise ConfigError(f"variable {path!r}: {here} is not a list, it cannot take [{step}]")
        if step >= len(obj):
            raise ConfigError(
                f"variable {path!r}: index {step} out of range for {here} ({len(obj)} items)"
            )
        return value_at(obj[step], rest, path, (*where, step))
    if not dataclasses.is_dataclass(obj):
        raise ConfigError(f"variable {path!r}: {here} has no field {step!r}")
    valid = _fields(obj)
    if where == ("plant",):
        valid = [*valid, MASS_FACTOR]
        if step == MASS_FACTOR:
            if rest:
                raise ConfigError(f"variable {path!r}: plant.mass_factor is a number")
            return 1.0
    if step not in valid:
        refuse_renamed(obj, [step], f"variable {path!r}")
        raise ConfigError(f"variable {path!r}: unknown field {step!r} of {here}; valid: {valid}")
    return value_at(getattr(obj, step), rest, path, (*where, step))


def change_tree(items) -> dict:
    """Nested {step: subtree | value} from (steps, value) pairs."""
    tree: dict = {}
    for steps, value in items:
        node = tree
        for s in steps[:-1]:
            node = node.setdefault(s, {})
        node[steps[-1]] = value
    return tree


def apply(obj, tree: dict, plant: bool = False):
    """``obj`` with the changes of ``tree`` (see ``change_tree``), rebuilding each dataclass
    once through ``dataclasses.replace`` so its own validation runs (ConfigError if invalid).
    ``plant``: ``obj`` is a HeliParams and ``mass_factor`` scales it after the other fields."""
    if isinstance(obj, tuple):
        items = list(obj)
        for i, sub in tree.items():
            items[i] = apply(items[i], sub) if isinstance(sub, dict) else sub
        return tuple(items)
    changes = {
        k: apply(getattr(obj, k), sub, plant=k == "plant") if isinstance(sub, dict) else sub
        for k, sub in tree.items()
        if not (plant and k == MASS_FACTOR)
    }
    out = dataclasses.replace(obj, **changes) if changes else obj
    if plant and MASS_FACTOR in tree:
        out = out.with_mass_factor(tree[MASS_FACTOR])
    return out


def apply_scenario(scenario: Scenario, items) -> Scenario:
    """``scenario`` with (steps, value) pairs applied (a ``controller`` path acts on
    ``scenario.controller``)."""
    tree = change_tree(items)
    return apply(scenario, tree) if tree else scenario


# ---------------------------------------------------------------- overrides (--set)

#: What an override may set beyond the sweep's roots: timing, seed, limits and the labels.
OVERRIDE_ROOTS = (*ROOTS, "duration", "fs", "substeps", "seed", "limits", "name", "description")
_BARE = re.compile(r"[A-Za-z_./~][\w./+~-]*")  # a word or a path (controller.prior=DIR/x.toml)


def parse_value(text: str, path: str = "value"):
    """``text`` parsed as a TOML value (``1.6``, ``[0.1, 0.2]``, ``true``, ``"pid"``, ``inf``);
    a bare word that is not TOML (``levant``) is taken as a string."""
    import tomllib

    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        if _BARE.fullmatch(text.strip()):
            return text.strip()
        raise ConfigError(
            f"--set {path}: cannot parse {text!r} as a TOML value (a number, true/false, "
            f'"text", [list])'
        ) from None


def parse_override(item: str) -> tuple[str, object]:
    """``"plant.M_h=1.6"`` → ("plant.M_h", 1.6); the value is parsed by ``parse_value``."""
    if not isinstance(item, str) or "=" not in item:
        raise ConfigError(f"--set takes PATH=VALUE (e.g. plant.M_h=1.6), got {item!r}")
    path, text = item.split("=", 1)
    return path.strip(), parse_value(text, path.strip())


def _leaf(obj, steps: tuple, path: str, where: tuple = ()):
    """The value at ``steps`` (any type), checking every step as ``value_at`` does."""
    if not steps:
        return obj
    step, rest = steps[0], steps[1:]
    here = describe(where) or "the scenario"
    if isinstance(step, int):
        if not isinstance(obj, tuple):
            raise ConfigError(f"--set {path!r}: {here} is not a list, it cannot take [{step}]")
        if step >= len(obj):
            raise ConfigError(f"--set {path!r}: index {step} out of range for {here} "
                              f"({len(obj)} items)")  # fmt: skip
        return _leaf(obj[step], rest, path, (*where, step))
    if not dataclasses.is_dataclass(obj):
        raise ConfigError(f"--set {path!r}: {here} has no field {step!r}")
    valid = _fields(obj) if where else [f.name for f in dataclasses.fields(obj) if f.init]
    if where == ("plant",):
        valid = [*valid, MASS_FACTOR]
        if step == MASS_FACTOR:
            return 1.0
    if step not in valid:
        refuse_renamed(obj, [step], f"--set {path!r}")
        raise ConfigError(f"--set {path!r}: unknown field {step!r} of {here}; valid: {valid}")
    return _leaf(getattr(obj, step), rest, path, (*where, step))


def _as_field(value, current):
    """A TOML list becomes a tuple, nested lists too, where the field holds one (the
    dataclasses compare tuples; a scenario file's lists read back as tuples of tuples)."""
    if isinstance(value, list) and isinstance(current, tuple | type(None)):
        return _tuples(value)
    return value


def _tuples(value):
    return tuple(map(_tuples, value)) if isinstance(value, list | tuple) else value


def override(scenario: Scenario, overrides) -> Scenario:
    """``scenario`` with ``overrides`` applied: ``{"plant.M_h": 1.6, ...}`` or a sequence of
    ``"PATH=VALUE"`` strings (``--set``). PATH is a dotted path (``parse_path``) that may
    also start at ``duration``, ``fs``, ``substeps``, ``seed``, ``limits``, ``name`` or
    ``description``; it must end on a value (a number, a list of numbers, a string, a
    boolean), never on a whole table. Each class validates its new value as a scenario
    file's would (``ConfigError`` naming the path)."""
    from .files import TOP_CHECKS

    items = (
        list(overrides.items())
        if isinstance(overrides, dict)
        else [parse_override(o) for o in overrides]
    )
    changes = []
    for path, value in items:
        if not isinstance(path, str) or not path:
            raise ConfigError(f"--set needs a non-empty path, got {path!r}")
        head = path.split(".")[0].split("[")[0]
        if head not in OVERRIDE_ROOTS:
            valid = list(OVERRIDE_ROOTS)
            raise ConfigError(f"--set {path!r}: unknown root {head!r}; valid: {valid}")
        steps = parse_path(path) if head in ROOTS else _top_steps(path, head)
        current = _leaf(scenario, steps, path)
        if (
            dataclasses.is_dataclass(current)
            or (isinstance(current, tuple) and any(dataclasses.is_dataclass(c) for c in current))
            or _holds_tables(_leaf(scenario, steps[:-1], path), steps[-1])
        ):
            raise ConfigError(
                f"--set {path!r} names a whole table or a list of tables, got {value!r}; set "
                f"one field of an item (e.g. disturbances.jumps[0].value=0.5, "
                f"reference.psi[0].levels[1]=-0.2), or write the tables in a scenario file"
            )
        if isinstance(value, dict):
            raise ConfigError(f"--set {path!r}: a value must not be a table, got {value!r}")
        if steps[0] in TOP_CHECKS and len(steps) == 1:
            value = TOP_CHECKS[steps[0]](value, steps[0])
        changes.append((steps, _as_field(value, current)))
    try:
        out = apply_scenario(scenario, changes)
    except (TypeError, AttributeError) as exc:
        raise ConfigError(f"--set {' '.join(p for p, _ in items)}: {exc}") from None
    if any(s[0] == "x0" for s, _ in changes):
        out = dataclasses.replace(out, x0=TOP_CHECKS["x0"](list(out.x0), "x0"))
    return out


def _holds_tables(owner, name) -> bool:
    """Whether field ``name`` of the dataclass ``owner`` is declared to hold dataclasses (a
    tuple of jumps, torques, offsets or reference parts), even when it is empty now."""
    if not isinstance(name, str) or not dataclasses.is_dataclass(owner):
        return False
    try:
        hint = typing.get_type_hints(type(owner)).get(name)
    except Exception:  # an annotation that does not resolve: judge by the value only
        return False
    todo, seen = [hint], set()
    while todo:
        t = todo.pop()
        if isinstance(t, type) and dataclasses.is_dataclass(t):
            return True
        if id(t) not in seen:
            seen.add(id(t))
            todo.extend(a for a in typing.get_args(t) if a is not Ellipsis)
    return False


def _top_steps(path: str, head: str) -> tuple:
    steps: list = []
    for part in path.split("."):
        m = _SEGMENT.fullmatch(part)
        if not m:
            raise ConfigError(f"--set {path!r}: cannot parse {part!r}")
        steps.append(m.group(1))
        steps += [int(i) for i in re.findall(r"\[(\d+)\]", m.group(2))]
    if head != "limits" and len(steps) > 1:
        raise ConfigError(f"--set {path!r}: {head} is a single value")
    return tuple(steps)
