"""The benchmark scripts still run and their cross-checks hold (tiny sizes; nothing is timed)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"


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
    assert {t["status"] for t in d["targets"]} <= {"PASS", "MISS"}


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
