"""The reproduction report: the files it writes, its sections and the numbers they render,
the verdict logic and how a run that lost control is reported. One ``reproduce`` call serves
the whole module (``reproduced``, with the study data it wrote the report from)."""

import dataclasses
import json
import math
import re
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pandas as pd
import pytest

import heli3dof
from heli3dof import plots
from heli3dof.analysis.events import convergence_time, recovery_after
from heli3dof.analysis.report_numbers import TOL, comparison_rows, measure
from heli3dof.controllers import make_controller
from heli3dof.report import claims, judges, outline, reproduce, write
from heli3dof.report.claims import CLAIMS, COMPARISON
from heli3dof.report.context import ReportContext, StudyData
from heli3dof.report.judges import CAVEAT, FAILS, HOLDS
from heli3dof.report.sections import figures, render_report
from heli3dof.report.sections.claims import experiment_verdicts, missed_claims
from heli3dof.report.tables import fmt
from heli3dof.scenario import PAPER_PRESETS as PRESETS
from heli3dof.sim.engine import Limits
from heli3dof.studies.compare import COLUMNS, DEFAULT_CONTROLLERS
from heli3dof.studies.montecarlo import MC_CONTROLLERS, MC_SEED
from heli3dof.studies.paper import COMPARISON_PRESET, Run, run_nominal_comparison, run_scenario
from heli3dof.studies.robust import ROBUST, ablations, run_robust

FIGURES = (
    "fig3_reference.png",
    "fig4_nominal.png",
    "fig5_estimates.png",
    "fig6_disturbances.png",
    "fig7_mass.png",
    "fig8_initial_conditions.png",
    "fig9_comparison.png",
    "fig10_sine.png",
    "lyapunov_nominal.png",
    "robust_disturbances.png",
)
SERIES_COLUMNS = (
    "t", "eps", "psi", "theta", "deps", "dpsi", "dtheta", "eps_ref", "psi_ref",
    "e_eps", "e_psi", "e_theta", "u1", "u2", "v1", "v2", "theta_star", "saturated",
    "P_eps_J", "P_eps_G", "P_psi", "P_theta", "V", "V_weighted",
)  # fmt: skip
METRIC_COLUMNS = (
    "experiment", "success", "message", "sigma_e", "sigma_c",
    "sigma_e_eps", "sigma_e_psi", "sigma_e_theta",
    "max_abs_e_eps", "max_abs_e_psi", "max_abs_e_theta",
    "rms_e_eps", "rms_e_psi", "rms_e_theta",
    "settling_eps", "settling_psi", "settling_theta", "saturation_fraction",
    "P_eps_J_rel_error", "P_eps_G_rel_error", "P_psi_rel_error", "P_theta_rel_error",
)  # fmt: skip
VERDICT = (r"(holds|holds with a caveat|does not hold"
           r"|not reproduced \(ours (?:lower|higher|lower and higher)\))")  # fmt: skip
REPORT_SOURCE = Path(heli3dof.__file__).parent / "report"


class Reproduced(NamedTuple):
    out: Path
    path: Path
    messages: list[str]
    data: StudyData


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory):
    """``reproduce`` once, keeping the study data it handed to the writer."""
    out = tmp_path_factory.mktemp("reproduce")
    messages, handed = [], []
    write_outputs = write.write_outputs

    def spy(out_dir, data, **kwargs):
        handed.append(data)
        return write_outputs(out_dir, data, **kwargs)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(write, "write_outputs", spy)
        path = reproduce(out, progress=messages.append)
    return Reproduced(out, path, messages, handed[0])


@pytest.fixture(scope="module")
def text(reproduced):
    return reproduced.path.read_text()


@pytest.fixture(scope="module")
def ctx(reproduced):
    """What the sections of the reproduced report read."""
    drawn = {key: file for key, (file, _) in figures.plan(reproduced.data).items()}
    return ReportContext.build(reproduced.data, drawn)


def summary(out, name):
    return json.loads((out / f"{name}.json").read_text())


def render(runs, figure_files=None):
    return render_report(ReportContext.build(StudyData(runs), figure_files or {}))


def table_rows(text, first_cell=r"\d+"):
    """Cells of the Markdown table rows of ``text`` whose first cell matches ``first_cell``
    (escaped pipes restored)."""
    out = []
    for line in text.splitlines():
        cells = [c.strip().replace("\\|", "|") for c in re.split(r"(?<!\\)\|", line)[1:-1]]
        if cells and re.fullmatch(first_cell, cells[0]):
            out.append(cells)
    return out


def heading(key):
    return f"## {outline.number(key)}. "


# ----------------------------------------------------------------------------- files


@pytest.mark.slow
def test_reproduce_writes_every_file(reproduced):
    out, path, messages, _ = reproduced
    assert path == out / "report.md" and path.is_file()
    for name in PRESETS:
        assert (out / f"{name}.csv").stat().st_size > 0
        assert summary(out, name)["scenario"] == name
    for figure in FIGURES:
        data = (out / figure).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000, figure
    assert (out / "metrics.csv").is_file() and (out / "metrics.md").is_file()
    assert (out / "compare.csv").is_file() and (out / "compare.md").is_file()
    assert not list(out.glob("compare_*.png")), "the comparison figure is fig9_comparison.png"
    assert not [p.name for p in out.iterdir() if p.name.startswith(".")], "temporary files left"
    assert messages and all(isinstance(m, str) and "\n" not in m for m in messages)


@pytest.mark.slow
def test_series_have_one_row_per_sample(reproduced):
    out = reproduced.out
    for name, scenario in PRESETS.items():
        table = pd.read_csv(out / f"{name}.csv")
        info = summary(out, name)
        expected = (
            round(scenario.duration * scenario.fs) + 1
            if info["success"]
            else round(info["t_fail"] * scenario.fs)
        )
        assert len(table) == expected, name
        assert set(SERIES_COLUMNS) <= set(table.columns), name
        assert np.allclose(np.diff(table["t"]), 1.0 / scenario.fs)
        assert table["t"].iloc[0] == 0.0


