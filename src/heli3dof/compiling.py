"""What a user sees around numba: a notice when a kernel compiles, with a measured estimate of
the wait, and Ctrl-C held back while a compiled kernel runs.

**The compile notice.** numba fires ``numba:compile`` only for a true compile, never for a load
from the disk cache. The first time a heli3dof kernel (a top-level one: the single run, a
batch, the gym's step) compiles, one line goes to stderr::

    heli3dof: compiling the batch kernel, once per install (≈ 15 s on a 2-core machine); later
    runs load it from the cache

The estimate is the time that kernel's compile took the last time on this machine (stored in
``compile-times.json`` in the kernel cache's base folder), else the figure measured on the
2-core reference machine (``REFERENCE_SECONDS``). Every compile is timed and stored. The notice
is on in the command line and in the Python API (the gym's first compile too);
``HELI3DOF_COMPILE_NOTICE=0`` silences it.

**Ctrl-C inside a compiled call.** A SIGINT that arrives while a compiled kernel runs raises
``KeyboardInterrupt`` when numba boxes the results, and numba then crashes
(``SystemError: … returned a result with an exception set``, or a segmentation fault).
``deferred_interrupt()`` around the call holds a SIGINT until the kernel returns and raises
``KeyboardInterrupt`` then; during a compile (pure Python) it interrupts at once, and a held
one stops the next compile before it starts (a cold batch compile takes a minute).
``keep_interrupts()`` around a command raises again a Ctrl-C that Python swallowed.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import sys
import threading
import time

from numba.core import event

#: Cold compile waits [s] of the top-level kernels on a 2-core machine, used until this
#: machine has timed that kernel itself (a lower figure timed here for another kernel of the
#: family does not lower them). Measured with an empty cache (``HELI3DOF_CACHE_DIR=$(mktemp
#: -d)``): the first run and the first batch after it (``python benchmarks/bench_engine.py
#: --runs 1 --repeat 3 --batch 0 --realistic 0 --no-reference``: 7.8–10.7 s and 10.5–14.3 s
#: in issue 19, since the pieces are inlined by LLVM and the batch compiles no parallel
#: wrapper), the first ``gymnasium.make("heli3dof/Tracking-v0")`` step (gym, 47 s).
REFERENCE_SECONDS = {"loop": 10.0, "batch": 15.0, "gym": 45.0}
_WHAT = {"loop": "single-run kernel", "batch": "batch kernel", "gym": "gym kernel"}
_TIMES = "compile-times.json"


def _family(func) -> str | None:
    """Which top-level kernel ``func`` is (``loop``, ``batch``, ``gym``), None if it is not a
    heli3dof kernel a user waits for."""
    module = getattr(func, "__module__", "") or ""
    if not module.startswith("heli3dof."):
        return None
    name = getattr(func, "__name__", "")
    if module.startswith("heli3dof.gym"):
        return "gym" if not name.startswith("_") or "step" in name else None
    if name.startswith("batch"):
        return "batch"
    if name.startswith("loop") or name.startswith("run"):
        return "loop"
    return None


class _Tracker(event.Listener):
    """Counts the compiles in progress (Ctrl-C interrupts a compile at once) and times and
    announces the top-level heli3dof ones."""

    def __init__(self):
        self.depth = 0
        self.stream = None  # None: sys.stderr at the time of the notice
        self.started: list[tuple[str | None, str, float]] = []
        self.announced: set[str] = set()

    def on_start(self, ev) -> None:
        self.depth += 1  # first: numba calls on_end even when on_start raises
        func = getattr(ev.data.get("dispatcher"), "py_func", None)
        family = _family(func) if self.depth == 1 else None
        key = f"{family}:{getattr(func, '__qualname__', '')}" if family else ""
        self.started.append((family, key, time.perf_counter()))
        if threading.current_thread() is threading.main_thread():
            if _PENDING:
                _PENDING.clear()  # a Ctrl-C held by deferred_interrupt: no compile starts
                raise KeyboardInterrupt
            raise_swallowed()
        if family and _enabled() and family not in self.announced:
            self.announced.add(family)
            with contextlib.suppress(Exception):
                print(f"heli3dof: {notice(family, key)}", file=self.stream or sys.stderr,
                      flush=True)  # fmt: skip

    def on_end(self, ev) -> None:
        self.depth = max(0, self.depth - 1)
        # (numba 0.68's Event.is_failed is inverted: the exception itself is read)
        exc = (getattr(ev, "_exc_details", None) or (None, None))[1]
        if self.started:
            family, key, t0 = self.started.pop()
            if family and exc is None:
                _store(key, time.perf_counter() - t0)
        if exc is None and not self.depth:
            raise_swallowed()  # (main thread only)


def _enabled() -> bool:
    return os.environ.get("HELI3DOF_COMPILE_NOTICE", "1").strip().lower() not in ("0", "no", "")


def _times_path():
    from .jit import cache_folder

    return cache_folder().parent / _TIMES


def measured_times() -> dict[str, float]:
    """The compile times [s] this machine measured, by kernel (``family:qualname``)."""
    with contextlib.suppress(OSError, ValueError, TypeError):
        data = json.loads(_times_path().read_text())
        return {str(k): float(v) for k, v in data.items()}
    return {}


def _store(key: str, seconds: float) -> None:
    """Record a compile time (written atomically: a temporary file renamed over the old one;
    not through ``heli3dof.io``, which lies above ``jit`` in the layers of docs/design.md)."""
    import tempfile

    with contextlib.suppress(Exception):
        times = measured_times()
        times[key] = round(seconds, 1)
        path = _times_path()
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                json.dump(times, fh, indent=1, sort_keys=True)
            os.replace(tmp, path)
        finally:
            with contextlib.suppress(OSError):
                os.unlink(tmp)


def estimate(family: str, key: str = "") -> tuple[float, str]:
    """(seconds, where the figure comes from) for a compile of ``family``: this kernel's last
    time here, else the slowest of the family's kernels timed here and the reference
    machine's figure."""
    times = measured_times()
    if key in times:
        return times[key], "last time here"
    mine = max((v for k, v in times.items() if k.startswith(f"{family}:")), default=0.0)
    if mine > REFERENCE_SECONDS[family]:
        return mine, "measured here"
    return REFERENCE_SECONDS[family], "on a 2-core machine"


