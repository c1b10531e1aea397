"""The rig interface: what ``hil`` needs of a helicopter it drives, simulated or real.

A ``Rig`` is opened for a sample rate, then each sample ``read()`` gives a ``Measurement``
(the rig's time, the encoder angles from counts, status bits) and ``write(u1, u2)`` sends the
controller's inputs [N] (the backend turns them into its motor commands: rotor forces
F_f, F_b = (u1 ± u2)/2 [N], or motor voltages F / K_f [V]); ``safe()`` turns the motors off
and ``close()`` releases the rig. ``session(rig)`` is the context manager that calls
``safe()`` on every way out: the normal end, an exception, Ctrl-C, SIGTERM (turned into
``Terminated``) and a lost link (``LinkLost``).
"""

from __future__ import annotations

import contextlib
import math
import signal
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError, Heli3dofError


class LinkLost(Heli3dofError):
    """No measurement from the rig in time."""


class Terminated(BaseException):
    """SIGTERM arrived (a BaseException, like KeyboardInterrupt, so no handler swallows it)."""


@dataclass(frozen=True)
class Measurement:
    """One sample of the rig: ``seq`` its sample number, ``t`` the rig's time [s], ``angles``
    (ε, ψ, θ) [rad] from ``counts`` (the encoders' counts), ``status`` the protocol's bits
    (``protocol.STATUS_NAMES``)."""

    seq: int
    t: float
    angles: np.ndarray
    counts: tuple[int, int, int]
    status: int = 0


@dataclass(frozen=True)
class RigInfo:
    """What a rig says of itself: the sample rate it serves [Hz], the wall time of one of its
    samples [s] (1 / fs on hardware; dt / R on a simulated rig at real-time factor R), its
    encoders' counts per revolution (ε, ψ, θ), the unit of its motor commands ("N" or "V")
    and their limits (per motor, in that unit)."""

    fs: float
    period: float
    counts_per_rev: tuple[int, int, int]
    unit: str = "N"
    limits: tuple[float, float] = (-math.inf, math.inf)


class Rig:
    """A rig backend (see the module docstring). ``open(fs)`` returns its ``RigInfo``."""

    uri: str = ""
    #: True: ``read`` blocks until the rig's next sample, so the rig's clock paces the loop
    #: (a rig streaming on its own clock, a hardware-clocked task); False: the host sleeps to
    #: its own deadlines and ``read`` returns the current sample at once.
    paced: bool = True
    #: K_f [N/V] to turn forces into the voltages of a rig that takes voltages (set by hil).
    thrust_constant: float | None = None

    def open(self, fs: float) -> RigInfo:  # pragma: no cover - the interface
        raise NotImplementedError

    def read(self, timeout: float) -> Measurement:  # pragma: no cover
        """The next measurement, waiting at most ``timeout`` [s] (``LinkLost`` after)."""
        raise NotImplementedError

    def write(self, u1: float, u2: float) -> None:  # pragma: no cover
        raise NotImplementedError

    def safe(self) -> None:  # pragma: no cover
        raise NotImplementedError

    def close(self) -> None:  # pragma: no cover
        raise NotImplementedError

    def drops(self) -> dict[str, int]:
        """Frames dropped, by reason (backends without frames: none)."""
        return {}


def _terminate(signum, frame):
    raise Terminated(f"signal {signum}")


@contextlib.contextmanager
def session(rig: Rig, fs: float):
    """``rig`` opened at ``fs`` [Hz] (yields its ``RigInfo``); on every way out its motors go
    off (``safe``) and it is closed. SIGTERM raises ``Terminated`` inside (main thread only)."""
    previous = None
    with contextlib.suppress(ValueError):  # not the main thread: leave the handler
        previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        info = rig.open(fs)
        try:
            yield info
        finally:
            try:
                rig.safe()
            finally:
                rig.close()
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def open_rig(uri: str) -> Rig:
    """The backend for ``uri``: udp://HOST:PORT or quanser://CARD/ID[?options]."""
    if not isinstance(uri, str) or "://" not in uri:
        raise ConfigError(f"--rig {uri!r} is not a rig URI; valid: udp://HOST:PORT, "
                          "quanser://CARD/ID")  # fmt: skip
    scheme = uri.split("://", 1)[0]
    if scheme == "udp":
        from .udp import UdpRig

        return UdpRig.from_uri(uri)
    if scheme == "quanser":
        from .quanser import QuanserRig

        return QuanserRig.from_uri(uri)
    raise ConfigError(f"--rig {uri!r}: unknown scheme {scheme!r}; valid: udp, quanser")