@pytest.mark.slow
def test_metrics_csv_has_one_row_per_preset(reproduced):
    out = reproduced.out
    table = pd.read_csv(out / "metrics.csv")
    assert list(table["experiment"]) == list(PRESETS)
    assert set(METRIC_COLUMNS) <= set(table.columns)
    for _, row in table.iterrows():
        info = summary(out, row["experiment"])
        assert bool(row["success"]) is info["success"]
        assert row["message"] == info["message"]
        assert row["sigma_e"] == pytest.approx(info["metrics"]["sigma_e"], rel=1e-8)
        assert row["sigma_c"] == pytest.approx(info["metrics"]["sigma_c"], rel=1e-8)
        parts = sum(row[f"sigma_e_{a}"] for a in ("eps", "psi", "theta"))
        assert row["sigma_e"] == pytest.approx(parts, rel=1e-8)
    metrics_md = (out / "metrics.md").read_text()
    for name in PRESETS:
        assert f"| {name} |" in metrics_md


@pytest.mark.slow
def test_compare_csv_has_one_row_per_controller(reproduced):
    out = reproduced.out
    table = pd.read_csv(out / "compare.csv")
    assert list(table.columns) == list(COLUMNS)
    assert list(table["controller"]) == list(DEFAULT_CONTROLLERS)
    assert set(table["scenario"]) == {"nominal"}
    adaptive = table.set_index("controller").loc["adaptive"]
    nominal = summary(out, "nominal")["metrics"]  # the same run as the nominal preset
    assert adaptive["sigma_e"] == pytest.approx(nominal["sigma_e"], rel=1e-8)
    assert adaptive["sigma_c"] == pytest.approx(nominal["sigma_c"], rel=1e-8)
    compare_md = (out / "compare.md").read_text()
    for name in DEFAULT_CONTROLLERS:
        assert f"| nominal | {name} |" in compare_md


@pytest.mark.slow
def test_the_writer_only_writes(reproduced, tmp_path, monkeypatch):
    """``write_outputs`` on the study data runs no simulation and writes the same report."""
    import matplotlib.pyplot as plt

    from heli3dof.scenario import scenario as scenarios
    from heli3dof.sim import engine
    from heli3dof.sweep import chunk

    def no_simulation(*args, **kwargs):
        raise AssertionError("the writer ran a simulation")

    for module, name in ((engine, "simulate"), (engine, "simulate_batch"),
                         (scenarios, "simulate"), (chunk, "simulate_batch")):  # fmt: skip
        monkeypatch.setattr(module, name, no_simulation)
    monkeypatch.setattr(plots, "save_png", lambda fig, path: plt.close(fig))  # drawn, not saved
    path = write.write_outputs(tmp_path, reproduced.data)
    assert path.read_text() == reproduced.path.read_text()
    for name in ("metrics.csv", "compare.csv", "monte_carlo.csv", "realistic.csv"):
        assert (tmp_path / name).read_bytes() == (reproduced.out / name).read_bytes(), name


@pytest.mark.slow
def test_figures_drawn_in_workers_equal_those_drawn_here(reproduced, tmp_path):
    """``reproduce`` draws its figures in worker processes; drawn in this process (no
    workers) they are the same files, byte for byte, in the plan's order."""
    nominal = [r for r in reproduced.data.runs if r.scenario.name == "nominal"]
    data = StudyData(nominal)
    messages = []
    with write.FigureDrawer(tmp_path, workers=0) as drawer:
        assert drawer.pool is None
        drawn = drawer.collect(data, messages.append)
    assert list(drawn) == list(figures.plan(data)) and len(messages) == len(drawn)
    for file in drawn.values():
        assert (tmp_path / file).read_bytes() == (reproduced.out / file).read_bytes(), file


# ----------------------------------------------------------------------------- report.md


@pytest.mark.slow
def test_report_gives_a_verdict_for_every_experiment(text, ctx):
    per_experiment = section(text, "Verdict per experiment", "Of ")
    experiments = [r.scenario.name for r in ctx.runs] + [COMPARISON, ROBUST]
    assert table_rows(per_experiment, "|".join(map(re.escape, experiments))) == [
        [str(cell) for cell in row] for row in experiment_verdicts(ctx)
    ]
    for name in PRESETS:
        assert re.search(rf"^\| {re.escape(name)} \|.*\| {VERDICT} \|$", text, re.M), name
    assert re.search(rf"^\| comparison \| Fig\. 9, Table 2 \| yes \| {VERDICT} \|$", text, re.M)
    claim_rows = re.findall(rf"^\| \d+ \| ([\w-]+) \|.*\| \*\*{VERDICT}\*\* \|$", text, re.M)
    assert {name for name, _ in claim_rows} == set(PRESETS) | {"comparison", "robust"}
    assert re.search(rf"^\| robust \| .* \| yes \| {VERDICT} \|$", text, re.M)


def test_no_section_number_is_written_by_hand():
    """Every "Section N" of the report comes from ``outline.ref``; the one literal is the
    paper's Section 4 (its results) in a title."""
    lines = [(p.name, line.strip()) for p in sorted(REPORT_SOURCE.rglob("*.py"))
             for line in p.read_text().splitlines()]  # fmt: skip
    hits = [(name, line) for name, line in lines if re.search(r"Section \d", line)]
    assert hits == [("claims.py", 'TITLE = "Claims of Section 4 and what we measured"')]


