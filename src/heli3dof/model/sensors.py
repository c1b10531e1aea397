"""What the controller can measure: encoder angles (quantised, noisy, delayed) and estimated rates.

Each sample, the measured angle of axis a is

    m_a = q_a · round((angle_a + offset_a + n_a) / q_a),   q_a = 2π / counts_per_rev_a

taken ``delay`` samples late (before that, the first measurement); n_a is Gaussian with the
axis's ``noise_std`` [rad], drawn from the run's seed. The rates the controller gets come from
``rates``:

- ``exact``: the true rates, delayed with the angles (the paper's assumption; hardware has
  no such signal);
- ``difference``: backward difference (m_k − m_{k−1})/dt through a first-order low-pass of
  ``bandwidth`` [rad/s], r_k = r_{k−1} + α (Δm/dt − r_{k−1}), α = 1 − exp(−bandwidth · dt);
- ``levant``: Levant's robust exact differentiator (Automatica 34(3), 1998), first order,
  z0' = −1.5 √L |z0 − m|^½ sign(z0 − m) + z1, z1' = −1.1 L sign(z0 − m), forward Euler at the
  sample rate, L = ``levant_gain`` [rad/s²] a bound on |angle''|; the rate is z1 (the
  default L = 10 is below the ≈ 75 rad/s² the pitch reaches at |u2| = 20 N: a trade-off
  against the chattering ≈ 1.1 L dt of the sampled differentiator);
- ``kalman``: per axis, the steady-state Kalman filter of the constant-velocity model
  (white acceleration of PSD ``kalman_accel_psd`` [rad²/s³]; measurement variance q²/12 + σ²);
  the controller then gets the filtered angle and rate. It needs no plant parameters.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ..errors import ConfigError
from ..jit import inline_njit, njit
from ..layout import Layout
from ..validate import choice, integer, number, number_tuple

RATE_ESTIMATORS = ("exact", "difference", "levant", "kalman")
#: ``Sensors.vector(dt)``: whether the controller sees anything but the true state, the angle
#: resolution per axis [rad], the delay [samples], the rate estimator (index into
#: RATE_ESTIMATORS), the low-pass coefficient α, Levant's L and the Kalman gains per axis.
VECTOR = Layout(
    "sensors", ("on", 1), ("quantum", 3), ("delay", 1), ("rates", 1), ("alpha", 1),
    ("levant_gain", 1), ("kalman_gains", 6),
)  # fmt: skip
#: Estimator state: the previous measured angles, the filtered rates, the two states of the
#: Levant or Kalman estimator per axis, the first-sample flag.
ESTIMATOR = Layout(
    "rate estimator", ("previous", 3), ("rate", 3), ("z0", 3), ("z1", 3), ("started", 1)
)
_ON, _QUANTUM, _DELAY, _KIND, _ALPHA, _LEVANT, _KALMAN = (VECTOR.at(f) for f in VECTOR.names)
_PREV, _RATE, _Z0, _Z1, _STARTED = (ESTIMATOR.at(f) for f in ESTIMATOR.names)
_EST_SIZE = ESTIMATOR.size
_DIFFERENCE, _LEVANT_KIND, _KALMAN_KIND = (
    RATE_ESTIMATORS.index(k) for k in ("difference", "levant", "kalman")
)


@dataclass(frozen=True)
class Sensors:
    """Encoders and rate estimation; the defaults are the paper's ideal full-state feedback.

    counts_per_rev: per axis (ε, ψ, θ), 0 for an exact angle; noise_std [rad] per axis;
    delay [samples]; rates: one of RATE_ESTIMATORS with its parameter (``bandwidth`` [rad/s],
    ``levant_gain`` [rad/s²], ``kalman_accel_psd`` [rad²/s³]).
    """

    counts_per_rev: tuple[int, int, int] = (0, 0, 0)
    noise_std: tuple[float, float, float] = (0.0, 0.0, 0.0)
    delay: int = 0
    rates: str = "exact"
    bandwidth: float = 60.0
    levant_gain: float = 10.0
    kalman_accel_psd: float = 50.0

    def __post_init__(self):
        counts = self.counts_per_rev
        if isinstance(counts, str) or not isinstance(counts, list | tuple) or len(counts) != 3:
            raise ConfigError(f"sensors.counts_per_rev needs 3 integers, got {counts!r}")
        checked = tuple(integer(c, f"sensors.counts_per_rev[{i}]") for i, c in enumerate(counts))
        object.__setattr__(self, "counts_per_rev", checked)
        noise = number_tuple(self.noise_std, "sensors.noise_std", 3, nonneg=True)
        object.__setattr__(self, "noise_std", noise)
        object.__setattr__(self, "delay", integer(self.delay, "sensors.delay"))
        choice(self.rates, "sensors.rates", RATE_ESTIMATORS)
        for name in ("bandwidth", "levant_gain", "kalman_accel_psd"):
            object.__setattr__(
                self, name, number(getattr(self, name), f"sensors.{name}", positive=True)
            )

    @property
    def active(self) -> bool:
        """Whether the controller sees anything but the true state."""
        return (
            any(self.counts_per_rev) or any(self.noise_std) or self.delay > 0
            or self.rates != "exact"
        )  # fmt: skip

    def quanta(self) -> tuple[float, ...]:
        """Angle resolution per axis [rad] (0: exact)."""
        return tuple(2.0 * math.pi / c if c else 0.0 for c in self.counts_per_rev)

    def kalman_gains(self, dt: float) -> np.ndarray:
        """(3, 2) steady-state Kalman gains [angle, rate] per axis for sample time ``dt``."""
        a = np.array([[1.0, dt], [0.0, 1.0]])
        c = np.array([[1.0, 0.0]])
        q = self.kalman_accel_psd * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
        gains = np.zeros((3, 2))
        for axis, (quantum, sigma) in enumerate(zip(self.quanta(), self.noise_std, strict=True)):
            r = max(quantum**2 / 12 + sigma**2, 1e-14)
            what = f"sensors.kalman_accel_psd {self.kalman_accel_psd:g} (axis {axis})"
            gains[axis] = steady_kalman_gain(a, c, q, r, what)
        return gains

    def vector(self, dt: float) -> np.ndarray:
        """Parameters for the compiled measurement (``VECTOR``)."""
        gains = self.kalman_gains(dt).ravel() if self.rates == "kalman" else np.zeros(6)
        return VECTOR.pack(
            on=float(self.active), quantum=self.quanta(), delay=self.delay,
            rates=RATE_ESTIMATORS.index(self.rates), alpha=1.0 - math.exp(-self.bandwidth * dt),
            levant_gain=self.levant_gain, kalman_gains=gains,
        )  # fmt: skip

    def noise(self, n: int, seed: int) -> np.ndarray:
        """(n, 3) angle noise [rad] for a run of n samples from ``seed`` ((1, 3) zeros if none)."""
        if not any(self.noise_std):
            return np.zeros((1, 3))
        rng = np.random.default_rng(np.random.SeedSequence(seed))
        return rng.standard_normal((n, 3)) * np.asarray(self.noise_std)


def steady_kalman_gain(a, c, q, r: float, what: str) -> np.ndarray:
    """The steady-state Kalman gain (n,) of x⁺ = a x + w, y = c x + v (cov(w) = q,
    var(v) = r), from the a priori covariance of the discrete Riccati equation; a
    ConfigError naming ``what`` if there is no finite one."""
    rr = np.array([[r]])
    try:
        with warnings.catch_warnings():  # degenerate weights: the ConfigError below says it
            warnings.simplefilter("ignore", RuntimeWarning)
            p = scipy.linalg.solve_discrete_are(a.T, c.T, q, rr)
            gain = (p @ c.T / (c @ p @ c.T + rr)).ravel()
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise ConfigError(f"{what}: no steady-state Kalman filter ({exc})") from None
    if not np.all(np.isfinite(gain)):
        raise ConfigError(f"{what}: no steady-state Kalman filter (non-finite gain)")
    return gain


@njit(cache=True)
def sensor_buffers(sens):
    """Fresh estimator state (ESTIMATOR) and delay line (delay + 1, 6: measured angles and
    true rates) for ``sens``."""
    return np.zeros(_EST_SIZE), np.zeros((int(sens[_DELAY]) + 1, 6))


@inline_njit
def _sign(x):
    return 1.0 if x > 0 else (-1.0 if x < 0 else 0.0)


@njit(cache=True)
def sense(y, k, sens, noise, est, line, dt):
    """Turn the true (offset) state ``y`` (6,) at sample k into what the controller sees,
    in place; ``est`` and ``line`` carry the estimator state and the delay line."""
    if sens[_ON] == 0.0:
        return
    slots = line.shape[0]
    for a in range(3):
        m = y[a] + noise[k % noise.shape[0], a]
        q = sens[_QUANTUM + a]
        if q > 0.0:
            m = q * math.floor(m / q + 0.5)
        line[k % slots, a], line[k % slots, 3 + a] = m, y[3 + a]
    delay = int(sens[_DELAY])
    read = (k - delay) % slots if k >= delay else 0
    kind = int(sens[_KIND])
    started = est[_STARTED] != 0.0
    for a in range(3):
        m = line[read, a]
        angle, rate = m, line[read, 3 + a]  # exact rates are delayed with the angles
        if kind == _DIFFERENCE:
            r = est[_RATE + a] + sens[_ALPHA] * ((m - est[_PREV + a]) / dt - est[_RATE + a])
            rate = r if started else 0.0
            est[_RATE + a] = rate
        elif kind == _LEVANT_KIND:
            if not started:
                est[_Z0 + a], est[_Z1 + a] = m, 0.0
            else:
                e = est[_Z0 + a] - m
                gain = sens[_LEVANT]
                z1 = est[_Z1 + a]
                est[_Z0 + a] += dt * (-1.5 * math.sqrt(gain * abs(e)) * _sign(e) + z1)
                est[_Z1 + a] = z1 - dt * 1.1 * gain * _sign(e)
            rate = est[_Z1 + a]
        elif kind == _KALMAN_KIND:  # steady-state, constant-velocity model
            if not started:
                est[_Z0 + a], est[_Z1 + a] = m, 0.0
            else:
                predicted = est[_Z0 + a] + dt * est[_Z1 + a]
                innovation = m - predicted
                est[_Z0 + a] = predicted + sens[_KALMAN + 2 * a] * innovation
                est[_Z1 + a] += sens[_KALMAN + 2 * a + 1] * innovation
            angle, rate = est[_Z0 + a], est[_Z1 + a]
        est[_PREV + a] = m
        y[a], y[3 + a] = angle, rate
    est[_STARTED] = 1.0
