"""Compiled dispatch from a controller kind to its step function (one branch per kind)."""

from numba import njit

from .adaptive import KIND as ADAPTIVE
from .adaptive import adaptive_step


@njit(cache=True)
def controller_step(kind, cp, cs, y, r, sig):
    """(u1, u2) of the built-in controller ``kind``; updates ``cs`` and ``sig`` in place."""
    if kind == ADAPTIVE:
        return adaptive_step(cp, cs, y, r, sig)
    return float("nan"), float("nan")
