"""Controller comparison (Fig. 9, Table 2): table rows, written files and the CLI."""

from __future__ import annotations

import dataclasses
import json
import math

import pandas as pd
import pytest

from heli3dof.cli import main
from heli3dof.controllers import CONTROLLERS, make_controller
from heli3dof.io import jsonable
from heli3dof.model.extensions import PlantExtensions
from heli3dof.model.sensors import Sensors
from heli3dof.scenario import PRESETS, load
from heli3dof.studies import compare
from heli3dof.studies.compare import (
    COLUMNS,
    DEFAULT_CONTROLLERS,
    run_comparison,
    table_markdown,
    write_comparison,
)

NAMES = ("adaptive", "pid", "lqr")
SHORT = 3.0
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def short_scenarios():
    return [dataclasses.replace(PRESETS[n], duration=SHORT) for n in ("nominal", "sine")]


@pytest.fixture(scope="module")
def comparison():
    return run_comparison(short_scenarios(), NAMES)


def test_default_controllers_are_the_registry():
    # The lab controllers (issue 12) are compared on the lab presets, not in Table 2.
    # The comparative study's plain-Python controllers (issue 23) run in `heli3dof study`.
    lab = {"adaptive-lab", "adaptive-lab-quanser", "lqr-kalman"}
    study = {"backstepping", "nmpc", "rbf-adaptive"}
    assert set(DEFAULT_CONTROLLERS) == set(CONTROLLERS) - lab - study
    assert DEFAULT_CONTROLLERS[0] == "adaptive"


def test_run_comparison_rows_follow_the_columns(comparison):
    rows = comparison.rows
    assert len(rows) == 6
    assert [(r["scenario"], r["controller"]) for r in rows] == [
        (s, c) for s in ("nominal", "sine") for c in NAMES
    ]
    for row in rows:
        assert list(row) == list(COLUMNS)
        assert row["success"] is True and row["message"] == "completed"
        assert row["sigma_e_eps_psi"] == row["sigma_e_eps"] + row["sigma_e_psi"]
        parts = row["sigma_e_eps"] + row["sigma_e_psi"] + row["sigma_e_theta"]
        assert row["sigma_e"] == pytest.approx(parts, rel=1e-14)
        assert row["sigma_c"] == pytest.approx(
            row["sigma_c_v1"] + row["sigma_c_v2"] + row["sigma_c_u2"], rel=1e-14
        )
        assert 0.0 <= row["saturation_fraction"] <= 1.0
        ideal_only = ("sigma_e_ideal", "degradation", "t_fail")  # NaN: ideal scenarios, kept
        assert all(math.isfinite(row[k]) for k in COLUMNS[5:] if k not in ideal_only)
        assert all(math.isnan(row[k]) for k in ideal_only)


def test_rows_are_the_metrics_of_the_stored_runs(comparison):
    scenarios = {s.name: s for s in short_scenarios()}
    assert list(comparison.results) == [(r["scenario"], r["controller"]) for r in comparison.rows]
    for row in comparison.rows:
        result = comparison.results[(row["scenario"], row["controller"])]
        assert result.info.controller_name == row["controller"]
        assert result.t[-1] == pytest.approx(SHORT)
        m = result.metrics(scenarios[row["scenario"]].events())
        for key in COLUMNS[5:]:
            if key not in ("sigma_e_eps_psi", "sigma_e_ideal", "degradation", "t_fail"):
                assert row[key] == m[key], key
    # LQR has no θ*: its pitch error is identically zero, so σ_e is its roll + yaw part.
    for row in comparison.rows:
        if row["controller"] == "lqr":
            assert row["sigma_e_theta"] == 0.0 and row["max_abs_e_theta"] == 0.0
            assert row["sigma_e"] == row["sigma_e_eps_psi"]
    by = comparison.by_scenario()
    assert list(by) == ["nominal", "sine"] and all(list(v) == list(NAMES) for v in by.values())


