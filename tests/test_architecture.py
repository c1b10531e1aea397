"""The design notes' map names every module of the package, under its own package."""

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "heli3dof"


def _entries() -> dict[str, str]:
    """The map's entries: top-level name ("sim/", "cli.py") → its text."""
    text = (ROOT / "docs" / "design.md").read_text()
    block = text.split("```\nsrc/heli3dof/\n", 1)[1].split("```", 1)[0]
    entries, name = {}, None
    for line in block.splitlines():
        head = re.match(r"  (\S+)\s+(.*)", line)
        if head:
            name = head.group(1)
            entries[name] = head.group(2)
        elif name:
            entries[name] += " " + line.strip()
    return entries


def test_the_design_map_names_every_module():
    entries = _entries()
    missing = []
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE).parts
        if len(parts) == 1:
            if parts[0] not in entries:
                missing.append(parts[0])
            continue
        entry = entries.get(parts[0] + "/", "")
        words = set(re.findall(r"[\w]+", entry))
        stem = path.stem
        if stem == "__init__":
            stem = parts[-2] if len(parts) > 2 else None
        if stem is not None and stem not in words:
            missing.append("/".join(parts))
    assert not missing, f"docs/design.md's map does not name: {missing}"


def _package(module: str) -> str:
    """The package a module belongs to: its subpackage of heli3dof (``heli3dof.sim``), or the
    top-level module itself (``heli3dof.plots``)."""
    return ".".join(module.split(".")[:2])


def _module(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


def _private_uses(text: str, here: str, modules: set[str]):
    """(name, module) of every private name that source ``text`` of a module in package
    ``here`` takes from a heli3dof module: ``from M import _x`` and ``m._x`` on a module
    bound by an import (function-level imports included)."""
    tree = ast.parse(text)
    bound: dict[str, str] = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = here.split(".")[: len(here.split(".")) - node.level + 1]
                source = ".".join(base + ([node.module] if node.module else []))
            else:
                source = node.module or ""
            for alias in node.names:
                if f"{source}.{alias.name}" in modules:
                    bound[alias.asname or alias.name] = f"{source}.{alias.name}"
                elif _private(alias.name) and source.startswith("heli3dof"):
                    yield alias.name, source
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name in modules and alias.asname:
                    bound[alias.asname] = alias.name
    for node in ast.walk(tree):
        if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                and node.value.id in bound and _private(node.attr)):  # fmt: skip
            yield node.attr, bound[node.value.id]


def _modules() -> dict[str, Path]:
    return {_module(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def test_no_private_name_is_imported_across_packages():
    # A name starting with "_" is its module's own; another package that needs it needs it
    # public (or the code belongs where the name is). Within a package they may share.
    modules = _modules()
    crossing = []
    for me, path in modules.items():
        here = me if path.name == "__init__.py" else me.rsplit(".", 1)[0]
        for name, source in _private_uses(path.read_text(), here, set(modules)):
            if _package(source) != _package(me):
                crossing.append(f"{path.relative_to(PACKAGE)}: {name} from {source}")
    assert not crossing, "private names used across packages:\n" + "\n".join(crossing)


def test_the_private_name_check_sees_both_forms():
    # the check above can fail: a report module taking plots._x and kernels._torques, and
    # one inside sim taking the same from its own package (allowed, found but same package)
    text = "from ..plots import _x, AXIS_COLOURS\nfrom ..sim import kernels\nkernels._torques\n"
    found = list(_private_uses(text, "heli3dof.report", set(_modules())))
    assert found == [("_x", "heli3dof.plots"), ("_torques", "heli3dof.sim.kernels")]
    inside = list(_private_uses("from .kernels import _ROTORS\n", "heli3dof.sim", set(_modules())))
    assert [_package(s) for _, s in inside] == ["heli3dof.sim"]
