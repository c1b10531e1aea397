"""Sweeps: spec validation, reproducible rows, backends, resume, faults, maps, export."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest

from heli3dof.cli import main
from heli3dof.controllers import make_controller
from heli3dof.errors import ConfigError, Heli3dofError
from heli3dof.scenario import PRESETS, load, scenario_document
from heli3dof.scenario import from_dict as scenario_from_dict
from heli3dof.sweep import run_sweep
from heli3dof.sweep.chunk import run_chunk
from heli3dof.sweep.sampling import draws, run_scenario
from heli3dof.sweep.spec import from_dict
from heli3dof.sweep.store import MANIFEST, read_rows

pa = pytest.importorskip("pyarrow")

# Short runs: 2 s of the nominal preset, two controllers, plant / x0 / reference / gains swept.
MC = {
    "name": "mc",
    "scenario": {"base": "nominal", "duration": 2.0},
    "controllers": ["adaptive", "pid"],
    "runs": 24,
    "seed": 11,
    "chunk_size": 10,
    "vary": {
        "plant.mass_factor": {"log-uniform": [0.5, 2.0]},
        "plant.L_a": {"percent": 10},
        "x0.eps": {"uniform": [-0.3, 0.3]},
        "x0[2]": {"normal": [0.0, 0.2]},
        "reference.eps[0].levels[0]": {"uniform": [0.1, 0.3]},
    },
}
GRID = {
    "name": "grid",
    "scenario": {"base": "disturbances", "duration": 2.0},
    "controllers": ["adaptive-robust"],
    "runs": 2,
    "seed": 5,
    "grid": {
        "plant.mass_factor": {"linspace": [0.5, 2.0, 4]},
        "controller.K[0]": {"values": [10.0, 30.0]},
    },
    "vary": {"x0.eps": {"uniform": [-0.05, 0.05]}},
}


def spec_of(doc=MC, **changes):
    return from_dict({**doc, **changes})


def table(out):
    return read_rows(out).to_pandas()


# ---------------------------------------------------------------- spec validation


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"runz": 3}, r"unknown key\(s\) \['runz'\] in the sweep file; valid: \[.*'runs'"),
        ({"controllers": ["adaptive", "pdi"]}, r"unknown controller\(s\) \['pdi'\]; valid"),
        ({"vary": {"plant.Mh": {"uniform": [1, 2]}}}, r"unknown field 'Mh' of plant; valid: \["),
        ({"vary": {"plant.M_h": {"uniform": [2, 1]}}}, r"needs low < high"),
        ({"vary": {"plant.M_h": {"uniform": [-1, 1]}}}, r"'plant.M_h' = -1.0.*must be > 0"),
        ({"vary": {"plant.M_h": {"gauss": [1, 1]}}}, r"one of \['uniform', 'normal'"),
        ({"vary": {"plant.M_h": {"values": [1, 2]}}}, r"grids go in \[grid\]"),
        ({"vary": {"controller.K": {"uniform": [1, 2]}}}, r"is a list.*controller.K\[0\]"),
        ({"vary": {"controller.K[0]": {"uniform": [1, 2]}}}, r"unknown field 'K'.*'pid'"),
        ({"vary": {"x0[6]": {"uniform": [0, 1]}}}, r"index 6 out of range for x0 \(6 items\)"),
        ({"vary": {"duration": {"uniform": [1, 2]}}}, r"unknown root 'duration'; valid"),
        ({"vary": {"disturbances.jumps[0].axis": {"uniform": [0, 1]}}}, r"out of range"),
        ({"vary": {"x0.eps": {"uniform": [0, 1]}, "x0[0]": {"normal": [0, 1]}}}, r"same number"),
        ({"vary": {"x0.eps": {"log-uniform": [0, 1]}}}, r"0 < low < high"),
        ({"vary": {}}, r"at least one variable"),
        ({"seed": -1}, r"seed must be an integer >= 0"),
        ({"runs": 0}, r"runs must be an integer >= 1"),
        ({"base": "nominal"}, r"either base .* or a \[scenario\] table, not both"),
        ({"scenario": {"base": "nominal", "duraton": 2}}, r"\[scenario\]: unknown key"),
    ],
)
def test_bad_specs_name_the_key_and_what_is_valid(change, match):
    with pytest.raises(ConfigError, match=match):
        spec_of(**change)


def test_required_keys_and_grid_rules():
    doc = {k: v for k, v in MC.items() if k != "seed"}
    with pytest.raises(ConfigError, match="seed .* is required"):
        from_dict(doc)
    with pytest.raises(ConfigError, match=r"runs .* is required without a \[grid\]"):
        from_dict({k: v for k, v in MC.items() if k != "runs"})
    with pytest.raises(ConfigError, match=r"\[start, stop, count\]"):
        spec_of(GRID, grid={"plant.M_h": {"linspace": [1, 2]}})
    with pytest.raises(ConfigError, match="map must list one or two"):
        spec_of(GRID, map=["x0.eps"])
    spec = spec_of(GRID)
    assert spec.points == 8 and spec.total_runs == 16
    assert spec.map_axes == ("plant.mass_factor", "controller.K[0]")


# ---------------------------------------------------------------- reproducibility


def test_run_values_depend_only_on_seed_and_index():
    spec = spec_of()
    a = draws(spec, np.arange(24))
    b = draws(spec.with_runs(1000), np.arange(24))  # more runs: the first 24 are unchanged
    c = draws(spec, [17, 3])  # any subset, any order
    np.testing.assert_array_equal(a.uniforms, b.uniforms)
    np.testing.assert_array_equal(a.seed, b.seed)
    np.testing.assert_array_equal(c.uniforms, a.uniforms[[17, 3]])
    g = spec_of(GRID)  # grids too: run i is point i % 8, draw i // 8, whatever the runs
    np.testing.assert_array_equal(draws(g, np.arange(16)).uniforms,
                                  draws(g.with_runs(50), np.arange(16)).uniforms)  # fmt: skip
    assert draws(g, [13]).point[0] == 5 and draws(g, [13]).draw[0] == 1
    d = draws(spec_of(seed=12), np.arange(24))
    assert not np.any(d.uniforms == a.uniforms)
    assert np.all((a.uniforms > 0) & (a.uniforms < 1))
    assert len(set(a.seed.tolist())) == 24 and a.seed.min() >= 0


def test_chunking_does_not_change_rows():
    spec = spec_of()
    whole = run_chunk(spec, 0, 24)
    parts = [run_chunk(spec, a, b) for a, b in ((0, 7), (7, 8), (8, 24))]
    for key, value in whole.items():
        joined = np.concatenate([p[key] for p in parts])
        np.testing.assert_array_equal(joined, value, err_msg=key)
    again = run_chunk(spec, 0, 24, parallel=False)  # the serial engine of the Dask tasks
    for key, value in whole.items():
        np.testing.assert_array_equal(again[key], value, err_msg=key)


def test_per_run_tables_are_split_into_engine_calls_with_the_same_rows(monkeypatch):
    import heli3dof.sweep.chunk as chunk

    spec = spec_of()  # the reference is swept: one table per run
    whole = run_chunk(spec, 0, 9)
    monkeypatch.setattr(chunk, "TABLE_BUDGET", 2 * 201 * 6 * 8)  # two runs of 2 s per call
    assert chunk._batch_size(spec) == 2
    assert len(chunk.prepare_chunk(spec, 0, 9).batches) == 10  # 5 per controller
    split = run_chunk(spec, 0, 9)
    for key, value in whole.items():
        np.testing.assert_array_equal(split[key], value, err_msg=key)


def test_sweep_rows_are_complete_and_independent_of_chunk_size(tmp_path):
    a = run_sweep(spec_of(), tmp_path / "a", progress=None, figures=False)
    run_sweep(spec_of(chunk_size=24), tmp_path / "b", progress=None, figures=False)
    ta, tb = table(tmp_path / "a"), table(tmp_path / "b")
    assert len(list((tmp_path / "a" / "runs").glob("part-*.parquet"))) == 3
    assert ta.equals(tb)
    assert a.rows == len(ta) == 48
    assert list(ta["run"]) == [i for i in range(24) for _ in range(2)]
    assert list(ta["controller"][:4]) == ["adaptive", "pid", "adaptive", "pid"]
    # Both controllers meet the same draws; the relative L_a stays within ±10 %.
    for path in MC["vary"]:
        np.testing.assert_array_equal(ta[path][::2].to_numpy(), ta[path][1::2].to_numpy())
    assert ta["plant.L_a"].between(0.66 * 0.9, 0.66 * 1.1).all()
    sigma_e = ta[["sigma_e_eps", "sigma_e_psi", "sigma_e_theta"]].sum(axis=1)
    np.testing.assert_allclose(ta["sigma_e"], sigma_e, rtol=1e-15)


def test_lost_control_and_invalid_samples_are_rows_not_crashes(tmp_path):
    # Initial roll errors up to 1.5 rad lose control; L_a ~ N(0.66, 0.5) is sometimes < 0.
    spec = spec_of(
        vary={"x0.eps": {"uniform": [-1.5, 1.5]}, "plant.L_a": {"normal": [0.66, 0.5]}}, runs=30
    )
    out = run_sweep(spec, tmp_path, progress=None, figures=False)
    rows = table(tmp_path)
    invalid = rows["message"].str.startswith("invalid sample")
    lost = rows["message"].str.contains("left its bound")
    assert invalid.any() and lost.any() and rows["success"].any()
    assert (rows.loc[invalid, "plant.L_a"] <= 0).all()
    assert rows.loc[invalid, "message"].str.contains("'L_a' must be > 0").all()
    assert not rows.loc[invalid | lost, "success"].any()
    assert rows.loc[lost, "t_fail"].between(0, 2).all()
    assert out.failures == int((~rows["success"]).sum())
    summary = {r["controller"]: r for r in out.summary}
    assert summary["pid"]["invalid_samples"] == int((invalid & (rows.controller == "pid")).sum())


# ---------------------------------------------------------------- resume


def test_resume_redoes_missing_and_broken_parts_only(tmp_path):
    spec = spec_of()
    run_sweep(spec, tmp_path / "ref", progress=None, figures=False)
    out = tmp_path / "cut"
    run_sweep(spec, out, progress=None, figures=False)
    parts = sorted((out / "runs").glob("part-*.parquet"))
    kept = parts[0].stat().st_mtime_ns
    parts[1].unlink()  # a chunk never written
    parts[2].write_bytes(parts[2].read_bytes()[:100])  # a damaged part (not from us, but)
    (out / "runs" / ".part-000001.parquet.x1.tmp").write_bytes(b"partial")  # killed mid-write
    with pytest.raises(ConfigError, match="already holds a sweep; pass --resume"):
        run_sweep(spec, out, progress=None, figures=False)
    with pytest.raises(ConfigError, match="cannot resume: the spec differs"):
        run_sweep(spec.with_runs(25), out, resume=True, progress=None)
    done = run_sweep(spec, out, resume=True, progress=None, figures=False)
    assert done.computed_chunks == 2
    assert parts[0].stat().st_mtime_ns == kept
    assert not list((out / "runs").glob(".*"))
    assert table(out).equals(table(tmp_path / "ref"))
    again = run_sweep(spec, out, resume=True, progress=None, figures=False)  # complete already
    assert again.computed_chunks == 0 and table(out).equals(table(tmp_path / "ref"))
    summary = (out / "summary.md").read_text()
    assert (
        "no run computed (the sweep was already complete)" in summary and " 0 runs/s" not in summary
    )


@pytest.mark.slow
def test_killed_sweep_resumes_with_every_run_once(tmp_path):
    doc = {**MC, "scenario": {"base": "nominal", "duration": 20.0}, "controllers": ["pid"]}
    doc = {**doc, "runs": 480, "chunk_size": 40}
    spec_file = tmp_path / "spec.toml"
    import tomli_w

    spec_file.write_text(tomli_w.dumps(doc))
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "heli3dof.cli", "sweep", str(spec_file), "--out", str(out)],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    deadline = time.time() + 120
    while not list((out / "runs").glob("part-*.parquet")) and time.time() < deadline:
        time.sleep(0.005)
    proc.send_signal(signal.SIGKILL)
    assert proc.wait() == -signal.SIGKILL
    written = len(list((out / "runs").glob("part-*.parquet")))
    assert 1 <= written < 12  # killed mid-sweep
    assert main(["sweep", str(spec_file), "--out", str(out), "--resume", "--quiet"]) == 0
    rows = table(out)
    assert sorted(rows["run"]) == list(range(480))
    fresh = run_chunk(load_spec(spec_file), 0, 480)
    np.testing.assert_array_equal(rows["sigma_e"].to_numpy(), fresh["sigma_e"])


def load_spec(path):
    from heli3dof.sweep.spec import load as load_sweep

    return load_sweep(path)


# ---------------------------------------------------------------- Dask


@pytest.fixture(scope="module")
def dask_client():
    distributed = pytest.importorskip("distributed")
    from heli3dof.sweep.backends import dask_client as make

    client, cluster = make("local", 2)
    yield client
    client.close()
    cluster.close()
    del distributed


@pytest.mark.slow
def test_dask_gives_the_local_rows_bit_for_bit(tmp_path, dask_client):
    spec = spec_of(chunk_size=5)
    run_sweep(spec, tmp_path / "local", progress=None, figures=False)
    address = dask_client.scheduler.address  # the --dask tcp://host:port path
    assert address.startswith("tcp://127.0.0.1:")
    run_sweep(spec, tmp_path / "dask", dask=address, progress=None, figures=False)
    assert table(tmp_path / "dask").equals(table(tmp_path / "local"))


class _KillWorkerOnFirstPart:
    """A progress stream that, when the first part is written, kills a Dask worker process
    that is running a task (and records that task's key)."""

    def __init__(self, client):
        self.client, self.killed, self.lost = client, None, []

    def write(self, text):
        if self.killed is None:
            pids = self.client.run(os.getpid)
            busy = {a: keys for a, keys in self.client.processing().items() if keys}
            address = sorted(busy)[0] if busy else sorted(pids)[0]
            self.killed, self.lost = pids[address], list(busy.get(address, []))
            os.kill(self.killed, signal.SIGKILL)

    def flush(self):
        pass


@pytest.mark.slow
def test_a_worker_killed_mid_sweep_loses_no_run(tmp_path, dask_client):
    # Tasks of ~0.3 s (100 runs of 20 s), so that the kill lands while a chunk is computed.
    doc = {**MC, "scenario": {"base": "nominal", "duration": 20.0}, "controllers": ["pid"]}
    spec = spec_of(doc, runs=800, chunk_size=100)
    killer = _KillWorkerOnFirstPart(dask_client)
    run_sweep(spec, tmp_path / "dask", client=dask_client, progress=killer, figures=False)
    assert killer.killed is not None and killer.lost  # it had a chunk in hand
    dask_client.wait_for_workers(2, timeout=60)
    assert killer.killed not in dask_client.run(os.getpid).values()  # it was restarted
    rows = table(tmp_path / "dask")
    assert len(rows) == 800 and sorted(rows["run"]) == list(range(800))
    local = run_chunk(spec, 0, 800)
    np.testing.assert_array_equal(rows["sigma_e"].to_numpy(), local["sigma_e"])


def test_missing_extras_are_clear_errors(monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed fails
    with pytest.raises(Heli3dofError, match=r"pip install 'heli3dof\[dask\]'"):
        run_sweep(spec_of(), tmp_path / "a", dask="local", progress=None)
    assert not (tmp_path / "a").exists()
    monkeypatch.setitem(sys.modules, "pyarrow", None)
    with pytest.raises(Heli3dofError, match=r"Parquet: pip install 'heli3dof\[sweep\]'"):
        run_sweep(spec_of(), tmp_path / "b", progress=None)
    assert not (tmp_path / "b").exists()  # refused before anything is written
    monkeypatch.setitem(sys.modules, "tomli_w", None)
    with pytest.raises(Heli3dofError, match=r"tomli-w: pip install 'heli3dof\[sweep\]'"):
        scenario_toml_of(spec_of(), 0)


# ---------------------------------------------------------------- grids, figures, export


def test_grid_sweep_rows_hold_the_grid_and_the_map_is_drawn(tmp_path):
    out = run_sweep(spec_of(GRID), tmp_path, progress=None)
    rows = table(tmp_path)
    assert len(rows) == 16
    combos = rows.groupby(["plant.mass_factor", "controller.K[0]"]).size()
    assert list(combos.index.levels[0]) == [0.5, 1.0, 1.5, 2.0]
    assert list(combos.index.levels[1]) == [10.0, 30.0]
    assert (combos == 2).all()  # two draws per point ...
    assert rows.groupby("draw")["x0.eps"].nunique().eq(1).all()  # ... the same at every point
    names = {p.name for p in out.files}
    assert {"map_success.png", "map_sigma_e.png", "hist_sigma.png", "summary.md"} <= names
    assert (tmp_path / "map_success.png").stat().st_size > 10_000
    md = (tmp_path / "summary.md").read_text()
    assert "| adaptive-robust | 16 |" in md and "map_success.png" in md
    manifest = json.loads((tmp_path / MANIFEST).read_text())
    assert manifest["runs"] == 16 and manifest["grid_points"] == 8


def test_exported_run_reproduces_its_row(tmp_path, capsys):
    spec = spec_of(GRID)
    run_sweep(spec, tmp_path / "out", progress=None, figures=False)
    rows = table(tmp_path / "out")
    row = rows.iloc[11]
    spec_file = tmp_path / "grid.toml"
    import tomli_w

    spec_file.write_text(tomli_w.dumps(GRID))
    run_file = tmp_path / "run.toml"
    args = ["sweep", str(spec_file), "--export-run", str(row["run"]), "--out", str(run_file)]
    assert main([*args, "--controller", "adaptive-robust"]) == 0
    capsys.readouterr()
    scenario = load(run_file)
    assert scenario.seed == row["seed"] and scenario.plant.M_h == pytest.approx(
        1.42 * row["plant.mass_factor"], rel=1e-15
    )
    assert scenario.controller.K[0] == row["controller.K[0]"]
    assert main(["run", str(run_file), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["sigma_e"] == row["sigma_e"] and summary["success"] == row["success"]
    rerun = run_scenario(spec, int(row["run"]), "adaptive-robust")
    assert dataclasses.replace(rerun, figure="") == scenario


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_every_preset_and_controller_exports_and_reads_back(name):
    import tomli_w

    for controller in ("adaptive", "adaptive-robust", "pid", "smc-boundary", "lqr"):
        s = dataclasses.replace(PRESETS[name], controller=make_controller(controller))
        text = tomli_w.dumps(scenario_document(s))
        back = scenario_from_dict(tomllib.loads(text))
        assert dataclasses.replace(back, figure=s.figure) == s, (name, controller)


def test_cli_errors_are_one_line_with_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(
        'base = "nominal"\nseed = 1\nruns = 2\n[vary]\n"plant.Mh" = { uniform = [1, 2] }\n'
    )
    assert main(["sweep", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "unknown field 'Mh' of plant; valid:" in err
    assert main(["sweep", str(tmp_path / "nope.toml")]) == 2
    assert main(["sweep", str(bad), "--export-run", "0", "--controller", "pid"]) == 2


def test_cli_sweep_prints_progress_and_summary(tmp_path, capsys):
    import tomli_w

    spec_file = tmp_path / "mc.toml"
    spec_file.write_text(tomli_w.dumps({**MC, "runs": 8}))
    assert main(["sweep", str(spec_file), "--out", str(tmp_path / "o"), "--workers", "1"]) == 0
    captured = capsys.readouterr()
    assert "sweep: 16/16 runs (100 %)" in captured.err and "runs/s" in captured.err
    assert "ETA" in captured.err and "failures" in captured.err
    assert "adaptive:" in captured.out and "pid:" in captured.out
    assert Path(tmp_path / "o" / "spec.toml").read_text() == spec_file.read_text()
    assert {"map_success.png", "hist_sigma.png"} & {f.name for f in (tmp_path / "o").iterdir()}


def test_cli_sweep_without_figures_writes_the_rows_and_summary_only(tmp_path, capsys):
    spec = write_spec(tmp_path)
    assert main(["sweep", str(spec), "--out", str(tmp_path / "o"), "--quiet", "--no-figures"]) == 0
    assert not list((tmp_path / "o").glob("*.png")) and ".png" not in capsys.readouterr().out
    assert (tmp_path / "o" / "summary.md").exists() and list((tmp_path / "o" / "runs").iterdir())
    assert main(["sweep", str(spec), "-e", "0", "--no-figures"]) == 2
    assert "--no-figures go(es) with a sweep run" in capsys.readouterr().err


def test_run_seeds_drive_the_sensor_noise_and_export_keeps_them(tmp_path, capsys):
    doc = {
        "name": "noisy", "scenario": {"base": "realistic", "duration": 1.0},
        "controllers": ["adaptive-robust"], "runs": 4, "seed": 3,
        "grid": {"plant.mass_factor": {"values": [1.0]}},
    }  # fmt: skip
    spec = spec_of(doc)  # four draws of one grid point: the same run but for the seed
    rows = run_chunk(spec, 0, 4)
    assert len(set(rows["seed"].tolist())) == 4
    assert len(set(rows["sigma_e"].tolist())) == 4  # the seeds draw different sensor noise
    run_file = tmp_path / "run.toml"
    run_file.write_text(scenario_toml_of(spec, 2))
    assert main(["run", str(run_file), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["sigma_e"] == rows["sigma_e"][2]


def test_swept_sensors_count_their_noise_tables_in_the_budget(monkeypatch):
    import heli3dof.sweep.chunk as chunk

    doc = {
        "name": "n", "scenario": {"base": "nominal", "duration": 2.0}, "controllers": ["pid"],
        "runs": 4, "seed": 1, "vary": {"sensors.noise_std[0]": {"uniform": [0.0, 1e-3]}},
    }  # fmt: skip
    monkeypatch.setattr(chunk, "TABLE_BUDGET", 2 * 201 * 3 * 8)  # two noise tables per call
    assert chunk._batch_size(spec_of(doc)) == 2  # the base scenario itself has no noise


def test_bad_workers_are_refused_before_anything_is_written(tmp_path):
    out = tmp_path / "o"
    for workers in (0, 99):
        with pytest.raises(ConfigError, match="--workers must be"):
            run_sweep(spec_of(), out, workers=workers, progress=None, figures=False)
        assert not out.exists()


def test_sensor_settings_can_be_swept():
    """A grid over encoder counts (drawn as floats, accepted when integral) and the rate
    filter's bandwidth: each row is the exported single run, bit for bit."""
    doc = {
        "name": "sensors", "scenario": {"base": "realistic", "duration": 1.0},
        "controllers": ["lqr"], "runs": 1, "seed": 5,
        "grid": {"sensors.counts_per_rev[0]": {"values": [1024, 4096]},
                 "sensors.bandwidth": {"values": [20.0, 40.0]}},
    }  # fmt: skip
    spec = spec_of(doc)
    rows = run_chunk(spec, 0, 4)
    pairs = zip(rows["sensors.counts_per_rev[0]"], rows["sensors.bandwidth"], strict=True)
    assert sorted(pairs) == [(1024, 20.0), (1024, 40.0), (4096, 20.0), (4096, 40.0)]
    assert len(set(rows["sigma_e"].tolist())) == 4
    for i in range(4):
        scenario = run_scenario(spec, i, "lqr")
        assert scenario.sensors.counts_per_rev[0] == rows["sensors.counts_per_rev[0]"][i]
        assert scenario.run().metrics()["sigma_e"] == rows["sigma_e"][i]


def scenario_toml_of(spec, run):
    from heli3dof.scenario import scenario_toml

    return scenario_toml(run_scenario(spec, run, spec.controllers[0]))


# ---------------------------------------------------------------- the output folder


def write_spec(tmp_path, **changes):
    import tomli_w

    path = tmp_path / "spec.toml"
    path.write_text(tomli_w.dumps({**MC, **changes}))
    return path


def test_a_folder_with_other_files_is_refused_and_kept(tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "summary.md").write_text("my notes")
    assert main(["sweep", str(write_spec(tmp_path)), "--out", str(out), "--quiet"]) == 2
    assert (out / "summary.md").read_text() == "my notes"
    assert sorted(p.name for p in out.iterdir()) == ["summary.md"]


@pytest.mark.parametrize("make", [False, True])
def test_resume_with_nothing_to_resume_says_so(tmp_path, capsys, make):
    out = tmp_path / "empty"
    if make:
        out.mkdir()
    spec = write_spec(tmp_path)
    assert main(["sweep", str(spec), "--out", str(out), "--resume", "--quiet"]) == 2
    assert "nothing to resume in" in capsys.readouterr().err
    assert out.exists() == make and (not make or not any(out.iterdir()))


def test_a_sweep_that_fails_at_start_up_leaves_nothing_behind(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr("heli3dof.sweep.backends.CONNECT_TIMEOUT", "1s")
    out = tmp_path / "out"
    spec = write_spec(tmp_path)
    # No scheduler listens there: the Dask backend fails after the folder was set up.
    assert main(["sweep", str(spec), "--out", str(out), "--dask", "tcp://127.0.0.1:9",
                 "--quiet"]) == 2  # fmt: skip
    assert "cannot reach the Dask scheduler" in capsys.readouterr().err
    assert not out.exists()
    assert main(["sweep", str(spec), "--out", str(out), "--quiet", "--no-figures"]) == 0  # free


def test_a_stale_lock_is_taken_over_and_released(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True).stdout.strip()  # fmt: skip
    (out / ".lock").write_text(f"{dead} {socket.gethostname()}")
    spec = write_spec(tmp_path)
    assert main(["sweep", str(spec), "--out", str(out), "--quiet", "--resume"]) == 2  # no sweep
    (out / ".lock").unlink()
    assert main(["sweep", str(spec), "--out", str(out), "--quiet", "--no-figures"]) == 0
    (out / ".lock").write_text(f"{dead} {socket.gethostname()}")
    assert main(["sweep", str(spec), "--out", str(out), "--quiet", "--resume", "--no-figures"]) == 0
    assert not (out / ".lock").exists()


def _start(spec, out):
    proc = subprocess.Popen(
        [sys.executable, "-m", "heli3dof.cli", "sweep", str(spec), "--out", str(out)],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    deadline = time.time() + 120
    while not list((out / "runs").glob("part-*.parquet")) and time.time() < deadline:
        time.sleep(0.005)
    return proc


LONG = {"scenario": {"base": "nominal", "duration": 20.0}, "controllers": ["pid"],
        "runs": 480, "chunk_size": 40}  # fmt: skip


@pytest.mark.slow
def test_two_sweeps_on_one_folder_the_second_is_refused(tmp_path, capsys):
    spec, out = write_spec(tmp_path, **LONG), tmp_path / "out"
    first = _start(spec, out)
    try:
        assert main(["sweep", str(spec), "--out", str(out), "--resume", "--quiet"]) == 2
        assert "is in use by another sweep (pid" in capsys.readouterr().err
    finally:
        first.kill()
        first.wait()


@pytest.mark.slow
def test_ctrl_c_stops_cleanly_and_resume_completes_every_run_once(tmp_path):
    spec, out = write_spec(tmp_path, **LONG), tmp_path / "out"
    proc = _start(spec, out)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130 and "interrupted; complete it with --resume" in err
    assert "Traceback" not in err and not (out / ".lock").exists()
    written = sorted((out / "runs").glob("part-*.parquet"))
    assert 1 <= len(written) < 12 and not list((out / "runs").glob(".*.tmp"))
    assert main(["sweep", str(spec), "--out", str(out), "--resume", "--quiet"]) == 0
    rows = table(out)
    assert sorted(rows["run"]) == list(range(480))
    fresh = run_chunk(load_spec(spec), 0, 480)
    np.testing.assert_array_equal(rows["sigma_e"].to_numpy(), fresh["sigma_e"])


def test_summary_counts_lost_runs_apart_from_the_quantiles(tmp_path):
    out = tmp_path / "out"
    spec = write_spec(tmp_path, vary={"plant.mass_factor": {"log-uniform": [0.05, 20.0]}})
    outcome = run_sweep(from_dict(tomllib.loads(spec.read_text())), out, progress=None)
    for row in outcome.summary:
        assert row["successes"] + row["lost_control"] + row["invalid_samples"] == row["runs"]
        assert math.isfinite(row["sigma_e_q50"])
    assert sum(r["lost_control"] for r in outcome.summary) > 0
