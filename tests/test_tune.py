"""heli3dof tune: search spaces, the objective against the sweep's rows, the study (seeded,
resumed after SIGKILL), the files and the bad-input errors. Small budgets: a few trials of a
few draws."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("optuna")

from heli3dof.cli import main  # noqa: E402
from heli3dof.controllers import make_controller  # noqa: E402
from heli3dof.errors import ConfigError  # noqa: E402
from heli3dof.sweep.chunk import run_chunk  # noqa: E402
from heli3dof.sweep.spec import from_dict  # noqa: E402
from heli3dof.tune import space_for, tune_gains  # noqa: E402
from heli3dof.tune.objective import Draws, aggregate, tuning_spec  # noqa: E402
from heli3dof.tune.space import RANGE  # noqa: E402

ROOT = Path(__file__).parents[1]
SRC = str(ROOT / "src")

#: A short sweep: 4 s runs of the nominal preset over masses, arms and initial roll.
SWEEP = """
name = "short"
base = "nominal"
runs = 50
seed = 7
[vary]
"plant.mass_factor" = { log-uniform = [0.6, 1.6] }
"plant.L_a" = { percent = 10 }
"x0.eps" = { uniform = [-0.1, 0.1] }
"""


@pytest.fixture
def sweep_file(tmp_path) -> Path:
    path = tmp_path / "short.toml"
    path.write_text(SWEEP + "\n")
    return path


def _spec(duration: float = 4.0):
    import tomllib

    data = tomllib.loads(SWEEP)
    data["scenario"] = {"base": "nominal", "duration": duration}
    del data["base"]
    return from_dict(data)


def _cli(args, capsys):
    code = main(args)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


# ---------------------------------------------------------------- space


def test_derived_space_is_the_gains_around_their_defaults():
    pid = make_controller("pid")
    space = space_for(pid)
    # ki[2] = 0 stays fixed (no log range around 0); limits and options are not tuned
    assert space.names == ["kp[0]", "kp[1]", "kp[2]", "ki[0]", "ki[1]", "kd[0]", "kd[1]", "kd[2]"]
    for p in space.params:
        assert p.scale == "log-uniform"
        assert p.low == pytest.approx(p.default / RANGE) and p.high == pytest.approx(
            p.default * RANGE
        )
        assert math.sqrt(p.low * p.high) == pytest.approx(p.default)  # centred (log scale)
    lqr = space_for(make_controller("lqr"))
    assert "q[3]" not in lqr.names and "q[5]" not in lqr.names  # zero weights stay zero
    assert {"q[0]", "r[0]", "r[1]"} <= set(lqr.names)
    # building from the defaults gives the configuration back
    assert space.build(pid, space.defaults()) == pid


@pytest.mark.parametrize("name", ["backstepping", "rbf-adaptive", "nmpc"])
def test_study_schemes_tune_gains_never_their_limits(name):
    # issue 23's equal budget: without built-in gains these classes fell back to every
    # number, so the tuner would have moved the ±20 limit, the pitch limit and the horizon
    controller = make_controller(name)
    space = space_for(controller)
    tuned = {p.path.split("[")[0] for p in space.params}
    fixed = {"limit", "pitch_limit", "horizon", "interval", "d_max", "min_v1", "regularisation"}
    assert tuned and not tuned & fixed
    assert tuned <= {"c1", "c2", "k", "lam", "gamma", "gamma_w", "sigma", "q", "r", "s", "terminal"}
    assert space.build(controller, space.defaults()) == controller


def test_space_table_sets_bounds_and_rejects_what_is_not_tunable():
    pid = make_controller("pid")
    space = space_for(pid, {"kd": {"uniform": [1.0, 50.0]}, "ki[2]": [0.0, 5.0]})
    assert space.names == ["kd[0]", "kd[1]", "kd[2]", "ki[2]"]
    assert [p.scale for p in space.params] == ["uniform"] * 4
    bad = {
        "derivative": "not tunable",  # a string option
        "limitz": "not tunable",  # no such field
        "kp[3]": "not tunable",  # out of range
    }
    for path, words in bad.items():
        with pytest.raises(ConfigError, match=words):
            space_for(pid, {path: [1.0, 2.0]})
    with pytest.raises(ConfigError, match="inverted"):
        space_for(pid, {"kp[0]": {"log-uniform": [10.0, 1.0]}})
    with pytest.raises(ConfigError, match="empty"):
        space_for(pid, {})
    with pytest.raises(ConfigError, match="rejected by the controller"):
        space_for(pid, {"kp[0]": {"uniform": [-5.0, 5.0]}})  # gains are >= 0


def test_user_controller_hook(tmp_path, monkeypatch):
    (tmp_path / "usertuned.py").write_text(
        "from dataclasses import dataclass\n"
        "from examples.my_controller import PD\n"
        "@dataclass(frozen=True)\n"
        "class Tuned(PD):\n"
        "    tunable = {'kp[0]': (10.0, 200.0, 'log'), 'kd[0]': (1.0, 50.0)}\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.syspath_prepend(str(ROOT))
    space = space_for(make_controller("usertuned:Tuned"))
    assert space.names == ["kp[0]", "kd[0]"]
    assert [p.scale for p in space.params] == ["log-uniform", "uniform"]
    # without a hook: every number of the dataclass that is not 0 or inf
    plain = space_for(make_controller("examples.my_controller:PD"))
    assert set(plain.names) == {"kp[0]", "kp[1]", "kp[2]", "kd[0]", "kd[1]", "kd[2]",
                                "hover", "limit"}  # fmt: skip


# ---------------------------------------------------------------- objective


def test_aggregates():
    costs = np.arange(1.0, 21.0)  # 1 … 20
    assert aggregate(costs, "mean") == pytest.approx(10.5)
    assert aggregate(costs, "worst") == 20.0
    assert aggregate(costs, "cvar90") == pytest.approx(19.5)  # mean of the worst 2 of 20
    assert aggregate(np.array([3.0, 1.0]), "cvar90") == 3.0  # at least one run


def test_objective_matches_the_sweep_rows_and_prices_lost_runs():
    spec = _spec()
    tspec = tuning_spec(spec, "pid", 6)
    draws = Draws(tspec)
    pid = make_controller("pid")
    weak = dataclasses.replace(pid, kp=(1000.0, 0.2, 100.0), kd=(100.0, 0.1, 10.0))
    for ctrl in (pid, weak):
        ev = draws.evaluate(ctrl, sigma_c_weight=0.5, penalty=7.0)
        # the same runs as `heli3dof sweep` with that controller as the base's
        swept = dataclasses.replace(tspec, base=dataclasses.replace(tspec.base, controller=ctrl))
        rows = run_chunk(swept, 0, 6)
        assert np.array_equal(ev.success, rows["success"])
        kept = rows["success"]
        cost = rows["sigma_e"] + 0.5 * rows["sigma_c"]
        assert np.allclose(ev.costs[kept], np.minimum(cost[kept], 7.0))
        assert np.all(ev.costs[~kept] == 7.0)
    # common random numbers: evaluating again gives the same bits
    a = draws.evaluate(pid, sigma_c_weight=0.0, penalty=1.0).costs
    b = draws.evaluate(pid, sigma_c_weight=0.0, penalty=1.0).costs
    assert np.array_equal(a, b)
    # a configuration the class rejects (no LQR gain) costs the penalty on every run
    from heli3dof.tune.study import Setup, evaluate_params

    lqr = make_controller("lqr")
    space = space_for(lqr, {"r[0]": {"log-uniform": [1e-3, 1.0]}})
    ltspec = tuning_spec(spec, "lqr", 3)
    setup = Setup("lqr", lqr, space, ltspec, "mean", 0.0, 1, "tpe", 0, "default", None, "s",
                  penalty=3.0)  # fmt: skip
    value, ev = evaluate_params(setup, Draws(ltspec), {"r[0]": 1e-300})
    assert value == 3.0 and ev.kept == 0.0 and "no LQR gain" in ev.error


def test_sweep_varying_controller_gains_is_refused():
    spec = _spec()
    import tomllib

    data = tomllib.loads(SWEEP)
    data["vary"]["controller.K[0]"] = {"uniform": [10.0, 30.0]}
    data["controllers"] = ["adaptive"]
    varied = from_dict(data)
    with pytest.raises(ConfigError, match="varies controller"):
        tuning_spec(varied, "adaptive", 3)
    assert tuning_spec(spec, "pid", 3).total_runs == 3


# ---------------------------------------------------------------- the study


def test_study_in_memory_is_seeded_and_never_worse_than_the_base():
    spec = _spec()
    kw = dict(trials=5, runs=4, holdout_runs=3, sampler="tpe", seed=11)
    a = tune_gains("pid", spec, **kw)
    b = tune_gains("pid", spec, **kw)
    assert list(a.trials["value"]) == list(b.trials["value"])  # same seed, same study
    assert a.trials["default"].iloc[0] and a.trials["value"].iloc[0] == pytest.approx(
        a.default_value
    )
    assert a.best_value <= a.default_value
    assert a.best == a.space.build(make_controller("pid"), a.best_params)
    for key in ("default", "tuned"):
        assert set(a.holdout[key]) >= {"kept", "sigma_e_median"}
    c = tune_gains("pid", spec, **(kw | {"seed": 12}))
    assert list(c.trials["value"])[1:] != list(a.trials["value"])[1:]


def test_cli_writes_files_and_best_toml_runs(sweep_file, tmp_path, capsys):
    out = tmp_path / "t"
    args = ["tune", "pid", "--over", str(sweep_file), "--trials", "3", "--runs", "3",
            "--holdout-runs", "2", "--sampler", "tpe", "--out", str(out), "--json",
            "--set", "duration=3"]  # fmt: skip
    code, stdout, _ = _cli(args, capsys)
    assert code == 0
    summary = json.loads(stdout.strip().splitlines()[-1])
    for key in ("default", "tuned"):
        assert 0.0 <= summary["holdout"][key]["kept"] <= 1.0
        assert "sigma_e_median" in summary["holdout"][key]
    assert {Path(f).name for f in summary["files"]} == {
        "best.toml", "trials.parquet", "convergence.png", "tune.md"
    }  # fmt: skip
    import pandas as pd

    frame = pd.read_parquet(out / "trials.parquet")
    assert list(frame["number"]) == [0, 1, 2] and set(frame["state"]) == {"COMPLETE"}
    # best.toml is a scenario file: `heli3dof run` runs the tuned gains on the sweep's base
    code, stdout, _ = _cli(["run", str(out / "best.toml"), "--json"], capsys)
    assert code == 0
    ran = json.loads(stdout)
    assert ran["controller"] == "pid" and ran["metrics"]["sigma_e"] >= 0
    from heli3dof.scenario import load

    scenario = load(out / "best.toml")
    for path, value in summary["best_params"].items():
        field, index = path.rstrip("]").split("[")
        assert getattr(scenario.controller, field)[int(index)] == pytest.approx(value)
    assert scenario.duration == 3.0
    # compare starts a registry name from the file's configuration
    code, stdout, _ = _cli(["compare", str(out / "best.toml"), "--controllers", "pid",
                            "--json"], capsys)  # fmt: skip
    assert code == 0
    assert json.loads(stdout)["rows"][0]["sigma_e"] == pytest.approx(ran["metrics"]["sigma_e"])
    # and a sweep file's [scenario] takes it: its runs use the tuned gains
    from heli3dof.scenario import read_toml

    data = {"name": "again", "scenario": read_toml(out / "best.toml"), "runs": 2, "seed": 1,
            "vary": {"x0.eps": {"uniform": [-0.05, 0.05]}}}  # fmt: skip
    assert from_dict(data).controller("pid") == scenario.controller
    # rerunning the same command resumes: nothing new to run, the same best
    code, stdout, _ = _cli(args, capsys)
    again = json.loads(stdout.strip().splitlines()[-1])
    assert again["best_params"] == summary["best_params"] and again["trials"] == 3


def test_bad_input_is_one_line_exit_2(sweep_file, tmp_path, capsys):
    base = ["--over", str(sweep_file), "--trials", "1", "--runs", "2", "--holdout-runs", "0",
            "--sampler", "tpe", "--quiet", "--set", "duration=2"]  # fmt: skip

    def space(text: str) -> str:
        path = tmp_path / f"space{abs(hash(text))}.toml"
        path.write_text(text)
        return str(path)

    cases = {
        "unknown controller": (["tune", "nope", *base], "unknown controller"),
        "untunable": (["tune", "pid", *base, "--space", space('[space]\n"derivative" = [0, 1]\n')],
                      "not tunable"),
        "empty space": (["tune", "pid", *base, "--space", space("[space]\n")], "empty"),
        "inverted": (["tune", "pid", *base, "--space",
                      space('[space]\n"kp[0]" = { uniform = [5.0, 1.0] }\n')], "inverted"),
        "unwritable storage": (["tune", "pid", *base, "--storage",
                                "sqlite:////proc/no/such/study.db"], "storage"),
    }  # fmt: skip
    for name, (args, words) in cases.items():
        code, _, err = _cli(args, capsys)
        assert code == 2, name
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("heli3dof: error:"), (name, err)
        assert words in lines[0], (name, lines[0])
    # a study of another controller in the same storage
    shared = ["--storage", f"sqlite:///{tmp_path / 's.db'}", "--study", "mine",
              "--out", str(tmp_path / "o")]  # fmt: skip
    assert _cli(["tune", "pid", *base, *shared], capsys)[0] == 0
    code, _, err = _cli(["tune", "lqr", *base, *shared], capsys)
    assert code == 2 and "controller 'pid', not 'lqr'" in err and len(err.splitlines()) == 1


def _completed(db: Path) -> int:
    try:
        with sqlite3.connect(db) as c:
            return c.execute("select count(*) from trials where state = 'COMPLETE'").fetchone()[0]
    except sqlite3.Error:
        return 0


def _running_with_params(db: Path, params: int) -> bool:
    try:
        with sqlite3.connect(db) as c:
            rows = c.execute(
                "select count(*) from trials t join trial_params p on p.trial_id = t.trial_id "
                "where t.state = 'RUNNING' group by t.trial_id"
            ).fetchall()
    except sqlite3.Error:
        return False
    return any(n == params for (n,) in rows)


@pytest.mark.slow
def test_sigkill_mid_trial_then_resume_runs_every_trial_once(sweep_file, tmp_path):
    """A study killed mid-trial and rerun ends with every trial complete once, and (seeded
    sampler, one worker) with the same trials and best as an uninterrupted study."""
    env = os.environ | {"PYTHONPATH": SRC}
    # trials of 400 runs: long enough (≈ 0.1 s) that the poll below sees one mid-trial
    args = ["tune", "pid", "--over", str(sweep_file), "--trials", "7", "--runs", "400",
            "--holdout-runs", "0", "--seed", "5", "--quiet", "--json",
            "--set", "duration=10"]  # fmt: skip

    def run(out: Path):
        cmd = [sys.executable, "-m", "heli3dof.cli", *args, "--out", str(out)]
        return subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)

    whole = json.loads(run(tmp_path / "whole").stdout.splitlines()[-1])
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "heli3dof.cli", *args, "--out", str(out)]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    db = out / "study.db"
    deadline = time.time() + 300
    while not (_completed(db) >= 3 and _running_with_params(db, 8)):
        assert proc.poll() is None and time.time() < deadline, "the study ended before the kill"
        time.sleep(0.02)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    with sqlite3.connect(db) as c:
        states = [s for (s,) in c.execute("select state from trials order by number")]
    assert "RUNNING" in states  # killed mid-trial
    resumed = json.loads(run(out).stdout.splitlines()[-1])
    import pandas as pd

    a = pd.read_parquet(tmp_path / "whole" / "trials.parquet")
    b = pd.read_parquet(out / "trials.parquet")
    assert list(b["number"]) == list(range(7)) and set(b["state"]) == {"COMPLETE"}
    assert b["resumed"].sum() == 1  # the killed trial, evaluated again as itself
    assert np.array_equal(a["value"].to_numpy(), b["value"].to_numpy())
    assert resumed["best_params"] == whole["best_params"]
    assert resumed["best_value"] == whole["best_value"]


@pytest.mark.slow
def test_two_workers_share_the_budget(sweep_file, tmp_path, capsys):
    out = tmp_path / "w"
    args = ["tune", "pid", "--over", str(sweep_file), "--trials", "6", "--runs", "3",
            "--holdout-runs", "0", "--sampler", "tpe", "--workers", "2", "--quiet",
            "--json", "--out", str(out), "--set", "duration=2"]  # fmt: skip
    code, stdout, _ = _cli(args, capsys)
    assert code == 0
    import pandas as pd

    frame = pd.read_parquet(out / "trials.parquet")
    done = frame[frame["state"] == "COMPLETE"]
    assert len(done) == 6 and done["number"].is_unique
    assert set(frame["state"]) <= {"COMPLETE", "FAIL"}  # FAIL: asked over the budget


@pytest.mark.slow
def test_bench_tune_figures_follow_from_its_times():
    script = ROOT / "benchmarks" / "bench_tune.py"
    env = os.environ | {"PYTHONPATH": SRC}
    out = subprocess.run([sys.executable, str(script), "--runs", "4", "--trials", "3",
                          "--repeat", "1", "--json"], env=env, capture_output=True, text=True,
                         check=True, cwd=ROOT)  # fmt: skip
    d = json.loads(out.stdout.strip().splitlines()[-1])
    assert {(r["sweep"], r["controller"]) for r in d["trials"]} == {
        (s, c) for s in ("lab", "montecarlo") for c in ("pid", "lqr", "adaptive-robust")
    }
    for r in d["trials"]:
        assert r["runs"] == 4 and r["ratio"] == pytest.approx(r["sweep_chunk_s"] / r["trial_s"])
    s = d["study"]
    assert s["storage"] == "sqlite"  # what heli3dof tune uses
    assert s["optuna_share"] == pytest.approx(1.0 - s["objective_s"] / s["wall_s"])
    assert d["verdict"]["optuna_le_10pct"] == (s["optuna_share"] <= 0.10)
