"""A sweep's summary: per controller, success rate and σ_e and σ_c quantiles over the runs
that kept control, as ``summary.csv`` and ``summary.md``; and per controller the worst runs
(largest σ_e among those that kept control) and every failure, each with the ``heli3dof
sweep --export-run`` command that writes its scenario (``worst.csv``, ``failures.csv``)."""

from __future__ import annotations

import csv
import io
import math
import shlex
from pathlib import Path

import numpy as np

from ..io import atomic_write
from .spec import SweepSpec
from .store import _pyarrow, read_rows

QUANTILES = (0.05, 0.5, 0.95, 0.99)


def _quantiles(values: np.ndarray) -> list[float]:
    if values.size == 0:
        return [math.nan] * len(QUANTILES)
    return [float(q) for q in np.quantile(values, QUANTILES)]


def summary_data(out, spec: SweepSpec) -> dict:
    """The columns the summary and figures use, as numpy arrays without Python strings
    (``controller``: index into spec.controllers; ``invalid``: an invalid sample)."""
    pa, _ = _pyarrow()
    import pyarrow.compute as pc

    names = ["run", "controller", "success", "message", "sigma_e", "sigma_c"]
    table = read_rows(out, columns=names + [v.path for v in spec.variables])
    data = {c: table.column(c).to_numpy() for c in table.column_names if c not in
            ("controller", "message", "success")}  # fmt: skip
    data["success"] = table.column("success").to_numpy(zero_copy_only=False)
    index = pc.index_in(table.column("controller"), value_set=pa.array(spec.controllers))
    data["controller"] = index.fill_null(-1).to_numpy()
    invalid = pc.starts_with(table.column("message"), "invalid sample").fill_null(False)
    data["invalid"] = invalid.to_numpy(zero_copy_only=False)
    return data


def summary_rows(spec: SweepSpec, data: dict) -> list[dict]:
    """Per controller: runs, successes, runs that lost control, invalid samples, success rate
    and quantiles of σ_e and σ_c over the runs that kept control (failed rows never enter a
    quantile)."""
    rows = []
    for name in spec.controllers:
        mine = data["controller"] == spec.controllers.index(name)
        ok = mine & data["success"]
        invalid = mine & data["invalid"]
        row = {
            "controller": name,
            "runs": int(mine.sum()),
            "successes": int(ok.sum()),
            "lost_control": int((mine & ~data["success"] & ~data["invalid"]).sum()),
            "invalid_samples": int(invalid.sum()),
            "success_rate": float(ok.sum() / max(1, mine.sum())),
        }
        for key in ("sigma_e", "sigma_c"):
            for q, v in zip(QUANTILES, _quantiles(data[key][ok]), strict=True):
                row[f"{key}_q{round(100 * q):02d}"] = v
        rows.append(row)
    return rows


#: Worst runs listed per controller, and failures listed per controller in summary.md (all
#: of them are in failures.csv).
WORST = 10
MD_FAILURES = 100


def export_command(spec_file, run: int, controller: str) -> str:
    """The command that prints the scenario of row (``run``, ``controller``)."""
    return (f"heli3dof sweep {shlex.quote(str(spec_file))} --export-run {int(run)} "
            f"--controller {shlex.quote(controller)}")  # fmt: skip


def notable_runs(out, spec: SweepSpec, spec_file=None) -> tuple[list[dict], list[dict]]:
    """(worst, failures): per controller in spec order, the ``WORST`` runs with the largest
    σ_e among those that kept control (largest first), and every run that did not (lost
    control or an invalid sample, in run order); each a dict with controller, run, sigma_e,
    message and the ``export_command`` (empty for an invalid sample, which has no run)."""
    table = read_rows(out, columns=["run", "controller", "success", "message", "sigma_e"])
    run = table.column("run").to_numpy()
    name = table.column("controller").to_numpy(zero_copy_only=False)
    success = table.column("success").to_numpy(zero_copy_only=False)
    sigma = table.column("sigma_e").to_numpy()
    message = table.column("message")
    spec_file = spec_file or Path(out) / "spec.toml"
    worst, failures = [], []

    def row(i):
        text = message[int(i)].as_py() or ""
        invalid = text.startswith("invalid sample")
        command = "" if invalid else export_command(spec_file, run[i], str(name[i]))
        return {"controller": str(name[i]), "run": int(run[i]), "sigma_e": float(sigma[i]),
                "message": text, "command": command}  # fmt: skip

    for controller in spec.controllers:
        mine = name == controller
        ok = np.flatnonzero(mine & success & np.isfinite(sigma))
        top = ok[np.argsort(-sigma[ok], kind="stable")[:WORST]]
        worst += [row(i) for i in top]
        bad = np.flatnonzero(mine & ~success)
        failures += [row(i) for i in bad[np.argsort(run[bad], kind="stable")]]
    return worst, failures


