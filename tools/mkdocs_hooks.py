"""mkdocs hooks: the pages generated from the code when the docs are built.

A page holds a marker ``<!-- generated: NAME -->``; ``on_page_markdown`` replaces it with
``GENERATORS[NAME]()``: the scenario-file reference (from the dataclasses), the command
line's help (from its argparse parser), the units (from ``sim.result``), the controllers
(from the registry) and the σ_e of the example PD beside the built-ins (run now).
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "src"), str(ROOT)]


def scenario_reference() -> str:
    from heli3dof.scenario.fields_doc import markdown

    return markdown().split("\n", 1)[1]  # the page has its own title


def cli() -> str:
    import os

    from heli3dof.cli import parser

    width = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = "100"  # argparse wraps to the terminal: the same page everywhere
    try:
        p = parser()
        out = _cli_help(p)
    finally:
        if width is None:
            os.environ.pop("COLUMNS", None)
        else:
            os.environ["COLUMNS"] = width
    return out


def _cli_help(p) -> str:
    out = ["```text", p.format_help().rstrip(), "```", ""]
    sub = next(a for a in p._actions if a.__class__.__name__ == "_SubParsersAction")
    for name, command in sub.choices.items():
        out += [f"## `heli3dof {name}`", "", "```text", command.format_help().rstrip(), "```", ""]
    return "\n".join(out)


def units() -> str:
    from heli3dof.sim.result import METRIC_UNITS, UNITS

    out = ["## Time series (CSV, `SimResult.to_pandas()`)", "", "| column | unit |", "|---|---|"]
    out += [f"| `{k}` | {v} |" for k, v in UNITS.items()]
    out += ["", "## Metrics (sweep rows, `BatchResult.to_pandas()`)", "", "| column | unit |",
            "|---|---|"]  # fmt: skip
    out += [f"| `{k}` | {v} |" for k, v in METRIC_UNITS.items()]
    return "\n".join(out)


def controllers() -> str:
    from heli3dof.controllers.registry import CONTROLLERS, describe

    return "\n".join(["| name | what it is |", "|---|---|"]
                     + [f"| `{n}` | {describe(n)} |" for n in CONTROLLERS])  # fmt: skip


#: The controllers the example PD is measured beside (nominal preset, 20 s).
BESIDE = ("adaptive", "adaptive-robust", "pid", "smc-boundary", "lqr",
          "examples.my_controller:PD")  # fmt: skip


def pd_table() -> str:
    import heli3dof

    rows = heli3dof.compare("nominal", list(BESIDE)).rows
    out = ["| controller | kept control | σ_e | σ_c |", "|---|---|---|---|"]
    out += [f"| `{r['controller']}` | {'yes' if r['success'] else 'no'} | {r['sigma_e']:.4g} | "
            f"{r['sigma_c']:.4g} |" for r in rows]  # fmt: skip
    command = "heli3dof compare nominal --controllers " + ",".join(BESIDE)
    return "\n".join([*out, "", f"Measured when these docs were built: `{command}`."])


GENERATORS = {"scenario-reference": scenario_reference, "cli": cli, "units": units,
              "controllers": controllers, "pd-table": pd_table}  # fmt: skip
#: Generated blocks committed in the source (readable on GitHub without a build), kept up to
#: date by ``python tools/mkdocs_hooks.py`` and checked by tests/test_docs.py; the others
#: (they run simulations) are generated when the site is built.
COMMITTED = ("cli", "scenario-reference", "units")
END = "<!-- end generated -->"
_BLOCK = re.compile(r"<!-- generated: ([\w-]+) -->\n(?:(.*?)\n" + re.escape(END) + r"\n?)?", re.S)


def render(markdown: str, names=COMMITTED) -> str:
    """``markdown`` with each generated block of ``names`` regenerated (marker, content, end
    marker); other markers are left as they are."""

    def block(m):
        name = m.group(1)
        if name not in names:
            return m.group(0)
        return f"<!-- generated: {name} -->\n{GENERATORS[name]().rstrip()}\n{END}\n"

    return _BLOCK.sub(block, markdown)


def on_page_markdown(markdown, page, config, files):
    return render(markdown, names=tuple(GENERATORS))


def write(docs: Path = ROOT / "docs") -> list[Path]:
    """Regenerate the committed blocks of every page in ``docs``; the pages changed."""
    changed = []
    for page in sorted(docs.glob("*.md")):
        text = page.read_text(encoding="utf-8")
        new = render(text)
        if new != text:
            page.write_text(new, encoding="utf-8")
            changed.append(page)
    return changed


if __name__ == "__main__":
    for path in write():
        print(f"wrote {path.relative_to(ROOT)}")
