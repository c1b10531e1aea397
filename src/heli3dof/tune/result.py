"""What a study writes under ``--out``: best.toml, trials.parquet, convergence.png, tune.md.

``best.toml`` is a complete scenario file: the sweep's base scenario with the tuned
controller (its ``[controller]`` block holds every field), so ``heli3dof run best.toml``
runs it, ``heli3dof compare best.toml --controllers NAME`` compares it (a registry name
starts from the file's configuration) and the block pastes into a sweep file's
``[scenario.controller]``. Each file is written atomically; names are fixed, inside ``out``.
"""

from __future__ import annotations

import dataclasses
import io
import math
from pathlib import Path

import numpy as np

from ..io import atomic_write

FILES = ("best.toml", "trials.parquet", "convergence.png", "tune.md")


def _fmt(value, digits: int = 4) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "–"
    if isinstance(value, float):
        return f"{value:.{digits}g}"
    return str(value)


def _pct(value) -> str:
    return "–" if value is None or value != value else f"{100 * value:.1f} %"


def holdout_lines(result) -> list[str]:
    """The held-out table (markdown rows)."""
    h = result.holdout
    if not h:
        return ["(no held-out check: holdout_runs = 0)"]
    rows = [
        "| configuration | kept control | σ_e median | σ_e q90 | σ_e q95 | objective |",
        "|---|---|---|---|---|---|",
    ]
    for key in ("default", "tuned"):
        r = h[key]
        rows.append(
            f"| {key} | {_pct(r['kept'])} ({r['runs']} draws) | "
            f"{_fmt(r['sigma_e_median'])} | {_fmt(r['sigma_e_q90'])} | "
            f"{_fmt(r['sigma_e_q95'])} | {_fmt(r['objective'])} |"
        )
    return rows


def best_toml(result, spec, command: str | None = None) -> str:
    from ..scenario import scenario_toml

    scenario = dataclasses.replace(
        spec.base,
        controller=result.best,
        name=f"{spec.base.name}-tuned-{result.controller}",
        description=f"{result.controller} tuned over sweep {spec.name!r} (heli3dof tune)",
    )
    lines = [
        f"{result.controller} tuned by heli3dof tune over sweep {spec.name!r} "
        f"({result.runs} draws, objective {result.objective}), study {result.study!r}:",
        f"best trial {result.best_trial}, objective {result.best_value:.6g} "
        f"(base configuration {result.default_value:.6g}).",
    ]
    if command:
        lines.append(f"Made by: {command}")
    if result.holdout:
        for key in ("default", "tuned"):
            r = result.holdout[key]
            lines.append(
                f"Held out ({r['runs']} draws, seed {result.holdout_seed}), {key}: "
                f"kept {_pct(r['kept'])}, sigma_e median {_fmt(r['sigma_e_median'])}"
            )
    lines.append("Run it: heli3dof run best.toml")
    return scenario_toml(scenario, "\n".join(lines))


def convergence_figure(result):
    """Objective per complete trial (dots) and the best so far (line)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    frame = result.trials
    done = frame[frame["state"] == "COMPLETE"].sort_values("number")
    fig = Figure(figsize=(6.4, 3.6), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    x, y = done["number"].to_numpy(), done["value"].to_numpy(float)
    ax.plot(x, y, ".", color="0.6", label="trial")
    ax.plot(x, np.minimum.accumulate(y), "-", color="C0", label="best so far")
    ax.axhline(result.default_value, color="C3", ls="--", lw=1, label="base configuration")
    if np.all(y > 0) and y.max() / max(y.min(), 1e-300) > 20:
        ax.set_yscale("log")
    ax.set_xlabel("trial")
    ax.set_ylabel(f"objective ({result.objective} cost)")
    ax.set_title(f"{result.controller}: {result.study}", loc="left", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def tune_md(result, spec, command: str | None = None) -> str:
    lines = [
        f"# {result.controller} tuned over {spec.name}",
        "",
        f"Study `{result.study}` in `{result.storage}`: {len(result.trials)} trial(s), "
        f"objective **{result.objective}** of the per-run cost over {result.runs} draws "
        f"(a lost run costs {result.penalty:.4g}); {result.seconds:.0f} s.",
        "",
    ]
    if command:
        lines += ["```", command, "```", ""]
    lines += [
        f"Best trial {result.best_trial}: objective {result.best_value:.4g} "
        f"(base configuration {result.default_value:.4g}).",
        "",
        "| parameter | low | high | scale | base | tuned |",
        "|---|---|---|---|---|---|",
    ]
    for p in result.space.params:
        lines.append(
            f"| `{p.path}` | {_fmt(p.low)} | {_fmt(p.high)} | {p.scale} | "
            f"{_fmt(p.default)} | {_fmt(float(result.best_params[p.path]))} |"
        )
    lines += [
        "",
        f"## Held-out check ({result.holdout_runs} draws per grid point, master seed "
        f"{result.holdout_seed})",
        "",
        *holdout_lines(result),
        "",
        "Files: `best.toml` (run it: `heli3dof run best.toml`), `trials.parquet`, "
        "`convergence.png`.",
        "",
        "![convergence](convergence.png)",
        "",
    ]
    return "\n".join(lines)


def write_outputs(result, out, spec, command: str | None = None) -> list[Path]:
    """Write the four files under ``out``; returns their paths."""
    out = Path(out)
    paths = [out / f for f in FILES]
    with atomic_write(paths[0]) as fh:
        fh.write(best_toml(result, spec, command))
    buffer = io.BytesIO()
    frame = result.trials.copy()
    for col in ("worker", "error"):
        frame[col] = frame[col].astype("string")
    frame.to_parquet(buffer, index=False)
    with atomic_write(paths[1], binary=True) as fh:
        fh.write(buffer.getvalue())
    with atomic_write(paths[2], binary=True) as fh:
        convergence_figure(result).savefig(fh, format="png", dpi=110)
    with atomic_write(paths[3]) as fh:
        fh.write(tune_md(result, spec, command))
    return paths
