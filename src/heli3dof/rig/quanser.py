"""The ``quanser://CARD/ID[?options]`` backend: a helicopter on a Quanser HIL card through
Quanser's Python HIL API (``quanser.hardware``, part of the Quanser SDK; not on PyPI, so it
is imported only when this backend opens).

``quanser://q8_usb/0`` is card type q8_usb, identifier 0; a virtual rig is
``quanser://q8_usb/0@tcpip://localhost:18950``. Options (``?key=value&…``):

- ``encoders=E,P,T``: the encoder channels of elevation ε, travel ψ, pitch θ (default 2,0,1);
- ``counts=4096,8192,4096``: their counts per revolution;
- ``signs=1,1,1``: +1 or −1 per encoder, so that each angle grows the way the model's does;
- ``offsets=0,0,0``: the angle [rad] of each axis where its counts were zeroed (the arm's
  resting pose when the run starts: e.g. elevation on its lower stop);
- ``outputs=0,1``: the analog output channels of the front and back motors;
- ``output_signs=1,1``: +1 or −1 per output (positive voltage lifts);
- ``gain=1``: the amplifier's gain [V/V] (the card writes motor volts / gain);
- ``vmax=24``: the motors' voltage limit [V] (the command is clamped to ±vmax);
- ``watchdog=0.1``: the board watchdog's timeout [s].

On ``open``: outputs to zero, the watchdog's expiration state set to zero on those outputs,
the encoders zeroed, the watchdog started, and a hardware-clocked encoder reader task
started at fs (its blocking ``task_read_encoder`` paces the loop). ``write`` reloads the
watchdog, then writes the motor voltages V = F / K_f (K_f the scenario's
``extensions.thrust_constant`` [N/V]); ``safe`` writes zeros; ``close`` stops and deletes the
task, stops the watchdog and closes the card.
"""

from __future__ import annotations

import math
import urllib.parse
from typing import Any

import numpy as np

from ..errors import ConfigError
from .base import LinkLost, Measurement, Rig, RigInfo

OPTIONS = {
    "encoders": (3, int, (2, 0, 1)),
    "counts": (3, int, (4096, 8192, 4096)),
    "signs": (3, int, (1, 1, 1)),
    "offsets": (3, float, (0.0, 0.0, 0.0)),
    "outputs": (2, int, (0, 1)),
    "output_signs": (2, int, (1, 1)),
    "gain": (1, float, (1.0,)),
    "vmax": (1, float, (24.0,)),
    "watchdog": (1, float, (0.1,)),
}
INSTALL = (
    "quanser:// needs Quanser's Python HIL API (the module quanser.hardware), which is not on "
    "PyPI: install the Quanser SDK and its Python packages (docs/rig.md, 'Quanser hardware')"
)


