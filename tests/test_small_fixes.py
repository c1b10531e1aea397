"""Issue 26's smaller items: the commit of an installed copy, SimResult's repr, an estimates
plot of a controller without estimates."""

import subprocess
import warnings
from pathlib import Path

import matplotlib
import pytest

import heli3dof
from heli3dof.sim.result import _checkout_commit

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
