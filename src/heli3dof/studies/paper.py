"""The paper's experiments (Sec. 4.2): every preset of ``PAPER_PRESETS`` once, measured, and
the controller comparison of Fig. 9 / Table 2 on the nominal preset."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

from ..analysis.report_numbers import measure
from ..sim.result import SimResult

if TYPE_CHECKING:
    from ..scenario.scenario import Scenario

#: The preset of the controller comparison (Fig. 9, Table 2).
COMPARISON_PRESET = "nominal"


@dataclass(frozen=True)
class Run:
    """One preset's scenario, its result and the numbers measured on it (``measure``)."""

    scenario: Scenario
    result: SimResult
    measured: dict


def run_scenario(scenario) -> Run:
    """Run ``scenario`` once and measure it."""
    result = scenario.run()
    return Run(scenario, result, measure(scenario, result))


def run_presets(presets=None, *, progress=None) -> list[Run]:
    """Run each scenario once (default: every paper preset) and measure it."""
    from ..scenario import PAPER_PRESETS

    say = progress or (lambda msg: None)
    presets = PAPER_PRESETS if presets is None else presets
    runs = []
    for i, (name, scenario) in enumerate(presets.items()):
        start = time.perf_counter()
        run = run_scenario(scenario)
        runs.append(run)
        state = "ok" if run.result.success else "LOST CONTROL"
        say(
            f"[{i + 1}/{len(presets)}] {name}: {state}, {run.result.message} "
            f"({time.perf_counter() - start:.2f} s)"
        )
    return runs


def run_nominal_comparison(controllers=None, *, progress=None):
    """Fig. 9 / Table 2: every controller (default: compare.DEFAULT_CONTROLLERS) on the
    COMPARISON_PRESET preset, with its controller defaults; a ``studies.compare.Comparison``."""
    from ..scenario import PRESETS
    from .compare import DEFAULT_CONTROLLERS, run_comparison

    say = progress or (lambda msg: None)
    controllers = DEFAULT_CONTROLLERS if controllers is None else controllers
    start = time.perf_counter()
    comparison = run_comparison([PRESETS[COMPARISON_PRESET]], controllers)
    lost = [r["controller"] for r in comparison.rows if not r["success"]]
    say(
        f"comparison: {', '.join(controllers)} on {COMPARISON_PRESET}, "
        f"{'lost control: ' + ', '.join(lost) if lost else 'all ok'} "
        f"({time.perf_counter() - start:.2f} s)"
    )
    return comparison