@pytest.mark.slow
def test_sections_are_numbered_in_outline_order_and_cross_references_resolve(text):
    numbers = [int(n) for n in re.findall(r"^## (\d+)\. ", text, re.M)]
    assert numbers == list(range(1, len(outline.SECTIONS) + 1))
    prose = text.replace("Claims of Section 4 and", "")  # the paper's Section 4
    referenced = {int(n) for n in re.findall(r"Section (\d+)", prose)}
    assert referenced and referenced <= set(numbers)
    assert f"listed in {outline.ref('interpretation')}" in text  # the gains, P̂(0)


@pytest.mark.slow
@pytest.mark.golden
def test_report_sections_and_provenance(reproduced, text):
    # 4.415 N is −G/L_a of Table 1; regenerate with
    #   heli3dof reproduce --out /tmp/rep && grep -o "upward thrust[^,]*" /tmp/rep/report.md
    out = reproduced.out
    assert "`heli3dof reproduce --out DIR`" in text
    assert f"heli3dof {heli3dof.__version__}" in text
    assert str(out) not in text, "the report should not depend on the output path"
    for key, title in (
        ("claims", "Claims of Section 4"),
        ("comparison", "Comparison with PID and adaptive SMC (Fig. 9, Table 2)"),
        ("robust", "Robust variant (adaptive-robust)"),
        ("interpretation", "Interpretation choices"),
        ("lyapunov", "Lyapunov function (Theorem 1)"),
        ("metric_tables", "Metrics"),
    ):
        assert heading(key) + title in text
    interpretation = section(text, heading("interpretation"), "\n## ")
    for point in (
        "sign of G", "| g |", "θ*′ and θ*″", "θ* when cos ε·v1 = 0", "S when v1 = 0",
        "saturation ±20", "adaptation law in discrete time", "plant integration",
        "reference amplitudes and times", "step disturbance of 1 rad",
        "mass changed by a factor", "initial conditions", "sine references", "| σ_e |",
        "PID and adaptive SMC",
    ):  # fmt: skip
        assert point in interpretation, point
    assert "4.415 N" in interpretation  # hover thrust −G/L_a
    for figure in FIGURES:
        assert f"]({figure})" in text, figure
    assert "0.05" in text and "1.4e+04" in text  # Table 2 beside ours


def section(text, start, stop):
    return text.split(start)[1].split(stop)[0]


@pytest.mark.slow
@pytest.mark.golden
def test_report_compares_with_pid_and_smc(reproduced, text, ctx):
    """The comparison section: the laws are declared ours, Table 2's three columns beside
    our numbers, the ratios, and verdicts that follow the judges."""
    # 19.5 N² per second is (G/L_a)²; regenerate with
    #   heli3dof reproduce --out /tmp/rep && grep -o "costs v1² = [^,]*" /tmp/rep/report.md
    part = section(text, heading("comparison"), "\n## ")
    assert "not implement" not in part
    assert "**The PID gains and the SMC law and its gains are therefore ours**" in part
    for law in ("derivative on the measurement", "conditional integration", "sgn(s)",
                "sat(s/Φ)", "adaptive switching gain", "linearisation about hover"):  # fmt: skip
        assert law in part, law
    table = pd.read_csv(reproduced.out / "compare.csv").set_index("controller")
    paper = {"adaptive": ("0.05", "1.4e+04"), "pid": ("0.4", "1.4e+04"),
             "smc": ("0.76", "2.3e+04"), "smc-boundary": ("–", "–"), "lqr": ("–", "–")}  # fmt: skip
    for name, (sigma_e, sigma_c) in paper.items():
        row = table.loc[name]
        ours_e, ours_c = fmt(row["sigma_e"], 4), fmt(row["sigma_c"], 4)
        ours = re.escape(ours_e), re.escape(ours_c)
        pattern = (rf"^\| {re.escape(name)} \| [^|]+ \| {re.escape(sigma_e)} \| {ours[0]} \|"
                   rf".*\| {re.escape(sigma_c)} \| {ours[1]} \|")  # fmt: skip
        assert re.search(pattern, part, re.M), name
    for ratio in ("| σ_e pid/adaptive | 8 |", "| σ_e smc/adaptive | 15.2 |",
                  "| σ_c pid/adaptive | 1 |", "| σ_c smc/adaptive | 1.64 |"):  # fmt: skip
        assert ratio in part, ratio
    assert "| σ_e lqr/adaptive | – | – (no θ*) |" in part  # LQR commands no θ*
    assert "19.5 N² per second" in part  # the hover-cost argument for absolute σ_c
    # The verdicts printed are the judges' on the comparison's numbers, claim by claim.
    rows = comparison_rows(reproduced.data.comparison, COMPARISON_PRESET)
    verdicts = [(c.quote, c.judge(rows)) for c in CLAIMS if c.experiment == COMPARISON]
    expected = [(quote, v.measured, v.verdict) for quote, v in verdicts]
    printed = [(quote.strip("“”"), measured, verdict.strip("*"))
               for _, quote, _, measured, verdict in table_rows(part)]  # fmt: skip
    assert printed == expected
    claims_table = section(text, heading("claims"), "Verdict per experiment")
    in_claims_table = [(quote.strip("“”"), measured, verdict.strip("*"))
                       for _, name, _, quote, _, measured, verdict in table_rows(claims_table)
                       if name == COMPARISON]  # fmt: skip
    assert in_claims_table == expected
    assert [r["pitch_command"] for r in ctx.rows.values()] == [
        name != "lqr" for name in DEFAULT_CONTROLLERS
    ]


def test_report_without_comparison_says_so():
    scenario = dataclasses.replace(PRESETS["nominal"], duration=1.0)
    result = scenario.run()
    text = render([Run(scenario, result, measure(scenario, result))])
    part = section(text, heading("comparison"), "\n## ")
    assert "comparison was not run" in part
    assert "| comparison |" not in text


