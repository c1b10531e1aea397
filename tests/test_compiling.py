"""The compile notice's measured estimate and the Ctrl-C guard of compiled calls."""

import contextlib
import os
import signal

import pytest
from numba.core import event

from heli3dof import compiling


@pytest.fixture
def times_file(tmp_path, monkeypatch):
    path = tmp_path / "compile-times.json"
    monkeypatch.setattr(compiling, "_times_path", lambda: path)
    return path


def test_estimate_is_measured_once_timed(times_file):
    ref = compiling.REFERENCE_SECONDS["batch"]
    assert compiling.estimate("batch", "batch:k1") == (ref, "on a 2-core machine")
    compiling._store("batch:k1", 12.34)
    assert compiling.measured_times() == {"batch:k1": 12.3}
    assert compiling.estimate("batch", "batch:k1") == (12.3, "last time here")
    # another kernel of the family: never below the reference figure
    assert compiling.estimate("batch", "batch:k2") == (ref, "on a 2-core machine")
    compiling._store("batch:k3", ref + 30)
    assert compiling.estimate("batch", "batch:k2") == (round(ref + 30, 1), "measured here")
    assert "≈ 12 s last time here" in compiling.notice("batch", "batch:k1")
    times_file.write_text("not json")
    assert compiling.measured_times() == {}


def test_families_of_the_top_level_kernels():
    def fake(module, name):
        f = type("F", (), {})()
        f.__module__, f.__name__ = module, name
        return f

    assert compiling._family(fake("heli3dof.sim.kernels", "batch_3_1")) == "batch"
    assert compiling._family(fake("heli3dof.sim.lanes", "batch_serial_0_0")) == "batch"
    assert compiling._family(fake("heli3dof.sim.kernels", "loop_0_0")) == "loop"
    assert compiling._family(fake("heli3dof.gym.kernel", "step")) == "gym"
    assert compiling._family(fake("heli3dof.sim.kernels", "_rk4")) is None
    assert compiling._family(fake("numpy", "batch")) is None


def test_a_sigint_inside_the_guard_waits_for_its_end():
    reached = False
    with pytest.raises(KeyboardInterrupt), compiling.deferred_interrupt():
        os.kill(os.getpid(), signal.SIGINT)
        reached = True  # the handler ran here and only took note
    assert reached
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_a_sigint_while_numba_compiles_interrupts_at_once(monkeypatch):
    monkeypatch.setattr(compiling._TRACKER, "depth", 1)
    reached = False
    with pytest.raises(KeyboardInterrupt), compiling.deferred_interrupt():
        os.kill(os.getpid(), signal.SIGINT)
        reached = True
    assert not reached
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def _fresh_kernel():
    """A function numba has not compiled yet (each call: a new one)."""
    import numba

    return numba.njit(lambda x: x + 1)


def test_a_held_sigint_stops_the_next_compile_before_it_starts():
    # Held while no compile runs (the kernel's cache load, its run), it must not wait for a
    # minute-long compile that starts afterwards.
    kernel = _fresh_kernel()
    with pytest.raises(KeyboardInterrupt), compiling.deferred_interrupt():
        os.kill(os.getpid(), signal.SIGINT)
        kernel(1)
    assert compiling._TRACKER.depth == 0 and not compiling._PENDING
    assert kernel.signatures == []  # it did not compile
    assert kernel(1) == 2  # and compiles on the next call


def _ctrl_c_in_a_finaliser():
    """A Ctrl-C that lands in a finaliser: Python only reports the KeyboardInterrupt
    ("Exception ignored in ...") and goes on, as with SQLAlchemy's or llvmlite's."""

    class Finalised:
        def __del__(self):
            os.kill(os.getpid(), signal.SIGINT)

    Finalised()


class _SwallowedInCompile(event.Listener):
    def on_start(self, ev):
        _ctrl_c_in_a_finaliser()

    def on_end(self, ev):
        pass


swallowed = pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")


@swallowed
@pytest.mark.parametrize("guarded", [False, True], ids=["plain", "deferred"])
def test_a_ctrl_c_swallowed_in_a_compile_is_raised_when_the_compile_ends(guarded):
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    kernel, listener = _fresh_kernel(), _SwallowedInCompile()
    event.register("numba:compile", listener)
    try:
        guard = compiling.deferred_interrupt() if guarded else contextlib.nullcontext()
        with pytest.raises(KeyboardInterrupt), compiling.keep_interrupts(), guard:
            kernel(1)
    finally:
        event.unregister("numba:compile", listener)
    assert compiling._TRACKER.depth == 0 and not compiling._SWALLOWED
    assert kernel(1) == 2  # nothing left over stops the next call


@swallowed
def test_a_ctrl_c_swallowed_between_compiled_calls_is_raised_at_the_next_one():
    kernel = _fresh_kernel()
    kernel(1)
    reached = []
    with compiling.keep_interrupts():
        _ctrl_c_in_a_finaliser()
        reached.append("swallowed")  # Python went on
        with pytest.raises(KeyboardInterrupt), compiling.deferred_interrupt():
            reached.append("inside")
        _ctrl_c_in_a_finaliser()
        with pytest.raises(KeyboardInterrupt):
            compiling.raise_swallowed()
        compiling.raise_swallowed()  # once only
    assert reached == ["swallowed"]
    _ctrl_c_in_a_finaliser()  # outside keep_interrupts: only reported, as Python does
    with compiling.deferred_interrupt():
        reached.append("outside")
    assert reached == ["swallowed", "outside"]


@swallowed
def test_a_failure_after_a_swallowed_ctrl_c_is_the_interrupt():
    # A Ctrl-C in llvmlite's object-cache callback loses the compiled object, and numba's
    # cache then fails: "RuntimeError: no compiled object yet for <Library ...>".
    with pytest.raises(KeyboardInterrupt) as caught, compiling.keep_interrupts():
        _ctrl_c_in_a_finaliser()
        raise RuntimeError("no compiled object yet")
    assert isinstance(caught.value.__cause__, RuntimeError)
    with pytest.raises(RuntimeError), compiling.keep_interrupts():
        raise RuntimeError("a failure of its own")


@swallowed
def test_nested_keep_interrupts_keep_the_outer_ones_catch():
    # heli3dof tune (the CLI's keep_interrupts) around tune_gains' own
    with pytest.raises(KeyboardInterrupt), compiling.keep_interrupts():
        with compiling.keep_interrupts():
            _ctrl_c_in_a_finaliser()
        compiling.raise_swallowed()
    assert not compiling._SWALLOWED
