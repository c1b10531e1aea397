"""The ``heli3dof`` command: output contracts and one-line errors without tracebacks."""

import json
import os
import subprocess
import sys

import pandas as pd
import pytest

from heli3dof.cli import EXIT_STATUS, LOST_CONTROL, main, parser


def run_cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "heli3dof.cli", *args], capture_output=True, text=True, timeout=300
    )


def test_list_names_every_preset(capsys):
    from heli3dof.scenario import PRESETS

    assert main(["list"]) == 0
    out = capsys.readouterr().out
    for name in PRESETS:
        assert name in out


def test_run_json_has_the_promised_keys(capsys, tmp_path):
    assert main(["run", "sine", "--json", "--out", str(tmp_path)]) == 0
    summary = json.loads(capsys.readouterr().out)
    for key in ("scenario", "controller", "success", "message", "sigma_e", "sigma_c"):
        assert key in summary
    assert summary["scenario"] == "sine"
    assert summary["controller"] == "adaptive"
    parts = summary["sigma_e_axes"]
    assert set(parts) == {"eps", "psi", "theta"}
    assert summary["sigma_e"] == pytest.approx(sum(parts.values()))
    table = pd.read_csv(tmp_path / "sine-adaptive.csv")
    assert len(table) == 4001  # 40 s at 100 Hz, both ends included
    assert table["t"].iloc[-1] == pytest.approx(40.0)
    assert json.loads((tmp_path / "sine-adaptive.json").read_text())["success"] is True


def test_run_scenario_file(tmp_path, capsys):
    spec = tmp_path / "short.toml"
    spec.write_text(
        'base = "nominal"\nname = "short"\nduration = 1.0\n[plant]\nmass_factor = 2.0\n'
    )
    assert main(["run", str(spec), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["scenario"] == "short"
    assert summary["metrics"]["sigma_e"] == summary["sigma_e"]


def test_lost_control_is_reported_not_crashed(capsys, tmp_path):
    # Exit status 3 (documented in --help) tells a script the run lost control; the summary
    # and the files are written all the same.
    assert main(["run", "disturbances", "--json", "--out", str(tmp_path)]) == LOST_CONTROL
    summary = json.loads(capsys.readouterr().out)
    assert all(os.path.exists(f) for f in summary["files"]) and len(summary["files"]) == 2
    assert summary["success"] is False
    assert "at t =" in summary["message"]
    assert summary["t_fail"] > 0


@pytest.mark.slow
@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["run", "no-such-preset"], "unknown scenario preset 'no-such-preset'"),
        (["run", "missing.toml"], "does not exist"),
    ],
)
def test_user_errors_are_one_line_without_traceback(args, needle):
    proc = run_cli(*args)
    assert proc.returncode == 2
    assert needle in proc.stderr
    assert "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


@pytest.mark.slow
def test_bad_key_in_file_names_the_key(tmp_path):
    spec = tmp_path / "bad.toml"
    spec.write_text('base = "nominal"\n[controller]\nK_eps = 3.0\n')
    proc = run_cli("run", str(spec))
    assert proc.returncode == 2
    assert "K_eps" in proc.stderr and "Traceback" not in proc.stderr


@pytest.mark.slow
def test_help_on_every_command():
    commands = ("list", "run", "compare", "sweep", "animate", "reproduce")
    for args in (["--help"], *([c, "--help"] for c in commands)):
        proc = run_cli(*args)
        assert proc.returncode == 0 and "usage: heli3dof" in proc.stdout, args
    assert all(c in run_cli("--help").stdout for c in commands)


def test_exit_statuses_are_documented():
    assert "3 run: the run lost control" in EXIT_STATUS
    assert EXIT_STATUS in " ".join(parser().format_help().split())


def test_example_scenario_file_uses_every_section(capsys):
    from pathlib import Path

    from heli3dof.scenario import load

    path = Path(__file__).parents[1] / "examples" / "scenario.toml"
    s = load(path)
    assert s.name == "example-torque" and s.plant.M_h == 1.6
    assert len(s.disturbances.torques) == len(s.disturbances.offsets) == 1
    assert main(["run", str(path), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["scenario"] == "example-torque"


@pytest.mark.slow
def test_compile_notice_on_a_cold_run_only(tmp_path):
    # A true compile (empty cache) prints the one line; the next process loads the disk cache
    # and prints nothing (numba fires its compile event only for a compile).
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    cmd = [sys.executable, "-m", "heli3dof.cli", "run", "nominal", "--json"]
    notice = "heli3dof: compiling the single-run kernel, once per install (≈"
    for cold in (True, False):
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=env)
        assert proc.returncode == 0, proc.stderr
        assert (notice in proc.stderr) is cold, proc.stderr
        assert proc.stderr.count(notice) <= 1


@pytest.mark.slow
def test_python_dash_m_runs_the_command_line():
    out = subprocess.run([sys.executable, "-m", "heli3dof", "list"], capture_output=True,
                         text=True, check=False)  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert "nominal" in out.stdout
