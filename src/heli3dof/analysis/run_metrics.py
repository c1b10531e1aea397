"""The named metrics of one run: σ_e and σ_c of Eq. 15 with their parts (``sim.metric_kernels``),
control variation, settling times and the final errors of the parameter estimates."""

from __future__ import annotations

import numpy as np

from ..model.params import REGRESSOR_NAMES
from ..sim.metric_kernels import METRIC_NAMES, N_METRICS, tracking_metrics
from .events import settling_time


def metrics_dict(values: np.ndarray) -> dict[str, float]:
    """Named metrics (``METRIC_NAMES``) with the totals σ_e and σ_c added."""
    d = {name: float(v) for name, v in zip(METRIC_NAMES, values, strict=True)}
    d["sigma_e"] = d["sigma_e_eps"] + d["sigma_e_psi"] + d["sigma_e_theta"]
    d["sigma_c"] = d["sigma_c_v1"] + d["sigma_c_v2"] + d["sigma_c_u2"]
    return d


def run_metrics(result, events=(), tol: float = 0.02) -> dict[str, float]:
    """σ_e, σ_c (Eq. 15) and their parts, max |e|, RMS, saturation fraction, the total
    variation Σ|Δv1| + |Δv2| + |Δu2| [N] (``control_variation``: chattering), settling
    times to ``tol`` [rad] after ``events`` [s] (a list, or a dict per axis), the time the
    arm rested on a joint stop [s] (``stop_time``) and the final relative errors of the
    estimates (``<name>_rel_error``) of a ``SimResult``."""
    s = result.signals
    sig = np.column_stack([s[k] for k in ("v1", "v2", "theta_star", "saturated")])
    values = np.empty(N_METRICS)
    clipped = s.get("actuator_saturated", np.zeros(result.t.size))
    tracking_metrics(result.dt, result.x, result.u, sig, clipped, result.ref, result.t.size, values)
    out = metrics_dict(values)
    controls = np.column_stack([s["v1"], s["v2"], result.u[:, 1]])
    out["control_variation"] = float(np.abs(np.diff(controls, axis=0)).sum())
    e = result.errors
    for i, axis in enumerate(("eps", "psi", "theta")):
        times = events.get(axis, ()) if isinstance(events, dict) else events
        out[f"settling_{axis}"] = (
            settling_time(result.t, e[:, i], times, tol) if result.t.size else np.nan
        )
    out["stop_time"] = result.dt * float(
        np.count_nonzero(on_stop(result.x, result.info.extensions))
    )
    if result.t.size and all(n in s for n in REGRESSOR_NAMES):
        for name, value in zip(REGRESSOR_NAMES, result.info.true_params, strict=True):
            out[f"{name}_rel_error"] = float(abs(s[name][-1] - value) / abs(value))
    return out


def on_stop(x: np.ndarray, extensions) -> np.ndarray:
    """Samples (n,) where the roll or the pitch angle of ``x`` (n, 6) rests on a joint stop."""
    mask = np.zeros(x.shape[0], bool)
    for angle, stops in ((0, extensions.roll_stops), (2, extensions.pitch_stops)):
        if stops is not None:
            mask |= (x[:, angle] == stops[0]) | (x[:, angle] == stops[1])
    return mask
