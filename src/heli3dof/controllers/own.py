"""Own controllers at compiled speed: the ``compiled(dt) -> CompiledStep`` protocol.

A controller following the plain-Python protocol (``base.Controller``) may also define
``compiled(dt)``, returning a ``CompiledStep``: a ``numba.njit`` function with the built-in
kernels' signature, ``step(params, state, y, r, signals) -> (u1, u2)``, its gains ``params``
and its initial ``state`` as float64 arrays. The engine then runs it like a built-in kind in
its compiled loops (``simulate``, ``simulate_batch``, sweeps, tuning): ``register`` gives the
step a kind (a number derived from its code, so the loops specialised on it are cached on disk
across processes, as the built-in kinds' are) and ``kernel_of`` returns (kind, params, state),
what a built-in's ``kernel(dt)`` returns. The Python ``step`` stays the reference: before the
first compiled run of a class (per sample time), ``check_against_python`` runs a short closed
loop with the Python step and the compiled one in lockstep and refuses the compiled one if they
disagree.
"""

from __future__ import annotations

import contextlib
import hashlib
import inspect
import math
import re
import types
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numba import typeof
from numba.core import types as nbtypes
from numba.core.dispatcher import Dispatcher
from numba.core.errors import NumbaError

from ..errors import ConfigError
from ..model.params import HeliParams
from ..model.plant import rk4_step
from .base import call_user, check_step, has_kernel
from .dispatch import STEPS

#: Own kinds are OWN_KINDS + 40 bits of the step's code digest (built-in kinds are < 8).
OWN_KINDS = 1 << 20
#: The lockstep check: its length [s], initial state [rad] (the paper's 0.25 rad), roll and
#: yaw reference steps (time [s], level [rad]) and tolerance |Δ| ≤ ATOL + RTOL·|python value|.
CHECK_DURATION, CHECK_X0 = 1.5, (0.25, 0.25, 0.25, 0.0, 0.0, 0.0)
CHECK_STEPS = ((0.5, 0.1), (0.8, -0.2))
ATOL = RTOL = 1e-9
#: Filled into the arrays handed to the step in the check, to see what it did not write and
#: what it wrote past their ends.
_UNSET = -7.25e301


@dataclass(frozen=True)
class CompiledStep:
    """What an own controller's ``compiled(dt)`` returns (docs: Python API).

    step: a ``numba.njit`` function ``step(params, state, y, r, signals) -> (u1, u2)``: ``y``
        the measured state (6,) [rad, rad/s], ``r`` the reference row (6,) [rad, rad/s,
        rad/s²], as ``Controller.step`` gets them; it returns (u1, u2) [N] as two floats,
        updates ``state`` in place and writes every entry of ``signals`` (one per
        ``signal_names``, units as there) at every sample.
    params: the gains, a 1-D float64 array (the step reads them; units are the step's).
    state: the initial state, a 1-D float64 array (may be empty); each run starts from a copy.
    """

    step: Any
    params: np.ndarray
    state: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def __post_init__(self):
        name = getattr(self.step, "__name__", type(self.step).__name__)
        if not isinstance(self.step, Dispatcher) or self.step.targetoptions.get("forceobj"):
            raise ConfigError(
                f"CompiledStep.step must be a numba.njit function step(params, state, y, r, "
                f"signals) -> (u1, u2), got {type(self.step).__name__} {name!r}"
            )
        for key in ("params", "state"):
            value = getattr(self, key)
            if not (isinstance(value, np.ndarray) and value.dtype == np.float64
                    and value.ndim == 1):  # fmt: skip
                got = (f"a {value.dtype} array of shape {value.shape}"
                       if isinstance(value, np.ndarray) else type(value).__name__)  # fmt: skip
                raise ConfigError(f"CompiledStep.{key} must be a 1-D float64 numpy array, "
                                  f"got {got}")  # fmt: skip
            copy = np.array(value)
            copy.flags.writeable = False
            object.__setattr__(self, key, copy)


def has_compiled(controller) -> bool:
    """Whether ``controller``'s class defines a method ``compiled(dt)`` (an own compiled step)."""
    return callable(getattr(type(controller), "compiled", None))


