"""The safety supervisor of ``hil``: the engine's loss-of-control rule on what the rig
measures, and the clamp of the motor commands.

Each tick, on the measured state y (encoder angles, estimated rates) it applies the rule the
engine applies to a simulated run (``sim.engine.Limits``: the angle envelope |ε| ≤
max_roll, |θ| ≤ max_pitch; every |rate| ≤ max_rate; every tracking error ≤ max_error, e_θ
against the controller's θ*; at most max_stop_time on a joint stop of the scenario's
``extensions``), and clamps each rotor's command into the rig's limits. A violation is a
``Status`` (the run then stops with motors at zero and that status's message).
"""

from __future__ import annotations

import math

import numpy as np

from ..sim.status import Status


class Supervisor:
    """The rule of the module docstring for ``scenario`` at sample time ``dt`` [s]; an angle
    within ``stop_band`` [rad] of a stop counts as on it (the encoders' resolution)."""

    def __init__(self, scenario, dt: float, stop_band: tuple[float, float]):
        limits = scenario.limits
        self.max_roll, self.max_pitch = limits.max_roll, limits.max_pitch
        self.max_rate, self.max_error = limits.max_rate, limits.max_error
        self.stop_samples = limits.stop_samples(dt)
        self.limits = limits
        ext = scenario.extensions
        self.stops = (ext.roll_stops, ext.pitch_stops)
        self.band = stop_band
        self.since = [-1, -1]

    def state(self, y: np.ndarray, k: int) -> Status:
        """The envelope, rate and stop rules on the measured state y (6,) at sample k."""
        if not np.all(np.isfinite(y)):
            return Status.NON_FINITE_STATE
        if abs(y[0]) > self.max_roll:
            return Status.ROLL_BOUND
        if abs(y[2]) > self.max_pitch:
            return Status.PITCH_BOUND
        if np.any(np.abs(y[3:]) > self.max_rate):
            return Status.RATE_BOUND
        for axis, stops in enumerate(self.stops):
            angle = y[2 * axis]
            on = stops is not None and min(abs(angle - s) for s in stops) <= self.band[axis]
            if not on:
                self.since[axis] = -1
                continue
            if self.since[axis] < 0:
                self.since[axis] = k
            if k - self.since[axis] >= self.stop_samples:
                return Status.ROLL_STOP if axis == 0 else Status.PITCH_STOP
        return Status.COMPLETED

    def errors(self, y: np.ndarray, ref: np.ndarray, theta_star: float) -> Status:
        """The tracking-error rule (θ* [rad] from the controller)."""
        if abs(y[0] - ref[0]) > self.max_error:
            return Status.ROLL_ERROR
        if abs(y[1] - ref[1]) > self.max_error:
            return Status.YAW_ERROR
        if abs(y[2] - theta_star) > self.max_error:
            return Status.PITCH_ERROR
        return Status.COMPLETED

    def message(self, status: Status, k: int, dt: float) -> str:
        """The engine's message for ``status`` at sample k."""
        return self.limits.describe(status, k, dt)


def clamp(u1: float, u2: float, low: float, high: float) -> tuple[float, float, bool]:
    """(u1, u2) with each rotor force (u1 ± u2)/2 clamped into [low, high] [N], and whether
    the clamp acted."""
    front, back = 0.5 * (u1 + u2), 0.5 * (u1 - u2)
    f, b = min(max(front, low), high), min(max(back, low), high)
    if f == front and b == back:
        return u1, u2, False  # as the controller gave them, to the last bit
    return f + b, f - b, True


def finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)
