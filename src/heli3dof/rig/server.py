"""The simulated rig (``heli3dof rig serve``): a scenario's plant against the wall clock.

The plant is the engine's own (``sim.stepper.SteppablePlant``: the scenario's lab extensions,
encoders, noise and delay), stepped one sample every dt / R seconds of wall time (R the
real-time factor), in its own process, answering on ``protocol``:

- idle, it answers HELLO: WELCOME (accepted, or refused when the host's fs is not the
  scenario's), then a session starts from the scenario's x0 at t = 0 (the same noise draws
  as ``heli3dof run``), streaming one MEASUREMENT per sample to that host;
- each sample it holds the newest accepted COMMAND (rotor forces [N]) over the sample, so a
  host that answers measurement k before the rig's next sample closes the very loop that
  ``heli3dof run`` simulates; frames from any other address are dropped;
- its watchdog: no command for ``watchdog`` seconds of wall time → motors zero (logged with
  the time of the last command and of the expiry), the WATCHDOG bit set for a second, then
  idle; a BYE ends the session (motors zero) at once.

The rig itself never ends a session for tracking errors (that is the host's supervisor):
its limits are off, its joint stops hold the arm. Encoders are what the host gets: the
scenario's ``sensors.counts_per_rev`` (all > 0), the host estimates the rates.
"""

from __future__ import annotations

import contextlib
import dataclasses
import errno
import gc
import ipaddress
import json
import math
import select
import socket
import sys
import time
from pathlib import Path

import numpy as np

from ..errors import ConfigError, warn
from ..io import atomic_write
from . import protocol as P

#: Highest wall-clock sample rate this rig serves, fs × R [Hz].
MAX_WALL_RATE = 2000.0
#: Seconds of rig time one session can last.
HORIZON = 3600.0
#: Wall seconds the rig keeps streaming (motors zero, WATCHDOG set) after its watchdog expired.
GRACE = 1.0


def rig_scenario(scenario, horizon: float = HORIZON):
    """``scenario`` as the rig runs it: limits off (the host supervises), the rates exact (the
    host estimates them from the angles; the rig sends encoder counts), ``horizon`` [s] long."""
    from ..sim.engine import Limits

    inf = math.inf
    counts = scenario.sensors.counts_per_rev
    if min(counts) <= 0:
        raise ConfigError(
            f"scenario {scenario.name!r}: a rig reads encoders, but sensors.counts_per_rev is "
            f"{counts} (set all three > 0, e.g. --set 'sensors.counts_per_rev=[4096,8192,4096]'"
            " or use the realistic preset)"
        )
    return dataclasses.replace(
        scenario, duration=max(horizon, scenario.duration),
        limits=Limits(inf, inf, inf, inf, inf),
        sensors=dataclasses.replace(scenario.sensors, rates="exact"),
    )  # fmt: skip


def _loopback(host: str) -> bool:
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return host == "localhost"