@pytest.mark.slow
def test_report_explains_runs_that_lost_control(reproduced, text):
    out = reproduced.out
    lost = [name for name in PRESETS if not summary(out, name)["success"]]
    section = text.split("### Runs that lost control")[1].split("###")[0]
    if not lost:
        assert "None" in section
    for name in lost:
        info = summary(out, name)
        assert f"**{name}** lost control: {info['message']}" in section
        assert re.search(rf"^\| {re.escape(name)} \|.*\| does not hold \|$", text, re.M)


@pytest.mark.slow
@pytest.mark.golden
def test_runs_that_miss_a_claim_are_diagnosed_from_their_signals(text, ctx):
    """Each run that kept control but misses a claim gets one line naming those claims and
    what its signals show; initial-conditions lost control: saturated throughout, P̂_θ run
    away, θ* flipping between ±π/2."""
    # Regenerate with
    #   heli3dof reproduce --out /tmp/rep && sed -n '/miss a claim/,/Table 2/p' /tmp/rep/report.md
    missed = missed_claims(ctx)
    assert missed == {"nominal": [2, 3, 4], "mass-x2": [7]}
    part = section(text, "### Runs that kept control but miss a claim", "### Table 2")
    lines = [line for line in part.splitlines() if line.startswith("- **")]
    for line, (name, numbers) in zip(lines, missed.items(), strict=True):
        label = "claim" if len(numbers) == 1 else "claims"
        assert line.startswith(f"- **{name}** ({label} {', '.join(map(str, numbers))}):")
    ic = ctx.run("initial-conditions")
    assert not ic.result.success and ic.measured["saturation_fraction"] == 1.0
    lost = section(text, "### Runs that lost control", "### Runs that kept control")
    ic_text = lost[lost.index("**initial-conditions** lost control") :]
    assert "a control signal was clipped in 100 %" in ic_text
    p_theta = ic.result.signals["P_theta"][-1]
    assert p_theta > 1e4  # the estimate runs away while every sample is saturated


def test_constructed_lost_control_run_is_reported():
    scenario = dataclasses.replace(PRESETS["nominal"], duration=3.0, limits=Limits(max_pitch=0.05))
    result = scenario.run()
    assert not result.success
    run = Run(scenario, result, measure(scenario, result))
    verdicts = claims.assess({"nominal": run.measured})
    assert verdicts and all(v.verdict == FAILS for _, v in verdicts)
    assert all("lost control" in v.measured for _, v in verdicts)
    text = render([run], {"nominal": "fig4_nominal.png"})
    assert f"**nominal** lost control: {result.message}" in text
    assert "![nominal: lost control](fig4_nominal.png)" in text
    assert re.search(r"^\| nominal \|.*\| no \| does not hold \|$", text, re.M)
    fig = plots.response_figure(result)
    assert "LOST CONTROL" in fig._suptitle.get_text()


# ----------------------------------------------------------------------------- verdicts


def tracking(**changes):
    m = {"success": True, "message": "completed", "final_abs_e": 0.004, "settling": 1.5}
    m |= {"settling_eps": 0.0, "settling_psi": 1.5, "settling_theta": 0.8, "overshoot": 0.05}
    return m | changes


def test_tracking_verdicts():
    assert judges.judge_tracking(tracking()).verdict == HOLDS
    assert judges.judge_tracking(tracking(settling_psi=math.inf)).verdict == CAVEAT
    assert judges.judge_tracking(tracking(final_abs_e=0.2)).verdict == FAILS
    assert judges.judge_tracking(tracking(final_abs_e=TOL)).verdict == FAILS
    assert judges.judge_tracking(tracking(final_abs_e=math.nan)).verdict == FAILS
    lost = judges.judge_tracking(tracking(success=False, message="roll left its bound"))
    assert lost.verdict == FAILS and "roll left its bound" in lost.measured


def test_estimate_verdicts():
    def est(*values):
        names = ("P_eps_J", "P_eps_G", "P_psi", "P_theta")
        return {"success": True} | {f"{n}_rel_error": v for n, v in zip(names, values, strict=True)}

    assert judges.judge_estimates(est(0.01, 0.05, 0.02, 0.09)).verdict == HOLDS
    assert judges.judge_estimates(est(0.01, 0.3, 0.02, 0.09)).verdict == CAVEAT
    assert judges.judge_estimates(est(0.01, 0.05, 0.9, 0.09)).verdict == FAILS
    assert judges.judge_estimates({"success": True}).verdict == FAILS


def test_disturbance_and_saturation_verdicts():
    assert judges.judge_disturbance(tracking(overshoot=0.05)).verdict == HOLDS
    assert judges.judge_disturbance(tracking(overshoot=0.5)).verdict == CAVEAT
    assert judges.judge_disturbance(tracking(settling_theta=math.inf)).verdict == CAVEAT
    assert judges.judge_disturbance(tracking(final_abs_e=0.5, overshoot=0.0)).verdict == FAILS
    assert judges.judge_disturbance(tracking(success=False, overshoot=0.0)).verdict == FAILS
    assert judges.judge_saturation({"success": True, "saturation_fraction": 0.1}).verdict == HOLDS
    assert judges.judge_saturation({"success": True, "saturation_fraction": 0.0}).verdict == FAILS


def test_initial_condition_verdicts():
    assert judges.judge_initial(tracking()).verdict == HOLDS
    assert judges.judge_initial(tracking(settling=2.9 + judges.IC_HORIZON)).verdict == CAVEAT
    assert judges.judge_initial(tracking(settling_eps=math.inf)).verdict == CAVEAT
    assert judges.judge_initial(tracking(final_abs_e=0.3)).verdict == FAILS

    def sat(start, end):
        return {"success": True, "saturation_start": start, "saturation_final": end}

    assert judges.judge_initial_saturation(sat(1.0, 0.0)).verdict == HOLDS
    assert judges.judge_initial_saturation(sat(1.0, 0.3)).verdict == CAVEAT
    assert judges.judge_initial_saturation(sat(1.0, 1.0)).verdict == FAILS
    assert judges.judge_initial_saturation(sat(0.0, 0.0)).verdict == FAILS


