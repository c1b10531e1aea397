"""Controllers side by side on the same scenarios (Fig. 9, Table 2): runs, table, figures."""

from __future__ import annotations

import csv
import dataclasses
import io
import math
from dataclasses import dataclass
from pathlib import Path

from ..analysis.rows import kept_first, measured_cell, result_row
from ..controllers import make_controller
from ..io import atomic_write, out_file
from ..scenario import Scenario
from ..sim.result import SimResult

#: The paper's Table 2 comparison plus the boundary-layer SMC, the Quanser-style LQR and
#: the robust variant of the paper's controller.
DEFAULT_CONTROLLERS = ("adaptive", "pid", "smc", "smc-boundary", "lqr", "adaptive-robust")
#: Columns of the comparison table, in order.
COLUMNS = (
    "scenario", "controller", "gains", "success", "message", "sigma_e", "sigma_e_eps_psi",
    "sigma_e_eps", "sigma_e_psi", "sigma_e_theta", "sigma_c", "sigma_c_v1", "sigma_c_v2",
    "sigma_c_u2", "max_abs_e_eps", "max_abs_e_psi", "max_abs_e_theta", "saturation_fraction",
    "actuator_saturation", "control_variation", "sigma_e_ideal", "degradation", "t_fail",
)  # fmt: skip


@dataclass(frozen=True)
class Comparison:
    """Results by (scenario name, controller name), in run order, and their table rows."""

    results: dict[tuple[str, str], SimResult]
    rows: list[dict]

    def to_pandas(self):
        """The table rows as a ``pandas.DataFrame`` (one per scenario and controller)."""
        import pandas as pd

        return pd.DataFrame(self.rows, columns=list(COLUMNS))

    def by_scenario(self) -> dict[str, dict[str, SimResult]]:
        out: dict[str, dict[str, SimResult]] = {}
        for (scenario, controller), result in self.results.items():
            out.setdefault(scenario, {})[controller] = result
        return out


def run_comparison(
    scenarios: list[Scenario], controllers=DEFAULT_CONTROLLERS, overrides=()
) -> Comparison:
    """Run every controller (registry names or ``module:Class``) on every scenario.

    Rows: per scenario, the controllers that kept control first, then those that lost it
    (σ_e of a lost run covers only the seconds before the loss; the tables mark it partial).

    A controller runs as its scenario configures it when the scenario names it (a scenario
    file's ``[controller]`` table), else with its registry defaults; ``overrides`` (dotted
    paths, ``scenario.paths.override``) then apply to each run, a ``controller.`` path to
    each controller; ``gains`` in each row says which ("scenario" or "defaults"). A user
    controller is reported by its own ``name``.

    On a scenario with plant extensions or sensor effects, each controller also runs on the
    ideal twin (``realism.ideal_twin``): ``sigma_e_ideal`` and ``degradation`` (σ_e over the
    twin's; NaN when the twin lost control) measure what the realistic plant costs.
    """
    from ..controllers import is_user_controller
    from ..scenario.paths import override
    from .realism import versus_ideal

    results, rows = {}, []
    seen: dict[str, int] = {}
    for scenario in scenarios:
        scenario_rows = []
        realistic = scenario.extensions.active or scenario.sensors.active
        title = None
        for name in controllers:
            controller = make_controller(name, base=scenario.controller)
            run = dataclasses.replace(scenario, controller=controller)
            if overrides:
                run = override(run, overrides)
            if title is None:  # a scenario named twice (or renamed alike) keeps both rows
                seen[run.name] = seen.get(run.name, 0) + 1
                title = run.name + ("" if seen[run.name] == 1 else f" ({seen[run.name]})")
            label = run.controller.name if is_user_controller(name) else name
            result = run.run()
            m = result_row(result, run.events())
            m["sigma_e_ideal"] = m["degradation"] = math.nan
            m["t_fail"] = math.nan if m["t_fail"] is None else m["t_fail"]  # [s], NaN: kept
            if realistic:
                m |= versus_ideal(run, m["sigma_e"])
            gains = "defaults" if run.controller == make_controller(name) else "scenario"
            row = {"scenario": title, "controller": label, "gains": gains}
            row |= {k: m[k] for k in COLUMNS if k in m}
            results[(title, label)] = result
            scenario_rows.append(row)
        rows += kept_first(scenario_rows)
    return Comparison(results, rows)


def table_csv(rows: list[dict]) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue()


def table_markdown(rows: list[dict]) -> str:
    realistic = any(math.isfinite(r["sigma_e_ideal"]) for r in rows)
    head: tuple[str, ...] = ("scenario", "controller", "kept control", "σ_e", "σ_e (ε+ψ)", "σ_c",
            "max |e| ε/ψ/θ [rad]", "saturated", "control variation [N]")  # fmt: skip
    head += ("motors clipped", "σ_e ideal", "σ_e / ideal") if realistic else ()
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells: tuple[str, ...] = (
            r["scenario"], r["controller"] + ("" if r["gains"] == "defaults" else " (scenario)"),
            "yes" if r["success"] else f"no: {r['message']}",
            measured_cell(r), measured_cell(r, "sigma_e_eps_psi"), measured_cell(r, "sigma_c"),
            " / ".join(f"{r[f'max_abs_e_{a}']:.3g}" for a in ("eps", "psi", "theta")),
            f"{100 * r['saturation_fraction']:.1f} %", f"{r['control_variation']:.4g}",
        )  # fmt: skip
        if realistic:
            ideal = (f"{r[k]:.4g}" if math.isfinite(r[k]) else "–"
                     for k in ("sigma_e_ideal", "degradation"))  # fmt: skip
            cells += (f"{100 * r['actuator_saturation']:.1f} %", *ideal)
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def write_comparison(comparison: Comparison, out_dir, *, figures: bool = True) -> list[Path]:
    """Write compare.csv, compare.md and one Fig. 9-style PNG per scenario into ``out_dir``."""
    out = Path(out_dir)
    paths = []
    for name, text in (("compare.csv", table_csv(comparison.rows)),
                       ("compare.md", table_markdown(comparison.rows))):  # fmt: skip
        with atomic_write(out / name) as fh:
            fh.write(text)
        paths.append(out / name)
    if figures:
        from ..plots import comparison_figure, save_png

        for scenario, results in comparison.by_scenario().items():
            paths.append(
                save_png(
                    comparison_figure(results, title=scenario),
                    out_file(out, f"compare_{scenario}", suffix=".png"),
                )
            )
    return paths