def _csv(rows: list[dict], keys) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(keys), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue()


def _notable_md(spec: SweepSpec, worst: list[dict], failures: list[dict]) -> list[str]:
    lines = [f"## Worst {WORST} runs per controller", "",
             "Largest σ_e among the runs that kept control; each command prints the run's "
             "scenario (save it, then `heli3dof run` it).", "",
             "| controller | run | σ_e | reproduce |", "|---|---|---|---|"]  # fmt: skip
    lines += [f"| {r['controller']} | {r['run']} | {_fmt(r['sigma_e'])} | `{r['command']}` |"
              for r in worst]  # fmt: skip
    lines += ["", "## Failures", ""]
    if not failures:
        return [*lines, "Every run kept control.", ""]
    for controller in spec.controllers:
        mine = [r for r in failures if r["controller"] == controller]
        lines += [f"### {controller}: {len(mine)} failure(s)", ""]
        if not mine:
            continue
        lines += ["| run | what happened | reproduce |", "|---|---|---|"]
        lines += [f"| {r['run']} | {r['message']} | " + (f"`{r['command']}` |" if r["command"]
                  else "(not simulated) |") for r in mine[:MD_FAILURES]]  # fmt: skip
        if len(mine) > MD_FAILURES:
            lines.append(f"| … | {len(mine) - MD_FAILURES} more in failures.csv | |")
        lines.append("")
    return lines


def _fmt(v) -> str:
    if isinstance(v, float):
        return "—" if math.isnan(v) else f"{v:.4g}"
    return str(v)


def write_summary(out: Path, spec: SweepSpec, rows: list[dict], info: dict) -> list[Path]:
    """``summary.csv``, ``summary.md``, ``worst.csv`` and ``failures.csv`` (atomic); the
    export commands name ``info["spec_file"]`` (default: the spec.toml in ``out``)."""
    out = Path(out)
    worst, failures = notable_runs(out, spec, info.get("spec_file"))
    keys_notable = ("controller", "run", "sigma_e", "message", "command")
    for name, items in (("worst.csv", worst), ("failures.csv", failures)):
        with atomic_write(out / name) as fh:
            fh.write(_csv(items, keys_notable))
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    with atomic_write(out / "summary.csv") as fh:
        fh.write(buf.getvalue())
    keys = list(rows[0])
    lines = [
        f"# Sweep {spec.name}",
        "",
        spec.description or "",
        "",
        f"- base scenario: `{spec.base.name}`, {spec.base.duration:g} s",
        f"- runs: {spec.total_runs} ({spec.points} grid point(s) × {spec.runs} draw(s)) "
        f"per controller; master seed {spec.seed}; spec hash `{info['spec_hash'][:16]}`",
        "- variables: " + ", ".join(f"`{v.path}` ({v.kind})" for v in spec.variables),
        f"- wall time {info.get('elapsed', math.nan):.1f} s this session, "
        + (
            f"{info['rate']:.0f} runs/s"
            if info.get("rate", 0) > 0
            else "no run computed (the sweep was already complete)"
        )
        + f"; backend {info.get('backend', '?')}",
        "",
        "Quantiles of σ_e and σ_c are over the runs that kept control; runs that lost control "
        "and invalid samples are counted apart.",
        "",
        "| " + " | ".join(keys) + " |",
        "|" + "---|" * len(keys),
        *("| " + " | ".join(_fmt(r[k]) for k in keys) + " |" for r in rows),
        "",
        *(f"![{p.stem}]({p.name})" for p in info.get("figures", [])),
        "",
        *_notable_md(spec, worst, failures),
    ]
    with atomic_write(out / "summary.md") as fh:
        fh.write("\n".join(lines))
    return [out / name for name in ("summary.csv", "summary.md", "worst.csv", "failures.csv")]
