"""The design notes' map names every module of the package, under its own package."""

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