def test_precision_and_table2_verdicts():
    def late(value):
        per_axis = {f"late_max_abs_e_{a}": value for a in ("eps", "psi", "theta")}
        return {"success": True, "late_max_abs_e": value, "sigma_e": 0.01} | per_axis

    assert judges.judge_precision(late(0.01)).verdict == HOLDS
    assert judges.judge_precision(late(0.03)).verdict == CAVEAT
    assert judges.judge_precision(late(0.2)).verdict == FAILS
    assert judges.judge_precision(late(math.nan)).verdict == FAILS
    # A number to reproduce: outside the band it is "not reproduced", with the side ours is on
    # (a σ_e 4× lower than the paper's is not a worse controller: issue 26).
    cases = ((0.05, CAVEAT), (0.08, CAVEAT), (0.5, judges.HIGHER), (0.005, judges.LOWER),
             (math.nan, FAILS))  # fmt: skip
    for ours, verdict in cases:
        m = {"success": True, "sigma_e": ours}
        assert judges.judge_table2(m, "sigma_e", 0.05).verdict == verdict, ours
    assert judges.judge_table2({"success": False, "message": "x"}, "sigma_e", 0.05).verdict == FAILS
    assert judges.not_reproduced([0.1, 5.0]) == judges.APART
    assert judges.worst([CAVEAT, judges.LOWER]) == judges.LOWER


@pytest.mark.slow
def test_reported_verdicts_follow_the_judges(reproduced, text):
    """Each row of the claims table shows what that claim's judge says about the measured
    numbers the report was written from: the same verdict and the same measured text."""
    data = reproduced.data
    measured = {r.scenario.name: r.measured for r in data.runs}
    measured[COMPARISON] = comparison_rows(data.comparison, COMPARISON_PRESET)
    measured[ROBUST] = data.robust.measured
    expected = []
    for i, claim in enumerate(CLAIMS, 1):
        verdict = claim.judge(measured[claim.experiment])
        expected.append([str(i), claim.experiment, claim.source, f"“{claim.quote}”", claim.test,
                         verdict.measured, verdict.verdict])  # fmt: skip
    claims_table = section(text, heading("claims"), "Verdict per experiment")
    rows = [[*cells[:-1], cells[-1].strip("*")] for cells in table_rows(claims_table)]
    assert rows == expected
    table = pd.read_csv(reproduced.out / "metrics.csv").set_index("experiment")
    for _, name, *_, verdict in rows:
        if name in table.index and not table.loc[name, "success"]:
            assert verdict == FAILS


def test_judges_refuse_a_number_that_is_not_measured():
    """A judge indexes its numbers: a missing (e.g. renamed) key is an error, never a
    silent "does not hold"."""
    m = tracking()
    del m["settling_psi"]
    with pytest.raises(KeyError, match="settling_psi"):
        judges.judge_tracking(m)
    rows = crows()
    del rows["lqr"]["pitch_command"]
    with pytest.raises(KeyError, match="pitch_command"):
        judges.judge_lowest_tracking(rows)


class ReadKeys(dict):
    """Measured numbers that record the keys a judge reads and refuse ``.get``."""

    def __init__(self, *args):
        super().__init__(*args)
        self.read = set()

    def __getitem__(self, key):
        self.read.add(key)
        return super().__getitem__(key)

    def get(self, key, default=None):
        raise AssertionError(f"a judge read {key!r} with .get: a default hides a missing key")


@pytest.mark.slow
def test_measure_emits_every_key_the_judges_read():
    """Every judge on numbers measured from real runs that keep control (the robust variant
    on every paper preset, the comparison, the robust study): each key a judge reads is
    emitted by ``measure``, ``comparison_rows`` or ``robust_numbers``, and no judge falls
    back to its not-measured branch."""
    robust = make_controller("adaptive-robust")
    runs = {
        n: run_scenario(dataclasses.replace(sc, controller=robust)) for n, sc in PRESETS.items()
    }
    assert all(run.result.success for run in runs.values())
    measured = {n: ReadKeys(run.measured) for n, run in runs.items()}
    rows = comparison_rows(run_nominal_comparison(), COMPARISON_PRESET)
    measured[COMPARISON] = {n: ReadKeys(r) for n, r in rows.items()}
    study = run_robust(runs["nominal"].measured["sigma_e"], mc_runs=None)
    measured[ROBUST] = ReadKeys(study.measured)
    for claim in CLAIMS:
        verdict = claim.judge(measured[claim.experiment])
        for fallback in ("not run", "no estimates recorded", "no state jump measured"):
            assert fallback not in verdict.measured, (claim.quote, verdict)
    for name in PRESETS:
        assert measured[name].read > {"success"}, name
    assert all(r.read > {"success"} for r in measured[COMPARISON].values())
    assert measured[ROBUST].read > {"lost", "presets"}


# ----------------------------------------------------------------------------- comparison verdicts


def crow(**changes):
    """A constructed comparison row (the columns the comparison judges read)."""
    row = {
        "success": True, "message": "completed", "sigma_e": 0.01, "sigma_e_eps_psi": 0.008,
        "sigma_e_theta": 0.002, "sigma_c": 500.0, "sigma_c_v1": 400.0, "sigma_c_v2": 10.0,
        "sigma_c_u2": 90.0, "control_variation": 400.0, "final_abs_e_eps": 0.003,
        "final_abs_e_psi": 0.001, "final_abs_e_theta": 0.001, "final_abs_e": 0.003,
        "pitch_command": True,
    }  # fmt: skip
    return row | changes


