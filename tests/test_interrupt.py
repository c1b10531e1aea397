"""Ctrl-C: every command, interrupted at any moment (importing, compiling, inside a compiled
batch, between chunks), prints one line, exits 130, and its advice is true."""

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from heli3dof.cli import INTERRUPTED, interrupted

ROOT = Path(__file__).parents[1]
SWEEP = str(ROOT / "examples" / "sweep-montecarlo.toml")


def test_numbas_wrapped_interrupt_is_an_interrupt():
    # numba's dispatcher turns a KeyboardInterrupt pending at return into a SystemError whose
    # cause is the interrupt; an error raised while handling an interrupt is one too.
    try:
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as exc:
            raise SystemError(
                "CPUDispatcher(<batch>) returned a result with an exception set"
            ) from exc
    except SystemError as wrapped:
        assert interrupted(wrapped)
    try:
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt:
            raise OSError("cleanup failed")  # noqa: B904
    except OSError as during:
        assert interrupted(during)
    assert not interrupted(SystemError("returned a result with an exception set"))
    assert not interrupted(ValueError("x"))


def _interrupt(args, *, when, env=None, timeout=180):
    """Run ``heli3dof args``, send SIGINT when ``when(stderr so far)`` is true; (returncode,
    stderr)."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "heli3dof.cli", *args], stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE, text=True, env={**os.environ, **(env or {})},
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )  # fmt: skip
    err: list[str] = []
    reader = threading.Thread(target=lambda: err.extend(iter(lambda: proc.stderr.read(1), "")))
    reader.start()
    t0 = time.monotonic()
    while proc.poll() is None and not when("".join(err), time.monotonic() - t0):
        time.sleep(0.05)
    assert proc.poll() is None, f"finished before the interrupt: {''.join(err)}"
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=timeout)
    reader.join(5)
    return proc.returncode, "".join(err).replace("\r", "\n")


def _last_line(stderr: str) -> str:
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert "Traceback" not in stderr and "SystemError" not in stderr, stderr
    return lines[-1]


@pytest.mark.slow
@pytest.mark.parametrize("delay", [0.3, 4.0, 9.0])
def test_sweep_interrupted_at_any_moment(tmp_path, delay):
    out = tmp_path / "x"
    rc, err = _interrupt(["sweep", SWEEP, "--out", str(out), "--runs", "40000"],
                         when=lambda _, t: t > delay)  # fmt: skip
    assert rc == INTERRUPTED, err
    line = _last_line(err)
    assert line.startswith("heli3dof: interrupted"), err
    if "--resume" in line:  # the advice is true: there is a sweep to resume
        assert (out / "sweep.json").is_file()
    else:
        assert not (out / "sweep.json").exists()


@pytest.mark.slow
def test_sweep_interrupted_after_a_chunk_can_resume(tmp_path):
    out = tmp_path / "x"
    rc, err = _interrupt(
        ["sweep", SWEEP, "--out", str(out), "--runs", "40000"],
        when=lambda _, t: any((out / "runs").glob("part-*.parquet")),
    )
    assert rc == INTERRUPTED
    assert "--resume --out" in _last_line(err) and (out / "sweep.json").is_file()


@pytest.mark.slow
def test_interrupted_while_compiling(tmp_path):
    # An empty kernel cache: the interrupt lands in numba's compiler (Python), at once.
    env = {"HELI3DOF_CACHE_DIR": str(tmp_path / "cache")}
    rc, err = _interrupt(["run", "nominal"], env=env, timeout=30,
                         when=lambda e, t: "compiling" in e and t > 2)  # fmt: skip
    assert rc == INTERRUPTED, err
    assert _last_line(err) == "heli3dof: interrupted"


@pytest.mark.slow
def test_reproduce_interrupted(tmp_path):
    rc, err = _interrupt(["reproduce", "--out", str(tmp_path / "r")], when=lambda _, t: t > 6)
    assert rc == INTERRUPTED
    assert _last_line(err) == "heli3dof: interrupted"


@pytest.mark.slow
@pytest.mark.parametrize(
    "command, advice",
    [
        (["compare", "nominal", "--controllers", "backstepping,rbf-adaptive",
          "--set", "duration=600", "--out", "{out}"], ""),
        (["animate", "nominal", "--set", "duration=120", "--quality", "high",
          "--out", "{out}/a.gif"], ""),
        (["study", "--out", "{out}"], ""),
        (["tune", "pid", "--over", SWEEP, "--trials", "1000", "--runs", "20",
          "--holdout-runs", "1", "--out", "{out}"],
         "; rerun the same command to resume the study"),
    ],
    ids=["compare", "animate", "study", "tune"],
)  # fmt: skip
def test_long_commands_interrupted(tmp_path, command, advice):
    # Each is still working 6 s in (imports and a warm cache take ~2 s): one line of its own
    # after the progress output, 130.
    out = tmp_path / "out"
    args = [a.replace("{out}", str(out)) for a in command]
    rc, err = _interrupt(args, when=lambda _, t: t > 6)
    assert rc == INTERRUPTED, err
    assert _last_line(err) == f"heli3dof: interrupted{advice}", err


def _python_m_with_command(tmp_path, body: str) -> subprocess.CompletedProcess:
    """``python -m`` of a module whose ``cli.main`` runs ``body`` (lines of a function of
    (argv, holder), indented 4) instead of a command."""
    (tmp_path / "command_main.py").write_text(
        "import logging, sys\nfrom heli3dof import cli\ndef boom(argv, holder):\n"
        f"{body}cli._main = boom\nsys.exit(cli.main([]))\n"
    )
    return subprocess.run([sys.executable, "-m", "command_main"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=60)  # fmt: skip


def test_python_m_exits_130_after_an_interrupt_inside_exec(tmp_path):
    # CPython marks a KeyboardInterrupt that left an exec()'d string as unhandled, and
    # `python -m` then dies by SIGINT (-2) however the interrupt was caught: a Ctrl-C while
    # dataclasses or namedtuple build code during the imports exited so in 1 of 4 tries.
    proc = _python_m_with_command(tmp_path, "    exec('raise KeyboardInterrupt')\n")
    assert proc.returncode == INTERRUPTED, proc.stderr
    assert proc.stderr.strip() == "heli3dof: interrupted"


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")
def test_a_ctrl_c_python_swallowed_still_ends_the_command(monkeypatch, capsys):
    # A Ctrl-C that lands in a finaliser (SQLAlchemy's, between two trials of `tune`) is
    # only reported by Python: 1 of 6 interrupted tunes ran all 1000 trials and exited 0.
    from test_compiling import _ctrl_c_in_a_finaliser

    from heli3dof import cli

    def command(args):
        _ctrl_c_in_a_finaliser()
        print("finished")
        return 0

    monkeypatch.setattr(cli, "_run", command)
    assert cli.main(["run", "nominal"]) == INTERRUPTED
    out, err = capsys.readouterr()
    assert out == "finished\n" and err.strip().splitlines()[-1] == "heli3dof: interrupted"


@pytest.mark.slow
def test_a_library_log_of_the_interrupts_aftermath_is_not_shown(tmp_path):
    # The interrupt landed in a query of tune's SQLite study; SQLAlchemy then logged "Error
    # closing cursor" with a traceback ("Cannot operate on a closed database") on stderr.
    proc = _python_m_with_command(
        tmp_path,
        "    try:\n"
        "        raise KeyboardInterrupt\n"
        "    finally:\n"
        "        try:\n"
        "            raise RuntimeError('Cannot operate on a closed database.')\n"
        "        except RuntimeError:\n"
        "            logging.getLogger('sqlalchemy.pool').error('Error closing cursor',\n"
        "                                                       exc_info=True)\n"
        "        logging.getLogger('sqlalchemy.pool').error('a failure of its own')\n",
    )
    assert proc.returncode == INTERRUPTED, proc.stderr
    assert proc.stderr == "a failure of its own\nheli3dof: interrupted\n"