def runs_compiled(controller) -> bool:
    """Whether the engine runs ``controller`` in its compiled loops: a built-in ``kernel`` or
    an own ``compiled`` step."""
    return has_kernel(controller) or has_compiled(controller)


_KINDS: dict = {}
_CHECKED: set = set()


def kernel_of(controller, dt: float) -> tuple[int, np.ndarray, np.ndarray]:
    """(kind, params, state) of a controller that ``runs_compiled``: a built-in's
    ``kernel(dt)``, or an own controller's ``compiled(dt)`` registered and checked against its
    Python step (once per class, step and sample time ``dt`` [s])."""
    if has_kernel(controller):
        return controller.kernel(dt)
    try:
        compiled = call_user(controller, f"compiled(dt={dt:g})", controller.compiled, dt)
    except ConfigError as exc:
        if str(exc).startswith("controller "):
            raise
        raise ConfigError(f"controller {controller.name!r} compiled(dt={dt:g}): {exc}") from None
    if not isinstance(compiled, CompiledStep):
        raise ConfigError(f"controller {controller.name!r} compiled(dt) must return a "
                          f"heli3dof.CompiledStep, got {type(compiled).__name__}")  # fmt: skip
    kind = register(compiled.step)
    if (type(controller), kind, dt) not in _CHECKED:
        check_against_python(controller, compiled, dt)
        _CHECKED.add((type(controller), kind, dt))
    return kind, np.array(compiled.params), np.array(compiled.state)


def register(step) -> int:
    """The kind of the njit function ``step`` (``dispatch.STEPS`` maps it to ``step``)."""
    kind = _KINDS.get(step)
    if kind is None:
        kind = OWN_KINDS + int(_digest(step), 16) % (1 << 40)
        STEPS.setdefault(kind, step)
        _KINDS[step] = kind
    return kind


def _digest(step) -> str:
    """Digest of what numba compiles into ``step``: the code, source file and simple globals and
    closure values of it and of every njit function it reaches by name (``helper(...)`` or
    ``module.helper(...)``). A value without a stable form (a repr with an address) only costs
    a cache miss."""
    digest, seen, todo = hashlib.sha256(), set(), [step]
    while todo:
        func = todo.pop().py_func
        if func in seen:
            continue
        seen.add(func)
        digest.update(f"{func.__module__}.{func.__qualname__}\0".encode())
        digest.update(_code_bytes(func.__code__))  # also where no source file is (a notebook)
        with contextlib.suppress(TypeError, OSError):
            digest.update(Path(inspect.getsourcefile(func) or "").read_bytes())
        names = func.__code__.co_names + func.__code__.co_freevars
        cells = dict(zip(func.__code__.co_freevars, func.__closure__ or (), strict=True))
        for name in names:
            if name in cells:
                value = cells[name].cell_contents
            elif name in func.__globals__:
                value = func.__globals__[name]
            else:
                continue
            if isinstance(value, Dispatcher):
                todo.append(value)
            elif isinstance(value, np.ndarray):
                digest.update(f"{name}{value.dtype}{value.shape}".encode() + value.tobytes())
            elif isinstance(value, types.ModuleType):  # and the njit functions it gives
                digest.update(f"{name}={value.__name__}".encode())
                todo += [f for f in (getattr(value, a, None) for a in names)
                         if isinstance(f, Dispatcher)]  # fmt: skip
            else:
                digest.update(f"{name}={value!r}".encode())
    return digest.hexdigest()


def _code_bytes(code: types.CodeType) -> bytes:
    """A code object's bytecode, constants and names (``marshal``'s bytes vary with reference
    counts)."""
    consts = [_code_bytes(c) if isinstance(c, types.CodeType) else c for c in code.co_consts]
    return code.co_code + repr((consts, code.co_names, code.co_varnames)).encode()


def _summary(exc: Exception) -> str:
    """numba's many-line compile error in one line: what failed, and where."""
    lines = [line.strip() for line in re.sub(r"\x1b\[[0-9;]*m", "", str(exc)).splitlines()]
    lines = [line for line in lines if line and not line.startswith("Failed in")]
    what = lines[0] if lines else type(exc).__name__
    if what.endswith(":") and len(lines) > 1:
        what += " " + lines[1]
    where = next((m for m in map(re.compile(r'File "(.+)", line (\d+)').search, lines) if m),
                 None)  # fmt: skip
    return what + (f" ({Path(where[1]).name}, line {where[2]})" if where else "")