def test_write_comparison_files(comparison, tmp_path):
    paths = write_comparison(comparison, tmp_path / "out")
    out = tmp_path / "out"
    assert [p.name for p in paths] == [
        "compare.csv", "compare.md", "compare_nominal.png", "compare_sine.png",
    ]  # fmt: skip
    table = pd.read_csv(out / "compare.csv")
    assert len(table) == 6 and list(table.columns) == list(COLUMNS)
    for row, (_, read) in zip(comparison.rows, table.iterrows(), strict=True):
        assert read["scenario"] == row["scenario"] and read["controller"] == row["controller"]
        assert bool(read["success"]) is row["success"]
        for key in COLUMNS[5:]:
            assert read[key] == pytest.approx(row[key], rel=1e-12, abs=1e-300, nan_ok=True), key
    md = (out / "compare.md").read_text().splitlines()
    assert len(md) == 2 + 6 and md[0].startswith("| scenario | controller |")
    for line, row in zip(md[2:], comparison.rows, strict=True):
        cells = [c.strip() for c in line.strip("|").split("|")]
        assert cells[:3] == [row["scenario"], row["controller"], "yes"]
        assert float(cells[3]) == pytest.approx(row["sigma_e"], rel=1e-3)
    for name in ("compare_nominal.png", "compare_sine.png"):
        data = (out / name).read_bytes()
        assert data.startswith(PNG_MAGIC) and len(data) > 10_000
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # no temporary files left


def test_lost_runs_never_rank_ahead_and_their_sigma_is_partial():
    # Issue 26: on the disturbance preset the paper's controller and its robust variant lose
    # control; σ_e over the seconds before a loss is lower than PID's whole-run σ_e, so a
    # table in run order listed the losses as the best. Kept runs come first; a lost run's
    # σ_e is marked partial with the time of the loss.
    names = ("adaptive", "adaptive-robust", "pid")
    rows = run_comparison([PRESETS["disturbances"]], names).rows
    kept = [r["success"] for r in rows]
    assert kept == sorted(kept, reverse=True) and True in kept and False in kept
    assert {r["controller"] for r in rows} == set(names)
    lines = table_markdown(rows).splitlines()[2:]
    for row, line in zip(rows, lines, strict=True):
        sigma = line.strip("|").split("|")[3].strip()
        if row["success"]:
            assert math.isnan(row["t_fail"]) and "partial" not in sigma
        else:
            assert 0 < row["t_fail"] < PRESETS["disturbances"].duration
            assert sigma.endswith(f"(partial: lost at {row['t_fail']:.3g} s)")


def test_write_comparison_without_figures(comparison, tmp_path):
    paths = write_comparison(comparison, tmp_path, figures=False)
    assert sorted(p.name for p in paths) == ["compare.csv", "compare.md"]
    assert not list(tmp_path.glob("*.png"))


def test_markdown_reports_a_lost_run():
    # The SMC sign law loses the half-mass helicopter at t = 4.15 s (measured: its pitch
    # error passes π/2, then the pitch angle itself leaves its bound at 4.22 s).
    run = dataclasses.replace(PRESETS["mass-half"], duration=6.0)
    c = run_comparison([run], ("smc",))
    (row,) = c.rows
    assert row["success"] is False and "at t = 4.15" in row["message"]
    text = "| no: pitch tracking error exceeded 1.57 rad at t = 4.15 s |"
    assert text in compare.table_markdown(c.rows)


# ---------------------------------------------------------------- CLI


def short_files(tmp_path):
    files = []
    for base in ("nominal", "sine"):
        path = tmp_path / f"{base}.toml"
        path.write_text(f'base = "{base}"\nduration = {SHORT}\n')
        files.append(str(path))
    return files