def _option(key: str, text: str):
    n, kind, _ = OPTIONS[key]
    try:
        values = tuple(kind(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != n or not all(math.isfinite(v) for v in values):
        raise ConfigError(f"quanser option {key}={text!r}: expected {n} {kind.__name__} value(s)")
    if key in ("signs", "output_signs") and any(v not in (1, -1) for v in values):
        raise ConfigError(f"quanser option {key}={text!r}: each sign is 1 or -1")
    if key in ("counts", "gain", "vmax", "watchdog") and min(values) <= 0:
        raise ConfigError(f"quanser option {key}={text!r}: must be > 0")
    if key in ("encoders", "outputs") and (min(values) < 0 or len(set(values)) != n):
        raise ConfigError(f"quanser option {key}={text!r}: distinct channel numbers >= 0")
    return values


class QuanserRig(Rig):
    """A helicopter on a Quanser HIL card (see the module docstring)."""

    paced = True
    # the OPTIONS, set by __init__
    encoders: tuple[int, int, int]
    counts: tuple[int, int, int]
    signs: tuple[int, int, int]
    offsets: tuple[float, float, float]
    outputs: tuple[int, int]
    output_signs: tuple[int, int]
    gain: tuple[float]
    vmax: tuple[float]
    watchdog: tuple[float]

    def __init__(self, card_type: str, identifier: str, **options):
        self.card_type, self.identifier = card_type, identifier
        self.uri = f"quanser://{card_type}/{identifier}"
        for key, (_, _, default) in OPTIONS.items():
            setattr(self, key, options.get(key, default))
        # quanser.hardware's HIL card and encoder task (the SDK has no type information)
        self.card: Any = None
        self.task: Any = None
        self.k = 0

    @classmethod
    def from_uri(cls, uri: str) -> QuanserRig:
        rest = uri.split("://", 1)[1]
        rest, _, query = rest.partition("?")
        card_type, _, identifier = rest.partition("/")
        if not card_type or not identifier:
            raise ConfigError(
                f"--rig {uri!r}: expected quanser://CARD/ID (e.g. quanser://q8_usb/0)"
            )
        options = {}
        for key, values in urllib.parse.parse_qs(query, keep_blank_values=True).items():
            if key not in OPTIONS:
                raise ConfigError(
                    f"--rig {uri!r}: unknown option {key!r}; valid: {sorted(OPTIONS)}"
                )
            options[key] = _option(key, values[-1])
        return cls(card_type, identifier, **options)

    def open(self, fs: float) -> RigInfo:
        try:
            from quanser.hardware import HIL, Clock
        except ImportError:
            raise ConfigError(INSTALL) from None
        if self.thrust_constant is None:
            raise ConfigError(
                f"{self.uri} takes motor voltages: the scenario needs extensions."
                "thrust_constant [N/V] (e.g. the quanser-nominal preset)"
            )
        self._outputs = np.asarray(self.outputs, np.uint32)
        self._encoders = np.asarray(self.encoders, np.uint32)
        self._volts = np.zeros(2)
        self._counts = np.zeros(3, np.int32)
        self._scale = np.asarray(self.signs) * 2.0 * math.pi / np.asarray(self.counts, float)
        self.card = HIL()
        try:
            self.card.open(self.card_type, self.identifier)
            self.card.write_analog(self._outputs, 2, self._volts)
            self.card.watchdog_set_analog_expiration_state(self._outputs, 2, np.zeros(2))
            self.card.set_encoder_counts(self._encoders, 3, self._counts)
            self.card.watchdog_start(self.watchdog[0])
            buffer = max(2, math.ceil(0.1 * fs))
            self.task = self.card.task_create_encoder_reader(buffer, self._encoders, 3)
            self.card.task_start(self.task, Clock.HARDWARE_CLOCK_0, fs, HIL.INFINITE)
        except Exception as exc:
            self.close()
            text = exc.get_error_message() if hasattr(exc, "get_error_message") else str(exc)
            raise ConfigError(f"{self.uri}: {text}") from None
        self.k = 0
        self.fs = fs
        vmax = self.vmax[0]
        c1, c2, c3 = self.counts
        return RigInfo(fs, 1.0 / fs, (c1, c2, c3), "V", (-vmax, vmax))

    def read(self, timeout: float) -> Measurement:
        """The card's next sample (the task's clock: ``timeout`` is not needed)."""
        try:
            got = self.card.task_read_encoder(self.task, 1, self._counts)
        except Exception as exc:
            raise LinkLost(f"{self.uri}: {exc}") from None
        if got < 1:
            raise LinkLost(f"{self.uri}: the encoder task stopped")
        e, p, t = (int(c) for c in self._counts)
        counts = (e, p, t)
        angles = self._counts * self._scale + np.asarray(self.offsets)
        m = Measurement(self.k, self.k / self.fs, angles, counts)
        self.k += 1
        return m

    def write(self, u1: float, u2: float) -> None:
        front, back = 0.5 * (u1 + u2), 0.5 * (u1 - u2)
        vmax, kf = self.vmax[0], self.thrust_constant
        motor = np.clip(np.array([front, back]) / kf, -vmax, vmax)
        self._volts[:] = motor * np.asarray(self.output_signs) / self.gain[0]
        self.card.watchdog_reload()
        self.card.write_analog(self._outputs, 2, self._volts)

    def safe(self) -> None:
        if self.card is not None:
            self._volts[:] = 0.0
            self.card.write_analog(self._outputs, 2, self._volts)

    def close(self) -> None:
        card, task = self.card, self.task
        self.card = self.task = None
        if card is None:
            return
        try:
            if task is not None:
                card.task_stop(task)
                card.task_delete(task)
            card.watchdog_stop()
        finally:
            card.close()