def crows(**changes):
    """Rows of the five controllers, ranked as in the paper; ``changes``: name (with _ for
    -) -> overrides of that row."""
    rows = {
        "adaptive": crow(),
        "pid": crow(sigma_e=0.1, sigma_e_eps_psi=0.09, sigma_c=450.0, sigma_c_v2=40.0,
                    sigma_c_u2=50.0),
        "smc": crow(sigma_e=1.0, sigma_e_eps_psi=0.1, sigma_e_theta=0.9, sigma_c=5000.0,
                    control_variation=40000.0, final_abs_e_theta=0.4, final_abs_e=0.4),
        "smc-boundary": crow(sigma_e=0.02, control_variation=400.0),
        "lqr": crow(sigma_e=0.05, sigma_e_eps_psi=0.05, sigma_e_theta=0.0, pitch_command=False),
    }  # fmt: skip
    for name, change in changes.items():
        name = name.replace("_", "-")
        rows[name] = rows[name] | change
    return rows


def verdict(judge, rows):
    return judge(rows).verdict


def test_lowest_tracking_verdicts():
    judge = judges.judge_lowest_tracking
    assert verdict(judge, crows()) == HOLDS
    assert verdict(judge, crows(pid={"sigma_e": 0.0099})) == FAILS
    assert verdict(judge, crows(smc={"sigma_e": 0.01})) == FAILS  # a tie is not "lowest"
    assert verdict(judge, crows(smc_boundary={"sigma_e": 0.0101})) == HOLDS
    assert verdict(judge, crows(smc_boundary={"sigma_e": 0.01})) == CAVEAT
    # lqr has no θ*: compared on σ_e of ε + ψ, not on its (smaller) full σ_e.
    assert verdict(judge, crows(lqr={"sigma_e": 0.001, "sigma_e_eps_psi": 0.0081})) == HOLDS
    assert verdict(judge, crows(lqr={"sigma_e": 0.05, "sigma_e_eps_psi": 0.0079})) == CAVEAT
    # a further baseline that lost control does not count against the claim
    assert verdict(judge, crows(lqr={"success": False, "sigma_e_eps_psi": 0.0})) == HOLDS
    lost = judge(crows(pid={"success": False, "message": "pitch left its bound"}))
    assert lost.verdict == FAILS and "pitch left its bound" in lost.measured
    missing = crows()
    del missing["smc"]
    assert "not run: smc" in judge(missing).measured


def test_equal_effort_verdicts():
    judge = judges.judge_equal_effort
    assert verdict(judge, crows()) == HOLDS  # 450 vs 500, v2 + u2: 90 vs 100
    assert verdict(judge, crows(pid={"sigma_c": 624.0})) == HOLDS
    assert verdict(judge, crows(pid={"sigma_c": 626.0})) == CAVEAT
    assert verdict(judge, crows(pid={"sigma_c": 376.0})) == HOLDS
    assert verdict(judge, crows(pid={"sigma_c": 374.0})) == CAVEAT
    assert verdict(judge, crows(pid={"sigma_c": 1001.0})) == FAILS
    assert verdict(judge, crows(pid={"sigma_c": 249.0})) == FAILS
    # equal totals, but the channels beside the hover-dominated v1 differ by more than ×2
    assert verdict(judge, crows(pid={"sigma_c_v2": 25.0, "sigma_c_u2": 25.1})) == HOLDS
    assert verdict(judge, crows(pid={"sigma_c_v2": 24.0, "sigma_c_u2": 25.0})) == CAVEAT
    assert verdict(judge, crows(pid={"sigma_c_v2": 100.0, "sigma_c_u2": 101.0})) == CAVEAT


def test_highest_smc_verdicts():
    judge = judges.judge_highest_smc_tracking
    assert verdict(judge, crows()) == HOLDS
    caveat = judge(crows(smc={"sigma_e_eps_psi": 0.09}))  # tie with PID on ε + ψ
    assert caveat.verdict == CAVEAT and "e_θ" in caveat.measured
    assert verdict(judge, crows(smc={"sigma_e": 0.1})) == FAILS
    assert verdict(judge, crows(smc={"sigma_e": 0.1001})) == HOLDS
    effort = judges.judge_highest_smc_effort
    assert verdict(effort, crows()) == HOLDS
    assert verdict(effort, crows(smc={"sigma_c": 500.0})) == FAILS
    assert verdict(effort, crows(smc={"sigma_c": 500.1})) == HOLDS


def test_errors_to_zero_and_smc_residual_verdicts():
    judge = judges.judge_errors_to_zero
    assert verdict(judge, crows()) == HOLDS
    assert verdict(judge, crows(adaptive={"final_abs_e": 0.0199})) == HOLDS
    assert verdict(judge, crows(adaptive={"final_abs_e": TOL})) == FAILS
    assert verdict(judge, crows(adaptive={"final_abs_e": math.nan})) == FAILS
    residual = judges.judge_smc_residual
    assert verdict(residual, crows()) == CAVEAT  # only e_θ stays outside ±TOL
    assert verdict(residual, crows(smc={"final_abs_e_psi": TOL})) == HOLDS
    assert verdict(residual, crows(smc={"final_abs_e_eps": 0.05})) == HOLDS
    assert verdict(residual, crows(smc={"final_abs_e_theta": 0.0199})) == FAILS
    assert verdict(residual, crows(smc={"success": False})) == FAILS


def test_chattering_verdicts():
    judge = judges.judge_chattering
    assert verdict(judge, crows()) == HOLDS  # 40000 vs 400
    assert verdict(judge, crows(smc={"control_variation": 4000.0})) == HOLDS
    assert verdict(judge, crows(smc={"control_variation": 3999.0})) == CAVEAT
    assert verdict(judge, crows(smc={"control_variation": 800.0})) == CAVEAT
    assert verdict(judge, crows(smc={"control_variation": 799.0})) == FAILS
    assert verdict(judge, crows(smc_boundary={"control_variation": 0.0})) == FAILS  # no ratio
    assert verdict(judge, crows(smc_boundary={"success": False})) == FAILS


def test_table2_ratio_verdicts():
    assert judges.paper_ratios("sigma_e") == pytest.approx({"pid": 8.0, "smc": 15.2})
    assert judges.paper_ratios("sigma_c") == pytest.approx({"pid": 1.0, "smc": 2.3 / 1.4})

    def ratios(key, pid, smc):
        rows = crows(pid={key: pid * crow()[key]}, smc={key: smc * crow()[key]})
        return judges.judge_table2_ratios(rows, key).verdict

    assert ratios("sigma_e", 8.0, 15.2) == CAVEAT  # never better: the setups differ
    assert ratios("sigma_e", 15.9, 30.0) == CAVEAT
    assert ratios("sigma_e", 16.1, 15.2) == judges.HIGHER  # the side of those outside the band
    assert ratios("sigma_e", 8.0, 30.5) == judges.HIGHER
    assert ratios("sigma_e", 8.0, 7.5) == judges.LOWER
    assert ratios("sigma_e", 3.0, 31.0) == judges.APART
    assert ratios("sigma_c", 0.8, 1.64) == CAVEAT
    assert ratios("sigma_c", 0.49, 1.64) == judges.LOWER
    assert ratios("sigma_c", 1.0, 13.4) == judges.HIGHER


# ----------------------------------------------------------------------------- plots


def test_plots_only_consume_results(monkeypatch):
    from heli3dof.scenario import scenario as scenarios
    from heli3dof.sim import engine

    short = {n: dataclasses.replace(PRESETS[n], duration=2.0) for n in ("nominal", "mass-x2")}
    results = {n: s.run() for n, s in short.items()}

    def no_simulation(*args, **kwargs):
        raise AssertionError("a plot ran a simulation")

    monkeypatch.setattr(engine, "simulate", no_simulation)
    monkeypatch.setattr(scenarios, "simulate", no_simulation)
    nominal = results["nominal"]
    figures = [
        plots.response_figure(nominal, events=[1.0]),
        plots.estimates_figure(nominal),
        plots.reference_figure(nominal),
        plots.mass_figure(results["mass-x2"], nominal),
        plots.lyapunov_figure(nominal),
    ]
    for fig in figures:
        fig.canvas.draw()
        for ax in fig.axes:
            assert ax.get_ylabel(), "every panel has a labelled axis"
    letters = [ax.get_title(loc="left")[:3] for ax in figures[0].axes]
    assert letters == ["(a)", "(b)", "(c)", "(d)", "(e)"]


# ----------------------------------------------------------------------------- robust variant


@pytest.mark.slow
def test_robust_section_has_targets_ablation_and_monte_carlo(reproduced, text):
    study = reproduced.data.robust
    part = section(text, heading("robust") + "Robust variant (adaptive-robust)", "\n## ")
    targets = section(part, "### Targets", "### ")
    for name in ("T1", "T2", "T3", "T4", "T5"):
        row = rf"^\| \d+ \| [^|]+ \| {name}: .*\| \*\*{VERDICT}\*\* \|$"
        assert re.search(row, targets, re.M), name
    printed = [(test.split(":")[0], measured, verdict.strip("*"))
               for _, _, test, measured, verdict in table_rows(targets)]  # fmt: skip
    judged = [(t, v.measured, v.verdict) for t, v in claims.assess_robust(study.measured)]
    assert printed == judged
    for option in ("min_v1", "pitch limit", "pause", "projection", "η", "Leakage"):
        assert option in part, option
    ablation = section(part, "### Ablation", "### ")
    rows = re.findall(r"^\| (?!remedy|---)([^|]+) \| ", ablation, re.M)
    expected = [label for label, *_ in ablations()]
    assert [r.strip() for r in rows] == expected and len(rows) == 7
    marks = [cells[2:7] for cells in table_rows(ablation, "|".join(map(re.escape, expected)))]
    judged = [claims.assess_robust(a.measured) for a in study.ablation]
    assert marks == [["✓" if v.verdict == HOLDS else "✗" for _, v in js] for js in judged]
    mc = section(part, "### Monte Carlo robustness", "### ")
    assert str(MC_SEED) in mc and "`heli3dof.studies.montecarlo.monte_carlo`" in mc
    for name in MC_CONTROLLERS:
        assert re.search(rf"^\| {re.escape(name)} \| \d+ \| [\d.]+ % \|", mc, re.M), name
    assert "V_weighted" in section(part, "### Lyapunov function", "![")
    assert "](robust_disturbances.png)" in part
    csv_rows = pd.read_csv(reproduced.out / "monte_carlo.csv")
    assert list(csv_rows["controller"]) == list(MC_CONTROLLERS)
    assert set(csv_rows["seed"]) == {MC_SEED}


@pytest.mark.slow
def test_realistic_section_measures_degradation_and_each_effect(reproduced, text):
    """The lab-plant section: every controller on each realistic preset beside its ideal
    twin (also in realistic.csv), and each effect alone on the nominal experiment."""
    from heli3dof.studies.lab import LAB_CONTROLLERS
    from heli3dof.studies.realism import REALISTIC_PRESETS

    part = text.split(heading("realistic") + "The lab plant")[1]
    table = pd.read_csv(reproduced.out / "realistic.csv")
    assert list(zip(table["scenario"], table["controller"], strict=True)) == [
        (s, c) for s in REALISTIC_PRESETS for c in LAB_CONTROLLERS
    ]
    ok = table["ideal_success"].astype(bool)
    ratio = table["sigma_e"][ok] / table["sigma_e_ideal"][ok]
    np.testing.assert_allclose(table["degradation"][ok], ratio, rtol=1e-9)
    for scenario, controller in zip(table["scenario"], table["controller"], strict=True):
        assert re.search(rf"^\| {scenario} \| {controller} \| ", part, re.M)
    lost = table[~table["success"].astype(bool)]
    assert len(lost), "realistic loses some runs (adaptive, pid, smc-boundary)"
    for _, r in lost.iterrows():  # a lost run's σ_e covers only the seconds before the loss
        row = table_rows(part, re.escape(r["scenario"]))
        cells = next(c for c in row if c[1] == r["controller"])
        assert cells[3].endswith(f"(partial: lost at {r['t_fail']:.3g} s)"), cells
    for _, r in table[table["success"].astype(bool)].iterrows():
        cells = next(c for c in table_rows(part, re.escape(r["scenario"]))
                     if c[1] == r["controller"])  # fmt: skip
        assert "partial" not in cells[3]
    effects = section(part, "Each effect of the `realistic` preset alone", "\n\n- ")
    for effect in ("friction", "rotor lag", "joint stops", "gyroscopic terms", "encoders",
                   "noise", "delay", "rates by difference", "rates by Kalman filter",
                   "motor limits"):  # fmt: skip
        assert re.search(rf"^\| {effect}", effects, re.M), effect