def test_cli_compare_json(tmp_path, capsys, comparison):
    out = tmp_path / "cmp"
    argv = ["compare", *short_files(tmp_path), "--controllers", "adaptive, pid,lqr"]
    assert main([*argv, "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    rows = summary["rows"]
    assert len(rows) == 6
    assert [(r["scenario"], r["controller"]) for r in rows] == [
        (s, c) for s in ("nominal", "sine") for c in NAMES
    ]
    assert all(list(r) == list(COLUMNS) for r in rows)
    # Same scenarios (files with base = preset) and controllers as the library call: same rows.
    for got, expected in zip(rows, comparison.rows, strict=True):
        assert got == jsonable(expected)  # NaN (no ideal twin) is null in JSON
    expected_files = ["compare.csv", "compare.md", "compare_nominal.png", "compare_sine.png"]
    assert summary["files"] == [str(out / f) for f in expected_files]
    for f in summary["files"]:
        assert (out / f.rsplit("/", 1)[-1]).stat().st_size > 0
    assert len(pd.read_csv(out / "compare.csv")) == 6


def test_cli_compare_prints_the_markdown_table(tmp_path, capsys):
    files = short_files(tmp_path)[:1]
    assert main(["compare", *files, "--controllers", "lqr"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 3 and lines[2].startswith("| nominal | lqr | yes |")


@pytest.mark.parametrize("controllers", ["adaptive,bogus", ","])
def test_cli_compare_unknown_controller_is_a_one_line_error(controllers, capsys):
    assert main(["compare", "nominal", "--controllers", controllers]) == 2
    done = capsys.readouterr()
    assert done.out == ""
    lines = done.err.strip().splitlines()
    assert len(lines) == 1
    assert lines[0].startswith("heli3dof: error: unknown controller(s)")
    if "bogus" in controllers:
        assert "'bogus'" in lines[0]
    for name in CONTROLLERS:
        assert f"'{name}'" in lines[0]


def test_cli_compare_unknown_scenario_is_a_one_line_error(capsys):
    assert main(["compare", "no-such-preset", "--controllers", "pid"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "'no-such-preset'" in err[0] and "nominal" in err[0]


def test_realistic_scenarios_are_measured_against_their_ideal_twin():
    """On a scenario with plant extensions or sensor effects, each row also carries σ_e of the
    same run on the ideal plant with full-state feedback, and their ratio."""
    realistic = dataclasses.replace(PRESETS["realistic"], duration=SHORT)
    rows = run_comparison([realistic], ("lqr",)).rows
    ideal = dataclasses.replace(realistic, extensions=PlantExtensions(), sensors=Sensors())
    ideal = dataclasses.replace(ideal, controller=make_controller("lqr"))
    expected = ideal.run().metrics(ideal.events())["sigma_e"]
    assert rows[0]["sigma_e_ideal"] == expected
    assert rows[0]["degradation"] == rows[0]["sigma_e"] / expected
    assert rows[0]["sigma_e"] != expected  # the realistic plant does change the run
    assert "σ_e / ideal" in table_markdown(rows)


def test_compare_runs_the_scenario_files_controller_as_configured(tmp_path):
    # A file that configures its PID: compare must run those gains (as `heli3dof run` does)
    # and say so, and the registry defaults for every other controller.
    path = tmp_path / "tuned.toml"
    path.write_text(
        'base = "nominal"\nduration = 5.0\n[controller]\nname = "pid"\nkp = [900.0, 15.0, 80.0]\n'
    )
    scenario = load(path)
    alone = scenario.run().metrics(scenario.events())["sigma_e"]
    rows = {r["controller"]: r for r in run_comparison([scenario], ("pid", "adaptive")).rows}
    assert rows["pid"]["gains"] == "scenario" and rows["pid"]["sigma_e"] == alone
    assert rows["adaptive"]["gains"] == "defaults"
    defaults = dataclasses.replace(scenario, controller=make_controller("pid")).run()
    assert defaults.metrics(scenario.events())["sigma_e"] != alone  # the gains matter here
    assert "| pid (scenario) |" in compare.table_markdown(list(rows.values()))
