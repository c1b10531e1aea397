"""Compiled dispatch from a controller kind (``kinds.Kind``) to its step function:
``controller_step`` at run time, ``kind_step`` for a kind known when the caller compiles."""

from numba.core import types
from numba.extending import overload

from ..jit import njit, specialised
from .adaptive import adaptive_step
from .adaptive_lab import adaptive_lab_step
from .kinds import Kind
from .lqr import lqr_step
from .pid import pid_step
from .smc import smc_step

ADAPTIVE, PID, SMC, LQR, ADAPTIVE_LAB = (int(k) for k in Kind)


@njit(cache=True)
def controller_step(kind, params, state, y, r, signals):
    """(u1, u2) of the built-in controller ``kind``; updates ``state`` and ``signals`` in place.
    The engine checks ``kind`` (``check_kind``) before it runs a loop."""
    if kind == ADAPTIVE:
        return adaptive_step(params, state, y, r, signals)
    if kind == PID:
        return pid_step(params, state, y, r, signals)
    if kind == SMC:
        return smc_step(params, state, y, r, signals)
    if kind == ADAPTIVE_LAB:
        return adaptive_lab_step(params, state, y, r, signals)
    return lqr_step(params, state, y, r, signals)


#: The step function of each kind: the built-in ones, and own controllers' compiled steps as
#: ``own.register`` adds them (a loop specialised on a kind compiles its step alone).
STEPS = {ADAPTIVE: adaptive_step, PID: pid_step, SMC: smc_step, LQR: lqr_step,
         ADAPTIVE_LAB: adaptive_lab_step}  # fmt: skip


def kind_step(kind, params, state, y, r, signals):
    """``controller_step`` in compiled code; when ``kind`` is a constant of the caller (a
    closure's constant, or a literal argument passed down from one), the call compiles to
    that kind's step alone, so a kernel compiles only the controller it runs."""
    return controller_step(kind, params, state, y, r, signals)


@overload(kind_step, prefer_literal=True)
def _kind_step(kind, params, state, y, r, signals):
    if isinstance(kind, types.IntegerLiteral):
        step = STEPS[kind.literal_value]

        @specialised(kind.literal_value)
        def constant(kind, params, state, y, r, signals):
            return step(params, state, y, r, signals)

        return constant

    def dispatch(kind, params, state, y, r, signals):
        return controller_step(kind, params, state, y, r, signals)

    return dispatch


def check_kind(kind) -> int:
    """``kind`` as an int, if it has a compiled step: a built-in kind (``controller_step``
    branches on those) or an own controller's registered one (``kind_step`` on a constant)."""
    if kind not in STEPS:
        raise ValueError(f"no compiled step for controller kind {kind!r}; kinds: {list(Kind)}")
    return int(kind)
