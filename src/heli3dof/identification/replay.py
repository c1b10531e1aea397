"""The plant replayed on recorded inputs: the compiled model of ``model.extensions`` (Eq. 1
with friction, rotor lag and gyroscopic terms; no new physics here) integrated over clips
of a record, each clip from its own initial state, for many parameter sets at once.

Samples are those of the concatenated segments of the records (after the delay shift); at a
segment's first sample the lagging rotors start at the command (as the engine's
``command_rotors`` does at k = 0) and at a clip's first sample the mechanical state is set to
the clip's initial state. ``replay_batch`` runs B parameter sets (plant vector ``P`` (B, 7),
extension vector ``EXT`` (B, ·), initial states ``X0`` (B, C, 6)) in parallel: the finite
differences of a Jacobian in one call.
"""

from __future__ import annotations

import numpy as np

from ..jit import njit, prange
from ..model.extensions import rk4_step_extended


@njit(cache=True)
def replay(p, ext, u, segment_start, clip_of, clip_start, x0, substeps, dt, out):
    """Angles (n, 3) [rad] into ``out`` of the plant ``p``, ``ext`` under the inputs ``u``
    (n, 2) [u1, u2 in N], held over each sample of ``dt`` [s] and integrated by ``substeps``
    RK4 steps; ``segment_start`` (n,) flags where the rotors restart, ``clip_of`` (n,) the
    clip of each sample and ``clip_start`` (n,) its first sample, ``x0`` (C, 6) the clips'
    initial states."""
    n = u.shape[0]
    z = np.zeros(8)
    work = np.empty((5, 8))
    tau = np.zeros(3)
    h = dt / substeps
    for k in range(n):
        front, back = 0.5 * (u[k, 0] + u[k, 1]), 0.5 * (u[k, 0] - u[k, 1])
        if segment_start[k]:
            z[6], z[7] = front, back
        if clip_start[k]:
            c = clip_of[k]
            for i in range(6):
                z[i] = x0[c, i]
        out[k, 0], out[k, 1], out[k, 2] = z[0], z[1], z[2]
        for _ in range(substeps):
            rk4_step_extended(z, front, back, tau, p, ext, h, work)


@njit(cache=True, parallel=True)
def replay_batch(P, EXT, u, segment_start, clip_of, clip_start, X0, substeps, dt, out):
    """``replay`` for B parameter sets: P (B, 7), EXT (B, ·), X0 (B, C, 6), out (B, n, 3)."""
    for b in prange(P.shape[0]):
        replay(P[b], EXT[b], u, segment_start, clip_of, clip_start, X0[b], substeps, dt, out[b])
