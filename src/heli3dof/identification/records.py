"""What a rig records, read from the CSV a run writes (``heli3dof run … --out D``) or a rig's
log in the same columns: the time ``t`` [s], the measured angles ``y_eps``, ``y_psi``,
``y_theta`` [rad] and the inputs applied, ``u1``, ``u2`` [N] (or the rotor forces ``F_front``,
``F_back`` [N]). A record of the ideal plant with exact sensors has no ``y_*`` columns: its
``eps``, ``psi``, ``theta`` are then what was measured. Nothing else of the file is read (no
true state, no plant, no JSON summary), so a rig's log and a simulation are treated alike.

``usable`` splits a record into contiguous segments: at gaps in ``t`` and at rows with a
non-finite value (each a stated warning), and it ends a record where control was lost (the
arm past ``LOSS_ANGLE`` or held still on a stop while the inputs move), again with a warning.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ConfigError, warn

ANGLES = ("y_eps", "y_psi", "y_theta")
EXACT_ANGLES = ("eps", "psi", "theta")
INPUTS = ("u1", "u2")
FORCES = ("F_front", "F_back")
#: |ε| or |θ| beyond which a record is taken to have lost control [rad].
LOSS_ANGLE = 1.2
#: An angle held within one encoder count this long while the inputs move is an arm resting
#: on a stop [s].
HELD_TIME = 0.5
#: Time left out around a stop contact [s].
STOP_MARGIN = 0.3
#: Largest record read [bytes].
MAX_RECORD_SIZE = 200_000_000


@dataclass(frozen=True)
class Record:
    """One record: its name, sample time dt [s], times t (n,) [s], measured angles y (n, 3)
    [rad] and applied inputs u (n, 2) [u1, u2 in N]."""

    name: str
    dt: float
    t: np.ndarray
    y: np.ndarray
    u: np.ndarray

    @property
    def fs(self) -> float:
        return 1.0 / self.dt


@dataclass(frozen=True)
class Segment:
    """A contiguous stretch of a record: samples [start, stop) of ``record``."""

    record: int
    start: int
    stop: int


def _header(path: Path) -> list[str]:
    with path.open(encoding="utf-8", errors="replace") as fh:
        line = fh.readline()
    return [c.strip() for c in line.strip().split(",")]


def read_record(path, name: str | None = None) -> Record:
    """The record in the CSV ``path`` (see the module docstring); a missing file, missing
    columns, too few rows or an irregular time axis are ``ConfigError`` naming the file."""
    path = Path(path)
    name = name or path.stem
    if not path.is_file():
        raise ConfigError(f"record {str(path)!r} does not exist or is not a file")
    if path.stat().st_size > MAX_RECORD_SIZE:
        raise ConfigError(f"record {str(path)!r} is over {MAX_RECORD_SIZE} bytes")
    cols = _header(path)
    angles = ANGLES
    if not all(c in cols for c in ANGLES) and any(c in cols for c in EXACT_ANGLES):
        angles = EXACT_ANGLES
    inputs = (
        FORCES if all(c in cols for c in FORCES) and not all(c in cols for c in INPUTS) else INPUTS
    )
    need = ["t", *angles, *inputs]
    missing = [c for c in need if c not in cols]
    if missing:
        raise ConfigError(
            f"record {str(path)!r} lacks column(s) {missing}; a record needs t, the measured "
            f"angles {list(ANGLES)} (or {list(EXACT_ANGLES)}) and the inputs {list(INPUTS)} "
            f"(or {list(FORCES)})"
        )
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            use = [cols.index(c) for c in need]
            data = np.genfromtxt(path, delimiter=",", skip_header=1, usecols=use, dtype=float,
                                 invalid_raise=False)  # fmt: skip
    except ValueError as exc:
        raise ConfigError(f"record {str(path)!r}: cannot read it as CSV ({exc})") from None
    data = np.atleast_2d(data)
    if data.shape[0] < 10 or data.shape[1] != len(need):
        raise ConfigError(f"record {str(path)!r} has {data.shape[0]} rows; at least 10 needed")
    t = data[:, 0]
    y = data[:, 1:4]
    u = data[:, 4:6]
    if inputs == FORCES:
        u = np.column_stack([u[:, 0] + u[:, 1], u[:, 0] - u[:, 1]])
    steps = np.diff(t[np.isfinite(t)])
    if steps.size == 0 or not np.any(steps > 0):
        raise ConfigError(f"record {str(path)!r}: column t does not increase")
    dt = float(np.median(steps[steps > 0]))
    if np.any(steps <= 0):
        bad = int(np.argmax(steps <= 0)) + 1
        raise ConfigError(f"record {str(path)!r}: t does not increase at row {bad + 1}")
    return Record(name, dt, t, y, u)


def read_records(paths) -> list[Record]:
    """The records of ``paths``, checked to share one sample rate (else ``ConfigError``)."""
    paths = list(paths)
    if not paths:
        raise ConfigError("no records given: name at least one CSV file")
    records = [read_record(p) for p in paths]
    rates = {r.name: round(r.fs, 6) for r in records}
    if len(set(rates.values())) > 1:
        raise ConfigError(
            f"records have different sample rates {rates} [Hz]; identify needs one rate "
            f"(resample the records, or identify them separately)"
        )
    return records


def loss_of_control(record: Record) -> int | None:
    """The first sample of ``record`` after which control was lost (None if it kept it):
    |ε| or |θ| past ``LOSS_ANGLE``, or ε or θ held still for ``HELD_TIME`` (within two
    encoder counts and the noise) at the edge of its recorded range while that axis's input
    swept more than a tenth of its range (an arm on a stop, the controller winding up).
    The sample where that began."""
    y, u, n = record.y, record.u, record.t.size
    finite = np.all(np.isfinite(y), axis=1)
    past = np.flatnonzero(
        finite & ((np.abs(y[:, 0]) > LOSS_ANGLE) | (np.abs(y[:, 2]) > LOSS_ANGLE))
    )
    first = int(past[0]) if past.size else None
    window = max(2, int(round(HELD_TIME / record.dt)))
    if n <= window:
        return first
    for axis, inp in ((0, 0), (2, 1)):
        a = y[:, axis]
        span = _moving_span(a, window)
        swing = _moving_span(u[:, inp], window)
        total = float(np.nanmax(u[:, inp]) - np.nanmin(u[:, inp]))
        # the noise from the median third difference (a mean counts the fast transients
        # of a well-controlled pitch as noise and takes its swings for a hold)
        noise = float(1.4826 * np.nanmedian(np.abs(np.diff(a, 3))) / np.sqrt(20.0))
        still = max(2.0 * _quantum(a), 6.0 * noise, 1e-6)
        lo, hi = np.nanmin(a), np.nanmax(a)
        start = a[: span.size]
        edge = (start <= lo + still) | (start >= hi - still)  # a stop is where the arm went last
        held = np.flatnonzero((span <= still) & edge & (swing > 0.1 * total) & (total > 0))
        if held.size and (first is None or held[0] < first):
            first = int(held[0])
    return first


def stop_contacts(record: Record, near: float = 0.01, apart: float = 0.2) -> np.ndarray:
    """(n,) flags of samples where ε or θ is within ``near`` [rad] of its recorded extreme,
    when the record reaches that extreme in two episodes or more ``apart`` [s] (an arm that
    hits a joint stop; a smooth peak is reached once). The model has no stops."""
    n = record.t.size
    out = np.zeros(n, bool)
    for axis in (0, 2):
        a = record.y[:, axis]
        finite = np.isfinite(a)
        if not finite.any():
            continue
        for side in (np.nanmax(a), np.nanmin(a)):
            at = finite & (np.abs(a - side) <= near)
            k = np.flatnonzero(at)
            if k.size and np.any(np.diff(k) * record.dt > apart):
                out |= at
    return out


def _moving_span(a: np.ndarray, window: int) -> np.ndarray:
    """max − min of ``a`` over each window of ``window`` samples (len(a) − window + 1,)."""
    from numpy.lib.stride_tricks import sliding_window_view

    v = sliding_window_view(np.nan_to_num(a, nan=np.inf), window)
    return v.max(axis=1) - v.min(axis=1)


def _quantum(a: np.ndarray) -> float:
    """The smallest step between distinct values of ``a`` (an encoder's count) [rad]."""
    d = np.abs(np.diff(a[np.isfinite(a)]))
    d = d[d > 1e-12]
    return float(np.min(d)) if d.size else 0.0


def usable(records: list[Record], min_samples: int = 50) -> list[Segment]:
    """The contiguous, finite stretches of ``records`` before any loss of control, each at
    least ``min_samples`` long; what is left out is said in a ``Heli3dofWarning``."""
    out = []
    for i, r in enumerate(records):
        n = r.t.size
        lost = loss_of_control(r)
        if lost is not None:
            end = max(0, lost - int(round(HELD_TIME / r.dt)))
            warn(f"record {r.name!r} lost control at t = {r.t[lost]:.2f} s (the arm left "
                 f"|angle| < {LOSS_ANGLE} rad or rested on a stop); fitted up to "
                 f"t = {r.t[max(end - 1, 0)]:.2f} s")  # fmt: skip
            n = end
        nonfinite = ~(np.all(np.isfinite(r.y[:n]), axis=1) & np.all(np.isfinite(r.u[:n]), axis=1))
        bad = nonfinite.copy()
        contact = stop_contacts(Record(r.name, r.dt, r.t[:n], r.y[:n], r.u[:n]))
        if contact.any():
            margin = int(round(STOP_MARGIN / r.dt))
            near = np.convolve(contact, np.ones(2 * margin + 1), mode="same") > 0
            warn(f"record {r.name!r}: the arm reaches the same extreme angle again and again "
                 f"(a joint stop, {int(contact.sum())} samples, first at "
                 f"t = {r.t[np.argmax(contact)]:.2f} s); those stretches ± {STOP_MARGIN} s "
                 f"are left out (the model has no stops)")  # fmt: skip
            bad |= near
        gaps = np.flatnonzero(np.diff(r.t[:n]) > 1.5 * r.dt) + 1
        if nonfinite.any():
            warn(f"record {r.name!r}: {int(nonfinite.sum())} row(s) with NaN or inf (first "
                 f"at row {int(np.argmax(nonfinite)) + 2}); fitted around them")  # fmt: skip
        if gaps.size:
            largest = float(np.max(np.diff(r.t[:n]))) if n > 1 else 0.0
            warn(f"record {r.name!r}: {gaps.size} gap(s) in t (largest {largest:.3g} s, "
                 f"first at t = {r.t[gaps[0]]:.3g} s); fitted as separate segments")  # fmt: skip
        cuts = np.zeros(n + 1, bool)
        cuts[gaps] = True
        start = None
        for k in range(n + 1):
            if k == n or bad[k] or cuts[k]:
                if start is not None and k - start >= min_samples:
                    out.append(Segment(i, start, k))
                start = None if (k == n or bad[k]) else k
            elif start is None:
                start = k
        if not any(s.record == i for s in out):
            warn(f"record {r.name!r}: no stretch of {min_samples} usable samples; left out")
    if not out:
        raise ConfigError(f"no usable data: every record is shorter than {min_samples} "
                          f"contiguous finite samples before any loss of control")  # fmt: skip
    return out
