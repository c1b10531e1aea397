"""In-loop metrics: σ_e and σ_c of Eq. 15 with their per-axis parts, max |e|, RMS, saturation.

    σ_e = ∫ (e_ε² + e_ψ² + e_θ²) dt,  e_θ = θ − θ*   (trapezoid on the sample grid)
    σ_c = ∫ (v1² + v2² + u2²) dt                     (exact for the zero-order-held inputs)

``tracking_metrics`` is compiled: the batch engine computes it per run inside its loop, and
``analysis.run_metrics`` calls it on a ``SimResult``, so both give the same numbers. The lane
batch (``sim.lanes``), which keeps no series, makes the same additions in the same order
sample by sample (``accumulate``, ``finish``).
"""

from __future__ import annotations

import math

import numpy as np

from ..jit import njit

METRIC_NAMES = (
    "sigma_e_eps", "sigma_e_psi", "sigma_e_theta",
    "sigma_c_v1", "sigma_c_v2", "sigma_c_u2",
    "max_abs_e_eps", "max_abs_e_psi", "max_abs_e_theta",
    "rms_e_eps", "rms_e_psi", "rms_e_theta",
    "saturation_fraction", "actuator_saturation",
)  # fmt: skip
N_METRICS = len(METRIC_NAMES)


@njit(cache=True)
def tracking_metrics(dt, X, U, SIG, clipped, ref, n, out):
    """Fill ``out`` (N_METRICS,) from the first ``n`` samples of a run (NaN if n < 2).

    X (·, 6) states, U (·, 2) inputs, SIG (·, ≥4) with v1, v2, θ*, saturation flag first,
    ``clipped`` (·,) 1 where the motor limits clipped the rotor forces, ref (·, 6) the
    reference rows.
    """
    out[:] = np.nan
    if n < 2:
        return
    out[:12] = 0.0  # the fractions are set below
    span = (n - 1) * dt
    for k in range(n):
        w = 0.5 * dt if k == 0 or k == n - 1 else dt
        for a in range(3):
            e = X[k, a] - (SIG[k, 2] if a == 2 else ref[k, a])
            out[a] += w * e * e
            out[6 + a] = max(out[6 + a], abs(e))
    sat, motor = 0.0, 0.0
    for k in range(n - 1):
        out[3] += dt * SIG[k, 0] * SIG[k, 0]
        out[4] += dt * SIG[k, 1] * SIG[k, 1]
        out[5] += dt * U[k, 1] * U[k, 1]
        sat += SIG[k, 3]
        motor += clipped[k]
    for a in range(3):
        out[9 + a] = math.sqrt(out[a] / span)
    out[12] = sat / (n - 1)
    out[13] = motor / (n - 1)


@njit(cache=True, inline="always")
def accumulate(acc, pend, j, k, dt, e0, e1, e2, v1, v2, u2, sat, clipped):
    """Sample k of run j is recorded: add sample k − 1's terms (held in ``pend`` (·, 8)) to
    the sums ``acc`` (·, 14) and hold sample k's (errors [rad], v1, v2, u2 [N], the
    saturation and motor-clipping flags): ``tracking_metrics``'s additions in its order (the
    last sample's weight is known only when the run ends, hence the one-sample delay)."""
    if k > 0:
        w = 0.5 * dt if k == 1 else dt
        for a in range(3):
            acc[j, a] += w * pend[j, a] * pend[j, a]
        for a in range(3, 6):
            acc[j, a] += dt * pend[j, a] * pend[j, a]
        acc[j, 12] += pend[j, 6]
        acc[j, 13] += pend[j, 7]
    acc[j, 6] = max(acc[j, 6], abs(e0))
    acc[j, 7] = max(acc[j, 7], abs(e1))
    acc[j, 8] = max(acc[j, 8], abs(e2))
    pend[j, 0], pend[j, 1], pend[j, 2] = e0, e1, e2
    pend[j, 3], pend[j, 4], pend[j, 5], pend[j, 6], pend[j, 7] = v1, v2, u2, sat, clipped


@njit(cache=True, inline="always")
def finish(acc, pend, j, n_rec, dt, out):
    """``tracking_metrics`` of run j of ``n_rec`` recorded samples from its sums."""
    out[:] = np.nan
    if n_rec < 2:
        return
    for a in range(3):
        acc[j, a] += 0.5 * dt * pend[j, a] * pend[j, a]
    span = (n_rec - 1) * dt
    for a in range(9):
        out[a] = acc[j, a]
    for a in range(3):
        out[9 + a] = math.sqrt(out[a] / span)
    out[12] = acc[j, 12] / (n_rec - 1)
    out[13] = acc[j, 13] / (n_rec - 1)
