"""The docs: the generated scenario-file reference covers every key, and the site builds
with ``mkdocs build --strict``."""

import dataclasses
import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

from heli3dof.controllers.registry import CONTROLLERS
from heli3dof.scenario.fields_doc import CONTROLLER_DOCS, DOCS, SECTIONS, markdown
from heli3dof.scenario.files import TOP_KEYS

ROOT = Path(__file__).resolve().parents[1]


def test_every_key_has_a_description_and_a_unit():
    for section, (_, cls, _) in SECTIONS.items():
        fields = {f.name for f in dataclasses.fields(cls) if f.init}
        assert fields <= set(DOCS[section]), (section, fields - set(DOCS[section]))
    assert TOP_KEYS - {"plant", "controller", "reference", "disturbances", "limits",
                       "extensions", "sensors"} == set(DOCS["top"])  # fmt: skip
    keys = {f.name for cls, _ in CONTROLLERS.values() for f in dataclasses.fields(cls)
            if f.init and f.name != "name"}  # fmt: skip
    assert keys <= set(CONTROLLER_DOCS), keys - set(CONTROLLER_DOCS)


def test_the_reference_lists_every_key_with_its_default_and_range():
    page = markdown()
    for heading, cls, _ in SECTIONS.values():
        assert f"## `{heading}`" in page
        for f in dataclasses.fields(cls):
            assert f"| `{f.name}` |" in page
    for name in CONTROLLERS:
        assert f"### `{name}`" in page
    assert "| `M_h` | float | kg | 1.42 | > 0; finite |" in page
    assert (
        "| `rates` | str | - | \"exact\" | one of ['exact', 'difference', 'levant', 'kalman']"
        in page
    )
    assert "| `restitution` | float | - | 0 | ≥ 0; finite; must be in [0, 1] |" in page


def test_committed_generated_pages_are_up_to_date():
    # The CLI, scenario-reference and units pages are readable in the source; after a change
    # to the parser, a scenario key or a unit, run `python tools/mkdocs_hooks.py`.
    spec = importlib.util.spec_from_file_location(
        "mkdocs_hooks", ROOT / "tools" / "mkdocs_hooks.py"
    )
    hooks = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(hooks)
    for name, page in (("cli", "cli.md"), ("scenario-reference", "scenario-reference.md"),
                       ("units", "units.md")):  # fmt: skip
        text = (ROOT / "docs" / page).read_text(encoding="utf-8")
        assert f"<!-- generated: {name} -->\n" in text and hooks.END in text, page
        assert hooks.render(text) == text, f"docs/{page} is stale: python tools/mkdocs_hooks.py"


@pytest.mark.slow
@pytest.mark.skipif(importlib.util.find_spec("mkdocs") is None, reason="the docs extra")
def test_the_site_builds_strictly(tmp_path):
    done = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-d", str(tmp_path / "site")],
        cwd=ROOT, capture_output=True, text=True, timeout=600,
        env={**__import__("os").environ, "NO_MKDOCS_2_WARNING": "1"},
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    reference = (tmp_path / "site" / "scenario-reference" / "index.html").read_text()
    assert "kalman_accel_psd" in reference and "adaptive-lab-quanser" in reference
    tutorial = (tmp_path / "site" / "tutorial" / "index.html").read_text()
    assert "PD per axis through the autopilot" in tutorial
    assert "examples.my_controller:PD" in tutorial
    assert (tmp_path / "site" / "assets" / "robust_disturbances.gif").stat().st_size > 100_000
