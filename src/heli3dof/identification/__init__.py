"""Identification of a rig from what it recorded (``heli3dof.identify`` is this package's
``identify``): excitation experiments (``excite``), the records
(``records``), the grey-box fit of Eq. 1 and the lab extensions with uncertainty and
held-out validation (``fit``, on the compiled plant of ``replay``) and its result
(``result.Identification``). See docs/identify.md."""

from __future__ import annotations

import contextlib
import warnings
from pathlib import Path

import numpy as np

from ..errors import ConfigError, Heli3dofWarning, warn
from .records import Record, read_record, read_records


def _record(item, i: int) -> Record:
    if isinstance(item, Record):
        return item
    if isinstance(item, str | Path):
        return read_record(item)
    if hasattr(item, "table") and hasattr(item, "dt"):  # a SimResult: its CSV columns
        cols, data = item.table()
        pick = ("y_eps", "y_psi", "y_theta") if "y_eps" in cols else ("eps", "psi", "theta")
        idx = [cols.index(c) for c in pick]
        name = getattr(item.info, "scenario", "") or f"run{i}"
        return Record(name, float(item.dt), data[:, 0], data[:, idx],
                      data[:, [cols.index("u1"), cols.index("u2")]])  # fmt: skip
    raise ConfigError(f"records[{i}] must be a CSV path, a Record or a SimResult, got {item!r}")


def _one_blas_thread():
    """One BLAS thread while fitting, if threadpoolctl is installed (the ``identify`` extra):
    the fit's vectors are small and its simulations run on numba's threads, and on a busy
    machine BLAS threads spinning beside them made the fit twice as slow."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        return contextlib.nullcontext()
    return threadpool_limits(limits=1, user_api="blas")


def identify(records, *, model: str = "lab", holdout: float = 0.3, lengths=None,
             clip: float = 3.0, delay: int | None = None):  # fmt: skip
    """Fit ``model`` ("ideal" or "lab") to ``records`` (CSV paths, ``Record`` or
    ``SimResult`` objects), keeping the last ``holdout`` of each for validation; returns an
    ``Identification`` (``.plant``, ``.table()``, ``.to_toml()``, ``.plot()``).
    ``lengths``: (L_a, L_w, L_h) [m] of the plant file (only ratios are identified); ``clip``
    [s]: the length of the clips simulated from their own initial states; ``delay``: the
    measurement delay [samples] if known (else chosen from the data)."""
    from .fit import Options, fit
    from .result import DEFAULT_LENGTHS, Identification

    one = isinstance(records, str | Path | Record) or hasattr(records, "table")
    items = [records] if one else list(records)
    recs = [_record(r, i) for i, r in enumerate(items)]
    if len({r.name for r in recs}) != len(recs):
        recs = [Record(f"{r.name}#{i}", r.dt, r.t, r.y, r.u) for i, r in enumerate(recs)]
    if len(recs) > 1:
        rates = {r.name: round(r.fs, 6) for r in recs}
        if len(set(rates.values())) > 1:
            raise ConfigError(
                f"records have different sample rates {rates} [Hz]; identify needs one rate "
                f"(resample them, or identify them separately)"
            )
    options = Options(model=model, holdout=holdout, clip=clip, delay=delay)
    with warnings.catch_warnings(record=True) as caught, _one_blas_thread():
        warnings.simplefilter("always", Heli3dofWarning)
        with np.errstate(all="ignore"):
            outcome = fit(recs, options)
    said = [str(w.message) for w in caught if issubclass(w.category, Heli3dofWarning)]
    result = Identification(outcome, DEFAULT_LENGTHS if lengths is None else lengths)
    said += result.unpinned()
    for message in said:
        warn(message)
    return Identification(outcome, result.lengths, tuple(said))


__all__ = ["identify", "read_record", "read_records", "Record"]
