"""heli3dof study (issue 23): the ranking rules, bad input that the study survives, tuned
configurations, the claims and the command's files."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from heli3dof.cli import main
from heli3dof.controllers import make_controller
from heli3dof.errors import ConfigError
from heli3dof.report import outline
from heli3dof.report.judges import FAILS, HOLDS
from heli3dof.report.sections import future
from heli3dof.studies.study import MIN_UNITS, load_tuned, rank, run_study, scores, versus


def row(family, unit, controller, value, success=True):
    return {"family": family, "unit": unit, "controller": controller, "success": success,
            "message": "" if success else "lost", "t_fail": math.nan if success else 1.0,
            "sigma_e": value, "sigma_e_eps_psi": value, "sigma_c": 1.0,
            "step_time": math.nan, "error": ""}  # fmt: skip


def rng():
    return np.random.default_rng(np.random.SeedSequence(1))


def test_a_lost_run_never_ranks_ahead_of_a_kept_one():
    # "a" is far better wherever it keeps control, but loses one unit of five: it ranks
    # behind "b", which keeps all five; its lost unit scores ∞, not its partial σ_e.
    rows = [row("f", f"u{i}", "a", 1e-4) for i in range(4)] + [row("f", "u4", "a", 1e-6, False)]
    rows += [row("f", f"u{i}", "b", 1.0) for i in range(5)]
    ranking = rank(rows, "f", rng())
    assert [r.controller for r in ranking] == ["b", "a"]
    assert scores(rows, "f", "a")["u4"] == math.inf
    assert ranking[1].kept == 4 and ranking[0].kept == 5


def test_the_median_counts_lost_units_as_infinite():
    rows = [row("f", f"u{i}", "a", v) for i, v in enumerate((1.0, 2.0, 3.0))]
    rows += [row("f", f"u{i}", "a", 0.1, False) for i in (3, 4)]
    (r,) = rank(rows, "f", rng())
    assert r.median == 3.0  # median of (1, 2, 3, ∞, ∞)
    assert r.median_ci[0] <= r.median <= r.median_ci[1]


def test_bootstrap_intervals_follow_the_data():
    # Identical scores: the win rate is ½ with a zero-width interval (not real); one
    # controller better on all 20 units: a win rate of 1 whose interval excludes ½.
    same = [row("f", f"u{i}", n, float(i + 1)) for i in range(20) for n in ("a", "b")]
    win, ci, real = versus(same, "f", "a", "b", rng())
    assert (win, ci, real) == (0.5, (0.5, 0.5), False)
    better = [row("f", f"u{i}", "a", 0.5 * (i + 1)) for i in range(20)]
    better += [row("f", f"u{i}", "b", float(i + 1)) for i in range(20)]
    win, ci, real = versus(better, "f", "a", "b", rng())
    assert win == 1.0 and ci == (1.0, 1.0) and real
    # A mixed record: the interval contains the point estimate and lies in [0, 1].
    mixed = [row("f", f"u{i}", "a", float(i % 3)) for i in range(30)]
    mixed += [row("f", f"u{i}", "b", 1.0) for i in range(30)]
    win, (lo, hi), _ = versus(mixed, "f", "a", "b", rng())
    assert 0.0 <= lo <= win <= hi <= 1.0 and lo < hi


def test_fewer_units_than_the_minimum_give_no_interval():
    rows = [row("f", f"u{i}", "a", 1.0 + i) for i in range(MIN_UNITS - 1)]
    (r,) = rank(rows, "f", rng())
    assert math.isnan(r.median_ci[0]) and math.isnan(r.kept_ci[0])


def test_the_ranking_is_a_function_of_the_seed():
    rows = [row("f", f"u{i}", n, float((i * 7 + len(n)) % 5 + 1)) for i in range(12)
            for n in ("a", "bb", "ccc")]  # fmt: skip
    assert rank(rows, "f", rng()) == rank(rows, "f", rng())


class Fails:
    """A controller that raises on the initial-conditions preset only (y(0) = 0.25 rad)."""

    name = "fails"
    signal_names = ("v1", "v2", "theta_star", "saturated")

    def init(self, dt):
        return None

    def step(self, t, y, ref, state):
        if t == 0.0 and abs(y[0] - 0.25) < 1e-9:
            raise RuntimeError("no good from here")
        return (4.4, 0.0), state, (4.4, 0.0, 0.0, 0.0)


@pytest.fixture(scope="module")
def small():
    tuned = {"fails": Fails(), "lqr": {"q": (1.0,) * 8, "bogus_gain": 1.0}}
    return run_study(("pid", "no-such", "fails", "lqr"), draws=4, slow_draws=0,
                     tuned=tuned, families=("paper", "monte-carlo"), resamples=200)  # fmt: skip


def test_the_study_goes_on_past_bad_input(small):
    # An unknown name and a tuned configuration with an unknown gain: entries that say why;
    # a controller that raises on one experiment: that row says so, its others ran; a zero
    # budget: the Monte Carlo row says it did not run.
    assert "unknown controller name 'no-such'" in small.entry("no-such").error
    assert "bogus_gain" in small.entry("lqr").error
    failed = small.row("paper", "initial-conditions", "fails")
    assert not failed["success"] and "raised RuntimeError in step" in failed["message"]
    assert "no good from here" in failed["message"]
    assert small.row("paper", "nominal", "fails")["error"] == ""
    mc = [r for r in small.rows if r["family"] == "monte-carlo" and r["controller"] == "fails"]
    assert len(mc) == 1 and "budget of 0 draws" in mc[0]["message"]
    assert [r["unit"] for r in small.rows if r["controller"] == "pid"].count("nominal") == 1
    assert len([r for r in small.rows if r["family"] == "monte-carlo"
                and r["controller"] == "pid"]) == 4  # fmt: skip
    ranked = {r.controller for r in small.rankings["paper"]}
    assert ranked == {"pid", "fails"}  # the entries that did not build are not ranked


def test_study_rows_are_the_single_runs():
    # The study's nominal row of pid is the run heli3dof run nominal --controller pid makes.
    from heli3dof.analysis.rows import result_row
    from heli3dof.scenario import PRESETS

    study = run_study(("pid",), families=("paper",), resamples=200)
    scenario = dataclasses.replace(PRESETS["nominal"], controller=make_controller("pid"))
    m = result_row(scenario.run(), scenario.events())
    r = study.row("paper", "nominal", "pid")
    assert r["sigma_e"] == m["sigma_e"] and r["sigma_c"] == m["sigma_c"]
    assert r["step_time"] > 0
    assert study.entry("pid").source == "defaults"


def test_tuned_configurations_from_a_folder(tmp_path):
    # best.toml as heli3dof tune writes it: a scenario file, the controller named inside.
    (tmp_path / "pid-lab").mkdir()
    (tmp_path / "pid-lab" / "best.toml").write_text(
        'base = "nominal"\n[controller]\nname = "pid"\nkp = [900, 20, 90]\n'
    )
    (tmp_path / "smc-boundary.toml").write_text("K = [50, 5, 15]\n")
    tuned = load_tuned(tmp_path)
    assert tuned["pid"]["kp"] == [900, 20, 90] and "smc-boundary" in tuned
    study = run_study(("pid",), tuned=tuned, families=("paper",), resamples=200)
    entry = study.entry("pid")
    assert entry.controller == make_controller("pid", kp=(900.0, 20.0, 90.0))
    assert entry.source.startswith("tuned: ") and "best.toml" in entry.source
    with pytest.raises(ConfigError, match="not a folder"):
        load_tuned(tmp_path / "missing")


def test_bad_budgets_are_config_errors():
    with pytest.raises(ConfigError, match="draws"):
        run_study(("pid",), draws=-1)
    with pytest.raises(ConfigError, match="families"):
        run_study(("pid",), families=("moon",))


def _fake(rows, rankings=None, names=("backstepping", "nmpc", "rbf-adaptive")):
    from heli3dof.studies.study import Entry, Study

    entries = [Entry(n, object(), "defaults") for n in names]
    return Study(entries, rows, rankings or {}, {"seed": 1, "resamples": 200})


def test_claim_f1_fails_when_one_scheme_misses_the_target():
    ok = [row("paper", "nominal", n, 0.01) for n in ("backstepping", "nmpc", "rbf-adaptive")]
    assert future.judge_nominal(_fake(ok)).verdict == HOLDS
    worse = ok[:2] + [row("paper", "nominal", "rbf-adaptive", 0.2)]
    assert future.judge_nominal(_fake(worse)).verdict == FAILS
    lost = ok[:2] + [row("paper", "nominal", "rbf-adaptive", 0.01, success=False)]
    verdict = future.judge_nominal(_fake(lost))
    assert verdict.verdict == FAILS and "rbf-adaptive lost" in verdict.measured


def test_claim_on_the_papers_controller_reads_the_ranking():
    rows = [row("monte-carlo", f"d{i}", "adaptive", 1.0) for i in range(20)]
    rows += [row("monte-carlo", f"d{i}", "nmpc", 0.1) for i in range(20)]
    study = _fake(rows, {"monte-carlo": rank(rows, "monte-carlo", rng())}, names=("nmpc",))
    verdict = future.STUDY_CLAIMS[4].judge(study)
    assert verdict.verdict == FAILS and "really better: nmpc" in verdict.measured


def test_claims_of_a_family_that_did_not_run_are_not_judged():
    rows = [row("paper", "nominal", n, 0.01) for n in ("backstepping", "nmpc", "rbf-adaptive")]
    study = _fake(rows, {"paper": rank(rows, "paper", rng()), "monte-carlo": []})
    assert [c.ident for c, _ in future.assess(study)] == ["F1"]  # no adaptive: no F3


def test_the_report_has_the_section_and_says_how_to_run_it():
    assert "future" in outline.SECTIONS

    class Ctx:
        class data:  # noqa: N801 - a stand-in for StudyData without a study
            study = None

    assert "heli3dof study --out DIR" in future.render(Ctx())


def test_cli_study_writes_its_files_inside_out(tmp_path, capsys):
    out = tmp_path / "s"
    code = main(["study", "--out", str(out), "--controllers", "pid,adaptive,nope", "--draws", "3",
                 "--slow-draws", "0", "--quiet"])  # fmt: skip
    assert code == 0
    printed = capsys.readouterr().out
    assert "F1 " in printed and "paper: pid (" in printed
    names = sorted(p.name for p in out.iterdir())
    assert names == ["rankings.csv", "study.csv", "study.md", "study_lab.png",
                     "study_monte-carlo.png", "study_paper.png"]  # fmt: skip
    text = (out / "study.md").read_text()
    assert "### Claims" in text and "| F5 |" in text and "nope (not run: unknown" in text


@pytest.mark.parametrize(
    ("argv", "needle"),
    [(["--draws", "-1"], "draws"), (["--tuned", "/no/such/folder"], "not a folder"),
     (["--controllers", ","], "--controllers")],
)  # fmt: skip
def test_cli_bad_input_is_one_line(tmp_path, capsys, argv, needle):
    assert main(["study", "--out", str(tmp_path), "--quiet", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("heli3dof: error:") and needle in err[0]