@pytest.mark.slow
@pytest.mark.golden
def test_the_lab_controller_meets_its_targets_on_both_lab_presets(reproduced, text):
    # Regenerate with: heli3dof reproduce --out /tmp/rep (Section "The lab plant").
    lab = reproduced.data.realistic["lab"]
    assert set(lab.targets) == {"realistic", "quanser-nominal"}
    for preset, m in lab.targets.items():
        assert m["kept"] and m["ideal_ok"] and m["lqr_ok"] and m["motors_ok"], (preset, m)
    # adaptive-lab's motor-friendly defaults (issue 26; the tracking-first values gave 0.1135
    # and 0.0279)
    assert lab.targets["quanser-nominal"]["sigma_e"] == pytest.approx(0.1217, rel=0.01)
    assert lab.targets["realistic"]["sigma_e"] == pytest.approx(0.0375, rel=0.01)
    part = text.split(heading("realistic"))[1]
    rows = re.findall(r"^\| (realistic|quanser-nominal) \| adaptive-lab[-\w]* \| .* \| (\S+.*) \|$",
                      part, re.M)  # fmt: skip
    assert len([r for r in rows if r[1] == "holds"]) == 10  # with the control variation
    assert (
        "lab_quanser_nominal.png" in part and (reproduced.out / "lab_quanser_nominal.png").exists()
    )
    # Every ablation row and every paper experiment kept control (measured).
    assert all(r[p]["success"] for r in lab.ablation for p in lab.targets)
    assert [r["experiment"] for r in lab.paper if r["success"]] == list(PRESETS)


def robust_m(**changes):
    m = {
        "presets": list(PRESETS), "lost": {}, "success": True, "paper_sigma_e": 0.0127,
        "jump_recoveries": [(4.0, "eps", 0.0), (4.0, "psi", 4.0), (9.0, "theta", 4.9)],
        "jump_recovery_worst": 4.9, "ic_settle": 2.9, "ic_duration": 3.0,
        "sigma_e_mass-x2": 0.0127, "sigma_e_mass-half": 0.01, "sigma_e_sine": 0.01,
        "excitation_run": True, "paper_excitation_run": True,
        "robust_success": True, "robust_conv_time": 77.0, "robust_final_rel_P_psi": 0.05,
        "paper_conv_time": math.inf, "paper_final_rel_P_psi": 0.7,
    }  # fmt: skip
    m.update(changes)
    return m


def test_robust_target_verdicts_on_both_sides_of_each_threshold():
    assert judges.judge_robust_complete(robust_m()).verdict == HOLDS
    lost = robust_m(lost={"sine": "pitch angle left its bound"}, success=False)
    assert judges.judge_robust_complete(lost).verdict == FAILS
    assert judges.judge_robust_sigma(lost).verdict == FAILS  # a lost run fails its targets
    assert judges.judge_robust_jumps(robust_m()).verdict == HOLDS
    late = robust_m(jump_recovery_worst=5.01)
    assert judges.judge_robust_jumps(late).verdict == FAILS
    assert judges.judge_robust_jumps(robust_m(jump_recovery_worst=math.inf)).verdict == FAILS
    assert judges.judge_robust_initial(robust_m()).verdict == HOLDS
    assert judges.judge_robust_initial(robust_m(ic_settle=3.01)).verdict == FAILS
    assert judges.judge_robust_initial(robust_m(ic_settle=math.inf)).verdict == FAILS
    assert judges.judge_robust_sigma(robust_m()).verdict == HOLDS  # equal is "no worse"
    worse = judges.judge_robust_sigma(robust_m(**{"sigma_e_mass-x2": 0.0128}))
    assert worse.verdict == FAILS and "mass-x2" in worse.measured.split("worse:")[1]
    v = judges.judge_robust_estimates(robust_m())
    assert v.verdict == HOLDS and "77" in v.measured and "never" in v.measured
    assert judges.judge_robust_estimates(robust_m(robust_conv_time=math.inf)).verdict == FAILS
    no_exc = judges.judge_robust_estimates(robust_m(excitation_run=False))
    assert no_exc.verdict == FAILS and "not run" in no_exc.measured


def test_robust_measurements_on_constructed_series():
    t = np.arange(0.0, 10.0, 0.5)
    e = np.where((t >= 2.0) & (t < 3.5), 0.5, 0.0)  # out of the band on [2, 3.5)
    assert recovery_after(t, e, 2.0, math.inf) == 1.5
    assert recovery_after(t, e, 4.0, math.inf) == 0.0
    assert recovery_after(t, e, 2.0, 3.0) == math.inf  # still out at the next jump
    rel = np.vstack([np.where(t < 6.0, 0.5, 0.05), np.full(t.size, 0.01)])
    assert convergence_time(t, rel, 0.1) == 6.0
    assert convergence_time(t, rel, 0.01) == math.inf
    assert convergence_time(t, rel, 1.0) == 0.0