class SimulatedRig:
    """The rig of the module docstring for ``scenario`` at ``host``:``port`` (0: any free
    port), real-time factor ``realtime_factor``, watchdog [s] of wall time, events written to
    ``log`` (JSON lines) when given."""

    def __init__(self, scenario, host="127.0.0.1", port=18950, realtime_factor=1.0,
                 watchdog=0.05, log=None, out=sys.stdout):  # fmt: skip
        from ..sim.stepper import SteppablePlant
        from ..validate import number

        self.R = number(realtime_factor, "--realtime-factor", positive=True)
        self.watchdog = number(watchdog, "--watchdog [s]", positive=True)
        self.scenario = scenario
        self.dt = 1.0 / scenario.fs
        wall_rate = scenario.fs * self.R
        if wall_rate > MAX_WALL_RATE:
            raise ConfigError(
                f"scenario {scenario.name!r}: fs × realtime-factor = {scenario.fs:g} × "
                f"{self.R:g} = {wall_rate:g} Hz of wall time is more than this rig serves "
                f"({MAX_WALL_RATE:g} Hz)"
            )
        self.period = self.dt / self.R  # wall seconds per sample
        self.plant = SteppablePlant(rig_scenario(scenario))
        self.quanta = np.asarray(scenario.sensors.quanta())
        self.force_limits = scenario.extensions.force_limits()
        self.plant.reset()
        self.plant.step(0.0, 0.0)  # load the compiled step before serving
        if not _loopback(host):
            warn(f"rig serve binds {host!r}, not loopback: any host that reaches it can drive "
                 "the motors")  # fmt: skip
        self.sock = socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET,
                                  socket.SOCK_DGRAM)  # fmt: skip
        try:
            self.sock.bind((host, int(port)))
        except OSError as exc:
            self.sock.close()
            if exc.errno == errno.EADDRINUSE:
                raise ConfigError(f"--port {port}: the UDP port is busy on {host}") from None
            raise ConfigError(f"--host {host!r} --port {port}: cannot bind ({exc})") from None
        self.address = self.sock.getsockname()[:2]
        self.log_path = Path(log) if log else None
        self.events: list[dict] = []
        self.out = out
        self.receiver = P.Receiver(kinds=(P.HELLO, P.COMMAND, P.BYE))
        self.peer = None
        self._seq = 0

    @property
    def uri(self) -> str:
        host, port = self.address
        return f"udp://{host}:{port}" if ":" not in host else f"udp://[{host}]:{port}"

    # ------------------------------------------------------------ events and frames
    def event(self, kind: str, **fields) -> None:
        """Record an event (wall: monotonic seconds), printed and written to the log."""
        entry = {"event": kind, "wall": time.monotonic(), **fields}
        self.events.append(entry)
        print(f"rig: {kind} " + " ".join(f"{k}={v}" for k, v in fields.items()),
              file=self.out, flush=True)  # fmt: skip
        self.write_log()

    def write_log(self) -> None:
        if self.log_path is None:
            return
        with atomic_write(self.log_path) as fh:
            for entry in self.events:
                fh.write(json.dumps(entry) + "\n")

    def _send(self, kind, address, *body, flags=0, stamp=0.0, seq=None) -> None:
        self._seq += 1
        seq = self._seq if seq is None else seq
        with contextlib.suppress(OSError):  # the host is gone: the watchdog's case
            self.sock.sendto(P.pack(kind, seq, stamp, *body, flags=flags), address)

    def _welcome(self, address, status: int) -> None:
        lo, hi = self.force_limits
        counts = self.scenario.sensors.counts_per_rev
        self._send(P.WELCOME, address, status, P.UNIT_NEWTON, 0, self.scenario.fs,
                   self.period, *counts, lo, hi)  # fmt: skip

    def _accept_hello(self, data, address) -> bool:
        """Answer a HELLO heard while idle; True when a session starts with ``address``."""
        try:
            frame = P.unpack(data)
        except P.Rejected as why:
            setattr(self.receiver.drops, why.reason, getattr(self.receiver.drops, why.reason) + 1)
            return False
        if frame.kind != P.HELLO:
            self.receiver.drops.unexpected += 1
            return False
        fs = frame.body[0]
        if not math.isclose(fs, self.scenario.fs, rel_tol=1e-9):
            self._welcome(address, P.REFUSED_FS)
            self.event("refused", host=f"{address[0]}:{address[1]}", fs=fs)
            return False
        self._welcome(address, P.ACCEPTED)
        return True

    # ------------------------------------------------------------ serving
    def serve(self, sessions: int | None = None, stop=None) -> None:
        """Serve until interrupted, or after ``sessions`` sessions, or once the
        ``threading.Event`` ``stop`` is set (checked between sessions, every 0.1 s)."""
        self.event("serving", uri=self.uri, scenario=self.scenario.name, fs=self.scenario.fs,
                   realtime_factor=self.R, watchdog=self.watchdog)  # fmt: skip
        done = 0
        try:
            while (sessions is None or done < sessions) and not (stop and stop.is_set()):
                if not select.select([self.sock], [], [], 0.1)[0]:
                    continue
                data, address = self.sock.recvfrom(2048)
                if self._accept_hello(data, address):
                    self.session(address)
                    done += 1
        finally:
            self.event("stopped", drops=self.receiver.drops.as_dict())
            self.sock.close()

    def session(self, address) -> None:
        """One session with the host at ``address`` (module docstring)."""
        self.receiver = P.Receiver(kinds=(P.HELLO, P.COMMAND, P.BYE), peer=address)
        y = self.plant.reset()
        self.event("session", host=f"{address[0]}:{address[1]}")
        gc.collect()
        gc.disable()  # a full collection in a process holding numba's objects takes ms
        try:
            self._session(address, y)
        finally:
            gc.enable()

    def _session(self, address, y) -> None:
        plant, period = self.plant, self.period
        front = back = 0.0
        status = 0
        last_command = None  # (seq, wall, measurement answered)
        late, first_late = 0, None  # samples not held with the answer to the one before
        applied = 0  # commands accepted and held
        start = time.monotonic()
        watchdog_end = start + self.watchdog
        expired_at = None
        k = 0
        next_tick = start
        while True:
            # ---- the sample: hold the command over [k-1, k] and measure at k
            if k > 0:
                if last_command is None or last_command[2] != k - 1:
                    late += 1
                    first_late = k if first_late is None else first_late
                u1, u2 = front + back, front - back
                y = plant.step(u1, u2)
                if plant.done:
                    status |= P.FAULT
                    why = "horizon" if plant.status == 0 else plant.status.name.lower()
                    self.event("fault", reason=why, t=plant.t)
                    break
            counts = self._counts(y)
            self._send(P.MEASUREMENT, address, *counts, status, 0,
                       last_command[0] if last_command else 0, stamp=plant.t, seq=k)  # fmt: skip
            k += 1
            next_tick = start + k * period
            # ---- until the next sample: commands, watchdog
            ended = False
            while True:
                now = time.monotonic()
                if expired_at is None and now >= watchdog_end:
                    front = back = 0.0
                    status |= P.WATCHDOG
                    expired_at = now
                    last_wall = last_command[1] if last_command else start
                    self.event("watchdog", t=plant.t, last_command_wall=last_wall,
                               expired_wall=now, gap=now - last_wall)  # fmt: skip
                if expired_at is not None and now - expired_at >= GRACE:
                    ended = True
                    break
                wait = next_tick - now
                if expired_at is None:
                    wait = min(wait, watchdog_end - now)
                if wait <= 0 and now >= next_tick:
                    break
                if not select.select([self.sock], [], [], max(wait, 0.0))[0]:
                    continue
                data, source = self.sock.recvfrom(2048)
                frame = self.receiver.accept(data, source)
                if frame is None:
                    if tuple(source[:2]) != tuple(address[:2]):
                        self._refuse_other(data, source)
                    continue
                if frame.kind == P.BYE:
                    front = back = 0.0
                    self.event("bye", t=plant.t, drops=self.receiver.drops.as_dict())
                    ended = True
                    break
                if frame.kind == P.HELLO:  # the host restarts (our WELCOME was lost)
                    self.receiver.drops.unexpected += 1
                    continue
                answered, f_cmd, b_cmd = frame.body
                if k - 1 - answered > P.STALE_SAMPLES:
                    self.receiver.drops.stale += 1
                    continue
                if expired_at is not None:
                    continue  # after the watchdog: motors stay off for this session
                arrival = time.monotonic()
                last_command = (frame.seq, arrival, answered)
                watchdog_end = arrival + self.watchdog
                if frame.flags & P.FLAG_SAFE or not (math.isfinite(f_cmd) and
                                                     math.isfinite(b_cmd)):  # fmt: skip
                    front = back = 0.0
                    status |= P.SAFE
                    continue
                status &= ~P.SAFE
                lo, hi = self.force_limits
                clipped = not (lo <= f_cmd <= hi and lo <= b_cmd <= hi)
                status = (status | P.CLIPPED) if clipped else (status & ~P.CLIPPED)
                front, back = f_cmd, b_cmd
                applied += 1
            if ended:
                break
        self.event("idle", t=plant.t, samples=k, late=late, first_late=first_late,
                   applied=applied, drops=self.receiver.drops.as_dict())  # fmt: skip

    def _counts(self, y) -> tuple[int, int, int]:
        e, p, t = (int(round(y[a] / self.quanta[a])) for a in range(3))
        return e, p, t

    def _refuse_other(self, data, source) -> None:
        """A HELLO from another host during a session: WELCOME refused (busy)."""
        try:
            frame = P.unpack(data)
        except P.Rejected:
            return
        if frame.kind == P.HELLO:
            self._welcome(source, P.REFUSED_BUSY)
