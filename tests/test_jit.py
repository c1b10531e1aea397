"""The kernel cache: keyed by the contents of the compiled modules only, the same wherever
the package lives, the last few versions kept."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from heli3dof import jit

ROOT = Path(jit.__file__).resolve().parent


def _names(root: Path) -> set[str]:
    return {p.relative_to(root).as_posix() for p in jit.compiled_modules(root)}


def test_compiled_modules_are_the_kernels_and_what_they_import():
    names = _names(ROOT)
    # modules with kernels, and the constants they freeze (layouts, kinds, statuses)
    for kept in ("sim/kernels.py", "sim/lanes.py", "model/plant.py", "vmath.py", "layout.py",
                 "controllers/kinds.py", "sim/status.py", "controllers/adaptive.py"):  # fmt: skip
        assert kept in names
    # nothing downstream of the engine: an edit there must not recompile a kernel
    downstream = ("cli.py", "api.py", "report/write.py", "studies/compare.py", "sweep/runner.py",
            "scenario/files.py", "plots.py", "__init__.py", "analysis/run_metrics.py")  # fmt: skip
    for free in downstream:
        assert free not in names


@pytest.fixture
def tree(tmp_path):
    copy = tmp_path / "heli3dof"
    shutil.copytree(ROOT, copy, ignore=shutil.ignore_patterns("__pycache__"))
    return copy


def test_key_ignores_edits_outside_the_compiled_modules(tree):
    key = jit.cache_key(tree)
    assert jit.cache_key(tree) == key  # deterministic
    (tree / "report" / "write.py").write_text(
        (tree / "report" / "write.py").read_text() + "\n# x\n"
    )
    cli = tree / "cli.py"
    cli.write_text(
        cli.read_text().replace('"""The ``heli3dof`` command', '"""The heli3dof command', 1)
    )
    os.utime(tree / "sim" / "kernels.py", (1, 1))  # a checkout's new mtime changes nothing
    assert jit.cache_key(tree) == key


@pytest.mark.parametrize("module", ["sim/kernels.py", "layout.py", "controllers/kinds.py"])
def test_key_changes_with_any_compiled_module(tree, module):
    key = jit.cache_key(tree)
    path = tree / module
    path.write_text(path.read_text() + "\n")
    assert jit.cache_key(tree) != key


def test_a_new_kernel_module_joins_the_key(tree):
    key = jit.cache_key(tree)
    (tree / "report" / "fast.py").write_text(
        "from ..jit import njit\nfrom ..errors import ConfigError\n\n\n@njit\ndef f(x):\n"
        "    return x\n"
    )
    assert "report/fast.py" in _names(tree)
    assert jit.cache_key(tree) != key


def test_prune_keeps_the_most_recently_used(tmp_path):
    folders = [tmp_path / f"numba-{i}" for i in range(7)]
    for i, f in enumerate(folders):
        f.mkdir()
        os.utime(f, (1000 + i, 1000 + i))
    os.utime(folders[0], (10, 10))  # the oldest is the current one: it stays and is touched
    removed = jit.prune(folders[0], keep=3)
    left = sorted(p.name for p in tmp_path.iterdir())
    assert left == ["numba-0", "numba-5", "numba-6"]
    assert sorted(p.name for p in removed) == [f"numba-{i}" for i in range(1, 5)]
    # folders used in the last hour (by processes of other checkouts) stay beyond the count
    os.utime(folders[5], None)
    os.utime(folders[6], None)
    assert jit.prune(folders[0], keep=2) == [] and len(list(tmp_path.iterdir())) == 3
    assert folders[0].stat().st_mtime > 2000


def test_specialised_closures_have_their_own_names():
    # two closures of one name compiled in two processes could share a symbol (issue 25)
    from heli3dof.sim import kernels, lanes

    names = {kernels.loop_for(k, e).py_func.__qualname__ for k in (0, 1) for e in (False, True)}
    assert len(names) == 4
    assert lanes.batch_for(0, False).py_func.__qualname__.endswith("batch_0_0")


@pytest.mark.slow
def test_another_copy_of_the_same_source_reuses_the_cache(tmp_path, tree):
    # a reinstall, another checkout or a switch back to a branch: the same compiled modules at
    # another path load the kernels compiled by the first (no compile notice the second time)
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["HELI3DOF_CACHE_DIR"] = str(tmp_path / "cache")
    notice = "heli3dof: compiling the "
    for source, cold in ((ROOT.parent, True), (tree.parent, False)):
        env["PYTHONPATH"] = str(source)
        proc = subprocess.run([sys.executable, "-m", "heli3dof.cli", "run", "nominal", "--json"],
                              capture_output=True, text=True, timeout=600, env=env)  # fmt: skip
        assert proc.returncode == 0, proc.stderr
        assert (notice in proc.stderr) is cold, proc.stderr
    key = jit.cache_key(ROOT)
    assert list((tmp_path / "cache" / f"numba-{key}" / "sim").glob("*.nbi"))


def test_an_inlined_piece_called_from_python_runs_its_python_function_bit_for_bit():
    # inline_njit pieces have no Python entry point (none is compiled); from Python they run
    # the Python function, on the same floating-point operations as the compiled code
    from numba import njit

    from heli3dof import vmath

    assert isinstance(vmath.atan, jit._Piece) or os.environ.get("NUMBA_DISABLE_JIT") == "1"
    compiled = njit(lambda x: (vmath.atan(x), vmath.tanh(x), vmath.sincos(x)))
    for x in np.random.default_rng(3).normal(0.0, 3.0, 200):
        assert compiled(x) == (vmath.atan(x), vmath.tanh(x), vmath.sincos(x))
