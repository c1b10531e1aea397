"""Monte Carlo and grid sweeps: a spec file, runs drawn by index, chunks on a backend, rows
to Parquet, a summary and figures."""

import sys
import types
import warnings

from .runner import SweepOutcome, run_sweep
from .spec import SweepSpec, load
from .store import read_rows

__all__ = ["SweepOutcome", "SweepSpec", "load", "read_rows", "run_sweep"]


class _CallableModule(types.ModuleType):
    """Deprecated: this package was also callable as ``heli3dof.sweep(...)``; that form
    warns and calls ``heli3dof.sweep_rows`` for one more version."""

    def __call__(self, *args, **kwargs):
        message = "heli3dof.sweep(...) is deprecated: call heli3dof.sweep_rows(...)"
        warnings.warn(message, DeprecationWarning, stacklevel=2)
        from ..api import sweep_rows

        return sweep_rows(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule
