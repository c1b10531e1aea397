"""What the report is made from: ``StudyData``, the studies' results as they come from
``studies`` (the writer's input), and ``ReportContext``, what every section reads — the
same data with the comparison rows measured, the figure files and every claim's verdict."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from ..analysis.report_numbers import comparison_rows
from ..studies.paper import COMPARISON_PRESET
from ..studies.robust import ROBUST
from .claims import COMPARISON, Claim, assess
from .judges import Verdict

if TYPE_CHECKING:
    from ..studies.compare import Comparison
    from ..studies.paper import Run
    from ..studies.robust import RobustStudy
    from ..studies.study import Study


@dataclass(frozen=True)
class StudyData:
    """The studies of a reproduction: the paper presets' runs, the controller comparison
    (``studies.paper.run_nominal_comparison``), the robust study (``studies.robust``) and
    the realistic-plant study (``studies.realism.run_realistic``) and the comparative study
    of the paper's future work (``studies.study``, run by ``heli3dof study``); None: not
    run."""

    runs: list[Run]
    comparison: Comparison | None = None
    robust: RobustStudy | None = None
    realistic: dict | None = None
    study: Study | None = None


@dataclass(frozen=True)
class ReportContext:
    """``data``, the figure files drawn from it (key -> file name), the comparison's rows
    by controller (``analysis.report_numbers.comparison_rows``; empty: not run) and the verdict
    of every claim whose experiment was run, in the order of the claims table."""

    data: StudyData
    figures: dict[str, str]
    rows: dict[str, dict]
    verdicts: list[tuple[Claim, Verdict]]

    @classmethod
    def build(cls, data: StudyData, figures: dict[str, str]) -> ReportContext:
        measured = {r.scenario.name: r.measured for r in data.runs}
        rows = {}
        if data.comparison is not None:
            rows = comparison_rows(data.comparison, COMPARISON_PRESET)
        if rows:
            measured[COMPARISON] = rows
        if data.robust is not None:
            measured[ROBUST] = data.robust.measured
        return cls(data, dict(figures), rows, assess(measured))

    @property
    def runs(self) -> list[Run]:
        return self.data.runs

    def run(self, name: str) -> Run | None:
        """The run of preset ``name`` (None: not run)."""
        return next((r for r in self.data.runs if r.scenario.name == name), None)

    def numbered(self, experiment: str | None = None) -> list[tuple[int, Claim, Verdict]]:
        """(number in the claims table, claim, verdict) of the claims on ``experiment``
        (None: all)."""
        return [(i + 1, c, v) for i, (c, v) in enumerate(self.verdicts)
                if experiment is None or c.experiment == experiment]  # fmt: skip
