"""``hil``: a controller against a rig in real time, recorded like a simulated run.

Each tick k (due at t0 + k · period on the monotonic clock, ``realtime``): read the rig's
measurement (the encoder angles), estimate the rates as the scenario's ``sensors.rates``
does in simulation (the engine's own ``model.sensors.sense``, on the angles as they came:
no second quantisation, no added noise or delay), check the supervisor's rules, call the
controller's ``step(t, y, ref, state)`` (its plain-Python protocol, built-in ones too),
clamp the command into the rig's limits and write it. The run stops with motors at zero
(``base.session``) when it ends, or on the first of: the supervisor's rule (lost control),
the controller raising or returning a non-finite value, the rig's watchdog or fault bits,
no measurement within 3 periods (link lost), Ctrl-C or SIGTERM.

The record is a ``SimResult`` with the columns of a simulated run on a lab plant: ``x`` the
measured state (encoder angles, estimated rates: a rig has no other), ``u`` the inputs
written, the controller's signals and the engine's (``y_*`` what the controller saw,
``actuator_saturated`` whether the command was clamped or the rig clipped it; the rotor
forces, which a rig does not measure, are NaN).
"""

from __future__ import annotations

import gc
import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..controllers.base import check_controller, check_step
from ..errors import ConfigError
from ..model.sensors import VECTOR as SENSORS
from ..model.sensors import sense, sensor_buffers
from ..sim import checks
from ..sim.kernels import AUX_NAMES
from ..sim.result import RunInfo, SimResult
from ..sim.status import Status
from . import protocol as P
from .base import LinkLost, Rig, Terminated, session
from .realtime import TimingRecord, realtime_setup, sleep_until
from .supervisor import Supervisor, clamp

#: Periods without a measurement after which the link counts as lost.
LINK_PERIODS = 3
#: How a run ended → exit status of ``heli3dof hil``.
EXIT = {"completed": 0, "lost": 3, "interrupted": 130, "terminated": 143}


@dataclass
class HilRun:
    """A rig run: the record, how it ended (``outcome``: completed, lost, interrupted,
    terminated), the timing statistics, the frames dropped and the real-time lines."""

    result: SimResult
    outcome: str
    timing: dict
    drops: dict
    rig: dict
    notes: list = field(default_factory=list)
    record: TimingRecord | None = None

    @property
    def exit_code(self) -> int:
        return EXIT[self.outcome]


def check_scenario(scenario) -> None:
    """A rig measures angles only: the scenario needs encoders and a rate estimator."""
    s = scenario.sensors
    if min(s.counts_per_rev) <= 0 or s.rates == "exact":
        raise ConfigError(
            f"scenario {scenario.name!r} has sensors.counts_per_rev = {s.counts_per_rev} and "
            f"sensors.rates = {s.rates!r}: a rig gives encoder angles only, so hil needs all "
            "counts > 0 and rates 'difference', 'levant' or 'kalman' (e.g. the realistic preset)"
        )


def host_sensors(sensors, dt: float) -> np.ndarray:
    """The sensor vector the host applies to the rig's angles: the scenario's rate estimator
    (its Kalman gains for the scenario's resolution and noise), no quantisation, no delay."""
    vec = sensors.vector(dt).copy()
    at = SENSORS.at("quantum")
    vec[at : at + 3] = 0.0
    vec[SENSORS.at("delay")] = 0.0
    return vec