def _call(controller, compiled: CompiledStep, state, y, r, signals) -> tuple[float, float]:
    """The compiled step called from Python on one sample, with its return type checked."""
    where = f"controller {controller.name!r} compiled step"
    args = (np.array(compiled.params), state, y, r, signals)
    try:
        output = compiled.step(*args)
    except NumbaError as exc:
        raise ConfigError(f"{where} does not compile for step(params, state, y, r, signals), "
                          f"all 1-D float64 arrays: {_summary(exc)}") from None  # fmt: skip
    except Exception as exc:
        raise ConfigError(f"{where} raised {type(exc).__name__}: {exc}") from None
    overload = compiled.step.overloads.get(tuple(map(typeof, args)))
    returned = overload.signature.return_type if overload is not None else type(output)
    if returned != nbtypes.UniTuple(nbtypes.float64, 2):
        raise ConfigError(f"{where} must return (u1, u2) as two floats [N], it returns "
                          f"{returned}")  # fmt: skip
    return output


def check_against_python(controller, compiled: CompiledStep, dt: float) -> None:
    """ConfigError unless the compiled step agrees with ``controller.step`` on a closed loop.

    The loop (``CHECK_DURATION`` s of Eq. 1 with Table 1's plant from ``CHECK_X0``, roll and
    yaw reference steps) is driven by the Python step; at every sample the compiled step gets
    the same y and reference row and must give u and every signal within ATOL + RTOL·|value|,
    write every signal, and write nothing beyond its signals and state.
    """
    from ..model.references import Reference, Steps

    n_sig, n_state = len(controller.signal_names), compiled.state.size
    n = max(2, round(CHECK_DURATION / dt))
    times, levels = zip(*CHECK_STEPS, strict=True)
    ref = Reference(eps=(Steps(times, levels),), psi=(Steps(times, levels[::-1]),))
    table = ref.sample(np.arange(n) * dt)
    plant, tau, x = HeliParams().vector(), np.zeros(3), np.array(CHECK_X0, float)
    state = call_user(controller, f"init(dt={dt:g})", controller.init, dt)
    c_state = np.full(n_state + 1, _UNSET)
    c_state[:n_state] = compiled.state
    names = ("u1", "u2", *controller.signal_names)
    for k in range(n):
        output = call_user(controller, f"step at t = {k * dt:.4g} s", controller.step, k * dt,
                           x.copy(), table[k].copy(), state)  # fmt: skip
        u1, u2, state, signals = check_step(controller, output, k)
        c_sig = np.full(n_sig + 1, _UNSET)
        c_u = _call(controller, compiled, c_state[:n_state], x.copy(), table[k].copy(),
                    c_sig[:n_sig])  # fmt: skip
        where = f"controller {controller.name!r} compiled step at sample {k} (t = {k * dt:.4g} s)"
        if c_sig[n_sig] != _UNSET or c_state[n_state] != _UNSET:
            past = "signals" if c_sig[n_sig] != _UNSET else "state"
            raise ConfigError(f"{where} writes past the end of {past}")
        unset = [name for name, v in zip(names[2:], c_sig[:n_sig], strict=True) if v == _UNSET]
        if unset:
            raise ConfigError(f"{where} did not write the signal {unset[0]!r}: a compiled step "
                              "writes every signal at every sample")  # fmt: skip
        python = (u1, u2, *signals)
        for name, p, c in zip(names, python, (*c_u, *c_sig[:n_sig]), strict=True):
            same = p == c or (math.isnan(p) and math.isnan(c))
            if not same and not abs(c - p) <= ATOL + RTOL * abs(p):
                raise ConfigError(
                    f"{where} disagrees with its Python step in {name}: python {p!r}, "
                    f"compiled {c!r} (tolerance {ATOL:g} + {RTOL:g}·|value|)"
                )
        for _ in range(10):
            rk4_step(x, u1, u2, tau, plant, dt / 10)