def notice(family: str, key: str = "") -> str:
    """The line printed when ``family``'s kernel compiles."""
    seconds, source = estimate(family, key)
    return (f"compiling the {_WHAT[family]}, once per install (≈ {seconds:.0f} s {source}); "
            "later runs load it from the cache")  # fmt: skip


#: SIGINTs held by ``deferred_interrupt`` (main thread only).
_PENDING: list[int] = []
#: KeyboardInterrupts Python swallowed inside ``keep_interrupts`` (main thread only).
_SWALLOWED: list[bool] = []
_KEEPING: dict = {}  # "hook": the unraisable hook of the outermost keep_interrupts


@contextlib.contextmanager
def keep_interrupts():
    """Around a command: a Ctrl-C whose ``KeyboardInterrupt`` Python swallowed (raised inside
    a finaliser, a weakref or ctypes callback, e.g. SQLAlchemy's or llvmlite's, Python only
    reports it: "Exception ignored in ...") is raised again at the next checkpoint: a
    compile's start or end, a compiled call's start or end (``deferred_interrupt``),
    ``raise_swallowed()``; an exception that follows a swallowed one becomes the
    ``KeyboardInterrupt`` it is the consequence of. Nested, the outer one keeps them."""
    if sys.unraisablehook is _KEEPING.get("hook"):
        yield
        return
    previous = sys.unraisablehook

    def hook(unraisable):
        if isinstance(unraisable.exc_value, KeyboardInterrupt):
            _SWALLOWED.append(True)  # raised again, so not reported
        else:
            previous(unraisable)

    _SWALLOWED.clear()
    sys.unraisablehook = _KEEPING["hook"] = hook
    try:
        yield
    except Exception as exc:
        if _SWALLOWED:  # its consequence: llvmlite's lost object makes numba's cache fail
            raise KeyboardInterrupt from exc
        raise
    finally:
        sys.unraisablehook = previous
        _SWALLOWED.clear()


def raise_swallowed() -> None:
    """Raise ``KeyboardInterrupt`` if Python swallowed one since the last call
    (``keep_interrupts``)."""
    if _SWALLOWED and threading.current_thread() is threading.main_thread():
        _SWALLOWED.clear()
        raise KeyboardInterrupt


_TRACKER = _Tracker()
event.register("numba:compile", _TRACKER)


@contextlib.contextmanager
def compile_notice(stream=None):
    """Inside the block, print the compile notice on ``stream`` (default: stderr)."""
    previous, _TRACKER.stream = _TRACKER.stream, stream
    try:
        yield
    finally:
        _TRACKER.stream = previous


def compiling() -> bool:
    """Whether numba is compiling now (in this process)."""
    return _TRACKER.depth > 0


@contextlib.contextmanager
def deferred_interrupt():
    """Hold a Ctrl-C (SIGINT) that arrives inside the block until the block ends, then raise
    ``KeyboardInterrupt``; while numba compiles, raise it at once. Only in the main thread and
    only when Python's own SIGINT handler is installed (else a no-op)."""
    if (threading.current_thread() is not threading.main_thread()
            or signal.getsignal(signal.SIGINT) is not signal.default_int_handler):  # fmt: skip
        yield
        return

    def hold(signum, frame):
        if compiling():
            raise KeyboardInterrupt
        _PENDING.append(signum)  # raised when the block ends, or when a compile would start

    raise_swallowed()
    _PENDING.clear()
    signal.signal(signal.SIGINT, hold)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    if _PENDING:
        _PENDING.clear()
        raise KeyboardInterrupt
    raise_swallowed()


__all__ = [
    "compile_notice",
    "compiling",
    "deferred_interrupt",
    "estimate",
    "keep_interrupts",
    "measured_times",
    "raise_swallowed",
]
