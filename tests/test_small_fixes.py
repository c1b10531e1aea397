"""Issue 26's smaller items: the commit of an installed copy, SimResult's repr, an estimates
plot of a controller without estimates, warnings at the caller's line, errors naming the file."""

import subprocess
import warnings
from pathlib import Path

import matplotlib
import pytest

import heli3dof
from heli3dof.scenario import load as load_scenario
from heli3dof.sim.result import _checkout_commit
from heli3dof.sweep.spec import load as load_sweep

ROOT = Path(__file__).resolve().parents[1]


def test_commit_of_an_installed_copy_comes_from_the_working_folder(tmp_path):
    if not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True,
                          text=True).stdout.strip()  # fmt: skip
    found = _checkout_commit(ROOT / "docs", None)  # anywhere inside the checkout
    assert found["commit"] == head and isinstance(found["dirty"], bool)
    assert _checkout_commit(tmp_path, None) is None  # not a checkout
    assert _checkout_commit(ROOT, tmp_path) is None  # a package folder elsewhere


def test_simresult_repr_is_one_line_without_arrays():
    result = heli3dof.run("nominal", duration=1.0)
    text = repr(result)
    assert text.startswith("SimResult(scenario='nominal', controller='adaptive', 101 samples")
    assert "kept control" in text and "\n" not in text and len(text) < 600
    assert "array" not in text


def test_estimates_plot_says_when_there_are_none():
    matplotlib.use("Agg")
    result = heli3dof.run("nominal", controller="pid", duration=1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no "no artists with labels" legend warning
        fig = result.plot("estimates")
    texts = [t.get_text() for t in fig.texts]
    assert any("records no parameter estimates" in t for t in texts)
    assert not fig.axes


def test_a_warning_points_at_the_callers_line(tmp_path):
    path = tmp_path / "late.toml"
    path.write_text('base = "disturbances"\nduration = 2.0\n')
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        heli3dof.run(str(path))
    late = [w for w in caught if "it never acts" in str(w.message)]
    assert late and all(w.filename == __file__ for w in late)


def test_a_bad_value_in_a_file_names_the_file(tmp_path):
    scenario = tmp_path / "bad.toml"
    scenario.write_text("duration = -3\n")
    with pytest.raises(heli3dof.ConfigError, match=r"bad\.toml: duration must be > 0"):
        load_scenario(scenario)
    sweep = tmp_path / "badsweep.toml"
    sweep.write_text('base = "nominal"\nruns = 2\n[extra]\n')
    with pytest.raises(heli3dof.ConfigError, match=r"badsweep\.toml: unknown key\(s\) \['extra'\]"):
        load_sweep(sweep)
