"""The benchmark scripts still run and their cross-checks hold (tiny sizes; nothing is timed)."""

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import pytest

from heli3dof.scenario import PRESETS

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"


def script_module(name):
    spec = importlib.util.spec_from_file_location(name, BENCH / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def run_json(script, *args):
    out = subprocess.run([sys.executable, str(BENCH / script), *args, "--json"],
                         capture_output=True, text=True, timeout=600)  # fmt: skip
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout)


@pytest.mark.slow
def test_bench_engine_paths_agree():
    d = run_json("bench_engine.py", "--no-cold", "--no-reference", "--repeat", "1",
                 "--batch", "4", "--batch-repeat", "1")  # fmt: skip
    assert d["engine"]["paths_identical"] is True
    assert d["batch"]["matches_single_runs"] is True and d["batch"]["succeeded"] == 4
    # the figures are of the run the test knows: 20 s at 100 Hz, 10 RK4 substeps per sample
    nominal = PRESETS["nominal"]
    n = round(nominal.duration * nominal.fs) + 1
    assert d["engine"]["samples"] == n and d["engine"]["rk4_steps"] == (n - 1) * nominal.substeps
    # the ratios and targets follow from the times the script measured, recomputed here
    b = d["batch"]
    assert b["lanes_over_scalar"] == pytest.approx(b["methods"]["scalar"]["best"] / b["best"])
    assert b["runs_per_s"] == pytest.approx(b["N"] / b["best"])
    warm = next(t for t in d["targets"] if t["name"].startswith("warm 20 s nominal run"))
    best_ms = d["engine"]["run"]["best"] * 1e3
    assert warm["value"].startswith(f"{best_ms:.3f} ms")
    target_ms = script_module("bench_engine").T_TARGET_MS
    assert warm["status"] == ("PASS" if best_ms <= target_ms else "MISS")


@pytest.mark.slow
def test_bench_gym_runs():
    pytest.importorskip("gymnasium")
    d = run_json("bench_gym.py", "--envs", "4", "--steps", "5", "--repeat", "1")
    rates = d["steps_per_s"]
    assert set(rates) >= {"vector", "sync", "single"} and min(rates.values()) > 0
    assert d["ratio_vector_sync"] == rates["vector"] / rates["sync"]


@pytest.mark.slow
def test_bench_animation_runs():
    d = run_json("bench_animation.py", "--duration", "1", "--peer-duration", "0.5")
    assert d["ours"]["frames"] == 11 and d["matplotlib"]["frames"] == 6
    assert d["ratio_cpu_per_frame"] > 0 and d["ours"]["bytes"] > 1000
