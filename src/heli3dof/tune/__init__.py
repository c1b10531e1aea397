"""Tuning a controller's gains over a set of plants: ``heli3dof tune`` and ``tune_gains``.

    from heli3dof.tune import tune_gains          # also heli3dof.tune_gains
    result = tune_gains("pid", "examples/sweep-lab.toml", trials=100, runs=200, out="tuned")
    result.best, result.best_params, result.holdout

Each trial runs a candidate configuration on the same R draws of a sweep file (common random
numbers) in one lane batch; Optuna (CMA-ES or TPE) proposes the candidates and keeps the
study in an RDB storage that a rerun resumes; the winner and the base configuration are then
compared on held-out draws of another seed. Modules: ``space`` (what is tuned, within what
bounds), ``objective`` (the cost of a configuration over the draws), ``study`` (the Optuna
study, its trials, resume, workers), ``tuner`` (``tune_gains`` and the held-out check),
``result`` (the files), ``commands`` (the CLI).
Optuna is the optional extra ``tune`` (``pip install 'heli3dof[tune]'``).
"""

from __future__ import annotations

import importlib

_LAZY = {
    "Param": "space", "Space": "space", "space_for": "space",
    "TuneResult": "tuner", "tune_gains": "tuner",
}  # fmt: skip
__all__ = sorted(_LAZY)


def __getattr__(name: str):
    if name not in _LAZY:
        raise AttributeError(f"module 'heli3dof.tune' has no attribute {name!r}")
    return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
