"""The compile notice's measured estimate and the Ctrl-C guard of compiled calls."""

import os
import signal

import pytest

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


def test_a_held_sigint_stops_the_next_compile_before_it_starts():
    # Held while no compile runs (the kernel's cache load, its run), it must not wait for a
    # minute-long compile that starts afterwards.
    with pytest.raises(KeyboardInterrupt), compiling.deferred_interrupt():
        os.kill(os.getpid(), signal.SIGINT)
        compiling._TRACKER.on_start(type("Event", (), {"data": {}})())
    assert compiling._TRACKER.depth == 0 and not compiling._PENDING
