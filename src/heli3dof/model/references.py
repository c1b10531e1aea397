"""Reference trajectories for roll ε* and yaw ψ* with analytic first and second derivatives.

An axis reference is a sum of components: ``Steps`` (level changes through the critically
damped filter ω_n² / (s + ω_n)², as in Fig. 3) and ``Sine``. ``Reference.sample(t)`` returns
an array (len(t), 6) with columns [ε*, ψ*, ε̇*, ψ̇*, ε̈*, ψ̈*].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from ..validate import number, number_tuple


@dataclass(frozen=True)
class Steps:
    """Piecewise-constant targets ``levels[i]`` from ``times[i]`` [s], filtered by
    ω_n²/(s+ω_n)² with ``omega_n`` [rad/s]; the level before the first step is ``initial`` [rad]."""

    times: tuple[float, ...]
    levels: tuple[float, ...]
    omega_n: float = 2.0
    initial: float = 0.0

    def __post_init__(self):
        times = number_tuple(self.times, "steps.times", nonneg=True)
        levels = number_tuple(self.levels, "steps.levels")
        if len(times) != len(levels):
            raise ConfigError(
                f"steps.times and steps.levels must have equal lengths, got {len(times)} and "
                f"{len(levels)}"
            )
        if any(b < a for a, b in zip(times, times[1:], strict=False)):
            raise ConfigError(f"steps.times must be non-decreasing, got {list(times)}")
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "levels", levels)
        object.__setattr__(self, "omega_n", number(self.omega_n, "steps.omega_n", positive=True))
        object.__setattr__(self, "initial", number(self.initial, "steps.initial"))

    def sample(self, t: np.ndarray) -> np.ndarray:
        """(3, len(t)): value, first and second derivative."""
        w = self.omega_n
        out = np.zeros((3, t.size))
        out[0] = self.initial
        previous = self.initial
        ordered = t.size < 2 or bool(np.all(t[1:] >= t[:-1]))
        for t0, level in zip(self.times, self.levels, strict=True):
            jump, previous = level - previous, level
            # The samples at or after t0: a slice of a sorted grid (the engine's), else a mask.
            on: slice | np.ndarray
            off: slice | np.ndarray
            if ordered:
                start = int(np.searchsorted(t, t0, "left"))
                on, off = slice(start, None), slice(0, start)
            else:
                on = t >= t0
                off = ~on
            tau = t[on] - t0
            decay = np.exp(-w * tau)
            out[0, on] += jump * (1.0 - (1.0 + w * tau) * decay)
            out[1, on] += jump * w * w * tau * decay
            out[2, on] += jump * w * w * (1.0 - w * tau) * decay
            out[:, off] += 0.0  # as before the step: -0.0 + 0.0 is +0.0
        return out


@dataclass(frozen=True)
class Sine:
    """``amplitude`` sin(``frequency`` t + ``phase``) + ``offset`` [rad, rad/s, rad, rad]."""

    amplitude: float
    frequency: float
    phase: float = 0.0
    offset: float = 0.0

    def __post_init__(self):
        for name in ("amplitude", "frequency", "phase", "offset"):
            value = number(getattr(self, name), f"sine.{name}", positive=name == "frequency")
            object.__setattr__(self, name, value)

    def sample(self, t: np.ndarray) -> np.ndarray:
        a, w = self.amplitude, self.frequency
        arg = w * t + self.phase
        return np.stack(
            [a * np.sin(arg) + self.offset, a * w * np.cos(arg), -a * w * w * np.sin(arg)]
        )


Component = Steps | Sine


@dataclass(frozen=True)
class Reference:
    """Roll and yaw references, each a tuple of summed components (empty: zero)."""

    eps: tuple[Component, ...] = ()
    psi: tuple[Component, ...] = ()

    def sample(self, t) -> np.ndarray:
        """Array (len(t), 6): [ε*, ψ*, ε̇*, ψ̇*, ε̈*, ψ̈*] at times ``t`` [s]."""
        t = np.asarray(t, dtype=float)
        out = np.zeros((t.size, 6))
        for axis, components in enumerate((self.eps, self.psi)):
            for component in components:
                value, rate, accel = component.sample(t)
                out[:, axis] += value
                out[:, 2 + axis] += rate
                out[:, 4 + axis] += accel
        return out

    def step_times(self, axis: str | None = None) -> list[float]:
        """Times of the level changes of ``axis`` ("eps" or "psi"; both if None)."""
        components = (*self.eps, *self.psi) if axis is None else getattr(self, axis)
        return sorted({t for c in components if isinstance(c, Steps) for t in c.times})