def run_hil(scenario, rig: Rig, *, duration: float | None = None,
            realtime_priority: bool = False, progress=None) -> HilRun:  # fmt: skip
    """Run ``scenario``'s controller on ``rig`` for ``duration`` [s] (the scenario's by
    default); ``progress``: a callable given one line at a time (real-time notes)."""
    say = progress or (lambda line: None)
    check_scenario(scenario)
    controller = scenario.controller
    check_controller(controller)
    duration = scenario.duration if duration is None else duration
    fs = scenario.fs
    n = checks.samples(duration, fs)
    dt = 1.0 / fs
    t = np.arange(n) * dt
    ref = scenario.reference.sample(t)
    sens = host_sensors(scenario.sensors, dt)
    noise = np.zeros((1, 3))
    # warm up: the controller's and the estimator's compiled code loaded before the clock runs
    state = controller.init(dt)
    for _ in range(3):
        check_step(controller, controller.step(0.0, np.zeros(6), ref[0], state), 0)
    est, line = sensor_buffers(sens)
    sense(np.zeros(6), 0, sens, noise, est, line, dt)
    supervisor = Supervisor(scenario, dt, _stop_band(scenario))
    rig.thrust_constant = scenario.extensions.thrust_constant

    notes = realtime_setup() if realtime_priority else []
    for note in notes:
        say(note)
    x = np.full((n, 6), np.nan)
    u = np.zeros((n, 2))
    signals = np.zeros((n, len(controller.signal_names)))
    aux = np.full((n, len(AUX_NAMES)), np.nan)
    status, cause, outcome = Status.COMPLETED, "", "completed"  # every other outcome sets cause
    k = skipped = last = 0
    silence: float | None = None
    last_arrival: float | None = None
    timing = None
    gc_was = gc.isenabled()
    with session(rig, fs) as info:
        if not math.isclose(info.fs, fs, rel_tol=1e-9):
            raise ConfigError(f"the rig at {rig.uri} runs at {info.fs:g} Hz, the scenario at "
                              f"fs = {fs:g} Hz")  # fmt: skip
        low, high = _force_limits(info, scenario)
        period = info.period
        gc.collect()
        gc.disable()  # a full collection in a process holding numba's objects takes ms
        try:
            state = controller.init(dt)
            est, line = sensor_buffers(sens)
            m = rig.read(1.0 + LINK_PERIODS * period)  # the first sample sets the clock
            timing = TimingRecord(time.monotonic(), period)
            wake = timing.t0
            tick = 0
            while k < n:
                if tick > 0:
                    if not rig.paced:
                        sleep_until(timing.deadline(k))
                    wake = time.monotonic()
                    lost = timing.deadline(last) + LINK_PERIODS * period  # 3 periods of silence
                    m = rig.read(max(lost - wake, 0.0))
                after_read = last_arrival = time.monotonic()
                sample = last = m.seq if rig.paced else k
                if sample >= n:
                    break
                if sample > k:  # the rig's samples k … sample - 1 went by unseen: held
                    skipped += sample - k
                    held = k - 1 if k > 0 else None
                    x[k:sample] = x[held] if held is not None else np.r_[m.angles, 0, 0, 0]
                    if held is not None:
                        u[k:sample], signals[k:sample] = u[held], signals[held]
                        aux[k:sample] = aux[held]
                    k = sample
                if rig.paced:  # the tick starts when the rig's sample arrives
                    wake = after_read
                    timing.anchor(k, after_read)
                if m.status & (P.WATCHDOG | P.FAULT):
                    what = "watchdog zeroed the motors" if m.status & P.WATCHDOG else \
                        "reports a fault"  # fmt: skip
                    cause, outcome = f"the rig's {what} at t = {k * dt:.2f} s", "lost"
                    break
                y = np.empty(6)
                y[:3] = m.angles
                y[3:] = 0.0
                sense(y, k, sens, noise, est, line, dt)
                status = supervisor.state(y, k)
                if status is not Status.COMPLETED:
                    break
                try:
                    out = controller.step(float(t[k]), y.copy(), ref[k], state)
                    u1, u2, state, sig = check_step(controller, out, k)
                except Exception as exc:  # noqa: BLE001 - any failure of user code stops safely
                    cause = (f"controller {controller.name!r} raised {type(exc).__name__} at "
                             f"t = {k * dt:.2f} s: {exc}")  # fmt: skip
                    outcome = "lost"
                    break
                if not (math.isfinite(u1) and math.isfinite(u2)):
                    status = Status.NON_FINITE_CONTROL
                    break
                status = supervisor.errors(y, ref[k], float(sig[2]))
                if status is not Status.COMPLETED:
                    break
                u1, u2, clamped = clamp(u1, u2, low, high)
                after_compute = time.monotonic()
                rig.write(u1, u2)
                timing.add(k, wake, after_read, after_compute, time.monotonic())
                x[k, :3], x[k, 3:] = m.angles, y[3:]
                u[k] = u1, u2
                signals[k] = sig
                aux[k, :6] = y
                aux[k, 8] = float(clamped or bool(m.status & P.CLIPPED))
                k += 1
                tick += 1
        except LinkLost:
            cause, outcome = f"rig link lost at t = {k * dt:.2f} s", "lost"
            if last_arrival is not None:  # None: lost before the first measurement arrived
                silence = time.monotonic() - last_arrival
        except KeyboardInterrupt:
            cause, outcome = f"interrupted (Ctrl-C) at t = {k * dt:.2f} s", "interrupted"
        except Terminated:
            cause, outcome = f"terminated (SIGTERM) at t = {k * dt:.2f} s", "terminated"
        finally:
            if gc_was:
                gc.enable()
    if status is not Status.COMPLETED:
        cause, outcome = supervisor.message(status, k, dt), "lost"
    success = outcome == "completed"
    names = tuple(controller.signal_names)
    record = {name: signals[:k, i] for i, name in enumerate(names)}
    record |= {name: aux[:k, i] for i, name in enumerate(AUX_NAMES)}
    result = SimResult(
        t=t[:k], x=x[:k], ref=ref[:k], u=u[:k], signals=record, success=success,
        message="completed" if success else cause, t_fail=None if success else k * dt, dt=dt,
        info=RunInfo(
            scenario=scenario.name, controller=controller, plant=scenario.plant,
            reference=scenario.reference, duration=float(duration), fs=float(fs),
            substeps=scenario.substeps, x0=tuple(scenario.x0), disturbances=scenario.disturbances,
            extensions=scenario.extensions, sensors=scenario.sensors, seed=scenario.seed,
        ),
    )  # fmt: skip
    stats = timing.stats() if timing is not None else TimingRecord(0.0, 0.0).stats()
    stats["samples_skipped"] = skipped
    stats["link_lost_after_s"] = silence  # from the last measurement's arrival
    rig_info = {"uri": rig.uri, "fs": info.fs, "period_s": info.period, "unit": info.unit,
                "counts_per_rev": list(info.counts_per_rev), "limits": list(info.limits),
                "force_limits": [low, high]}  # fmt: skip
    return HilRun(result, outcome, stats, rig.drops(), rig_info, notes, timing)


def _stop_band(scenario) -> tuple[float, float]:
    """How close to a stop [rad] the measured roll and pitch count as on it: 1.5 encoder
    counts plus 3 noise σ."""
    q, s = scenario.sensors.quanta(), scenario.sensors.noise_std
    return tuple(1.5 * q[a] + 3.0 * s[a] for a in (0, 2))


def _force_limits(info, scenario) -> tuple[float, float]:
    """The per-rotor force range [N] of the rig's motor-command limits."""
    lo, hi = info.limits
    if info.unit == "N":
        return lo, hi
    kf = scenario.extensions.thrust_constant
    if kf is None:
        raise ConfigError(f"the rig at {info} takes voltages: the scenario needs "
                          "extensions.thrust_constant [N/V]")  # fmt: skip
    return kf * lo, kf * hi
