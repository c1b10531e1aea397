"""The rig: its protocol, the simulated rig, hil's loop, supervisor and timing, and the
fault paths (killed rig, killed host, Ctrl-C, failing controllers, bad input)."""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import os
import re
import select
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from heli3dof.cli import main
from heli3dof.controllers import make_controller
from heli3dof.errors import ConfigError
from heli3dof.rig import protocol as P
from heli3dof.rig.base import LinkLost, Measurement, Rig, RigInfo, open_rig
from heli3dof.rig.hil import run_hil
from heli3dof.rig.realtime import TimingRecord
from heli3dof.rig.server import SimulatedRig, rig_scenario
from heli3dof.rig.supervisor import Supervisor, clamp
from heli3dof.rig.udp import UdpRig
from heli3dof.scenario import preset
from heli3dof.sim.status import Status
from heli3dof.sim.stepper import SteppablePlant

SRC = str(Path(__file__).resolve().parents[1] / "src")


def lab(duration=2.0, controller="adaptive-lab", **changes):
    """The realistic preset with ``controller``, ``duration`` [s] long."""
    scenario = preset("realistic")
    return dataclasses.replace(scenario, controller=make_controller(controller),
                               duration=duration, **changes)  # fmt: skip


# --------------------------------------------------------------------------- protocol


BODIES = {
    P.HELLO: (100.0,),
    P.WELCOME: (P.ACCEPTED, P.UNIT_VOLT, 0, 100.0, 0.01, 4096, 8192, 4096, -24.0, 24.0),
    P.COMMAND: (41, 1.25, -0.5),
    P.MEASUREMENT: (-3, 70000, 12, P.CLIPPED | P.WATCHDOG, 0, 40),
    P.BYE: (),
}


@pytest.mark.parametrize("kind", sorted(BODIES))
def test_every_frame_round_trips_at_its_documented_size(kind):
    data = P.pack(kind, 7, 1.5, *BODIES[kind], flags=1)
    assert len(data) == P.SIZES[kind]
    frame = P.unpack(data)
    assert frame == P.Frame(kind, 1, 7, 1.5, BODIES[kind])
    assert data[:4] == b"H3DR" and data[4:6] == P.VERSION.to_bytes(2, "little")


def test_the_frame_layout_is_the_documented_one():
    # docs/rig.md: COMMAND is header (20) + answers u32 + front f64 + back f64 + crc32 = 44
    data = P.pack(P.COMMAND, 3, 2.0, 9, 1.5, -2.5)
    assert P.SIZES == {P.HELLO: 32, P.WELCOME: 72, P.COMMAND: 44, P.MEASUREMENT: 44, P.BYE: 24}
    assert int.from_bytes(data[8:12], "little") == 3
    assert np.frombuffer(data[12:20], "<f8")[0] == 2.0
    assert int.from_bytes(data[20:24], "little") == 9
    assert tuple(np.frombuffer(data[24:40], "<f8")) == (1.5, -2.5)
    import zlib

    assert int.from_bytes(data[40:44], "little") == zlib.crc32(data[:40])


def bad_frames():
    good = P.pack(P.MEASUREMENT, 5, 0.05, 1, 2, 3, 0, 0, 0)
    flipped = bytearray(good)
    flipped[24] ^= 0x10
    wrong_magic = bytearray(good)
    wrong_magic[0] ^= 0xFF
    return {
        "corrupt": [bytes(flipped), good[:-1], bytes(wrong_magic), b"", good + b"\0"],
        "version": [P.pack(P.MEASUREMENT, 6, 0.06, 1, 2, 3, 0, 0, 0, version=2)],
        "unexpected": [P.pack(P.HELLO, 7, 0.0, 100.0)],
    }


def test_the_receiver_drops_and_counts_every_kind_of_bad_frame_and_accepts_the_rest():
    peer = ("127.0.0.1", 5000)
    rx = P.Receiver(kinds=(P.MEASUREMENT,), peer=peer)
    for reason, frames in bad_frames().items():
        for data in frames:
            assert rx.accept(data, peer) is None, reason
        assert getattr(rx.drops, reason) == len(frames)
    m = [P.pack(P.MEASUREMENT, k, k / 100, k, 0, 0, 0, 0, 0) for k in range(4)]
    assert rx.accept(m[1], ("127.0.0.1", 5001)) is None and rx.drops.foreign == 1
    assert rx.accept(m[1], peer).seq == 1
    assert rx.accept(m[1], peer) is None and rx.drops.duplicate == 1
    assert rx.accept(m[0], peer) is None and rx.drops.out_of_order == 1
    assert rx.accept(m[3], peer).seq == 3
    assert rx.drops.total() == 10


# --------------------------------------------------------------------------- fakes


class PlantRig(Rig):
    """The scenario's plant as a perfectly timed rig in this process: each ``read`` steps it
    over one sample with the last command written (what ``rig serve`` does on the clock)."""

    uri = "plant://"

    def __init__(self, scenario, interrupt_at=None, lose_at=None, watchdog_at=None):
        self.plant = SteppablePlant(rig_scenario(scenario, horizon=scenario.duration + 1))
        self.quanta = np.asarray(scenario.sensors.quanta())
        self.counts_per_rev = scenario.sensors.counts_per_rev
        self.command = (0.0, 0.0)
        self.calls = []
        self.interrupt_at, self.lose_at, self.watchdog_at = interrupt_at, lose_at, watchdog_at
        self.fs = scenario.fs

    def open(self, fs):
        self.calls.append("open")
        self.y = self.plant.reset()
        return RigInfo(self.fs, 1e-3, self.counts_per_rev, "N", (-math.inf, math.inf))

    def read(self, timeout):
        sample = self.plant.k + (self.calls[-1] == "write")  # the sample this read returns
        if sample == self.interrupt_at:
            raise KeyboardInterrupt
        if sample == self.lose_at:
            raise LinkLost("gone")
        if self.calls[-1] == "write":
            self.y = self.plant.step(*self.command)
        self.calls.append("read")
        counts = tuple(int(round(self.y[a] / self.quanta[a])) for a in range(3))
        q = 2 * np.pi / np.asarray(self.counts_per_rev, float)
        status = P.WATCHDOG if self.plant.k == self.watchdog_at else 0
        return Measurement(self.plant.k, self.plant.t, np.asarray(counts) * q, counts, status)

    def write(self, u1, u2):
        self.calls.append("write")
        self.command = (u1, u2)

    def safe(self):
        self.calls.append("safe")
        self.command = (0.0, 0.0)

    def close(self):
        self.calls.append("close")


@dataclasses.dataclass(frozen=True)
class Failing:
    """The adaptive-lab controller until ``at`` [s], then raising or NaN."""

    at: float = 0.5
    nan: bool = False
    name: str = "failing"

    def __post_init__(self):
        object.__setattr__(self, "inner", make_controller("adaptive-lab"))
        object.__setattr__(self, "signal_names", self.inner.signal_names)

    def init(self, dt):
        return self.inner.init(dt)

    def step(self, t, y, ref, state):
        u, state, signals = self.inner.step(t, y, ref, state)
        if t >= self.at:
            if not self.nan:
                raise RuntimeError("sensor fusion diverged")
            u = (math.nan, 0.0)
        return u, state, signals


# --------------------------------------------------------------------------- hil's loop


def test_hil_on_a_perfectly_timed_rig_is_the_simulated_closed_loop_bit_for_bit():
    scenario = lab(3.0)
    offline = scenario.run()
    run = run_hil(scenario, PlantRig(scenario))
    assert run.outcome == "completed" and run.result.success and run.exit_code == 0
    np.testing.assert_array_equal(run.result.u, offline.u)
    # what the controller saw is the engine's measurement; x is the encoders' (no truth on a rig)
    for name in ("y_eps", "y_psi", "y_theta", "y_deps", "y_dpsi", "y_dtheta"):
        np.testing.assert_array_equal(run.result.signals[name], offline.signals[name])
    rates = np.column_stack([offline.signals[f"y_d{a}"] for a in ("eps", "psi", "theta")])
    np.testing.assert_array_equal(run.result.x[:, 3:], rates)
    assert run.result.table()[0] == offline.table()[0]  # the CSV columns of a simulated run
    assert run.timing["ticks"] == len(offline.t) and run.timing["samples_skipped"] == 0


@pytest.mark.parametrize(("nan", "cause"), [(False, r"controller 'failing' raised RuntimeError "
                                             r"at t = 0\.50 s: sensor fusion diverged"),
                                            (True, r"controller output became non-finite at "
                                             r"t = 0\.50 s")])  # fmt: skip
def test_a_raising_or_nan_controller_stops_the_rig_with_its_cause(nan, cause):
    scenario = dataclasses.replace(lab(2.0), controller=Failing(nan=nan))
    rig = PlantRig(scenario)
    run = run_hil(scenario, rig)
    assert run.outcome == "lost" and run.exit_code == 3 and not run.result.success
    assert re.fullmatch(cause, run.result.message)
    assert run.result.t_fail == pytest.approx(0.5) and len(run.result.t) == 50
    assert rig.calls[-2:] == ["safe", "close"] and rig.command == (0.0, 0.0)
    assert rig.calls.count("write") == 50  # nothing written at or after the failure


def test_ctrl_c_and_a_lost_link_stop_safely_with_the_record_kept():
    scenario = lab(2.0)
    rig = PlantRig(scenario, interrupt_at=80)
    run = run_hil(scenario, rig)
    assert (run.outcome, run.exit_code) == ("interrupted", 130)
    assert run.result.message == "interrupted (Ctrl-C) at t = 0.80 s" and len(run.result.t) == 80
    assert rig.calls[-2:] == ["safe", "close"]
    rig = PlantRig(scenario, lose_at=120)
    run = run_hil(scenario, rig)
    assert (run.outcome, run.exit_code) == ("lost", 3)
    assert run.result.message == "rig link lost at t = 1.20 s" and len(run.result.t) == 120
    assert rig.calls[-2:] == ["safe", "close"]


def test_a_link_lost_before_the_first_measurement_stops_safely():
    # mypy found it: the silence since the last arrival was computed from None (a TypeError)
    scenario = lab(1.0)
    rig = PlantRig(scenario, lose_at=0)
    run = run_hil(scenario, rig)
    assert (run.outcome, run.exit_code) == ("lost", 3) and len(run.result.t) == 0
    assert run.result.message == "rig link lost at t = 0.00 s"
    assert run.timing["link_lost_after_s"] is None and rig.calls[-2:] == ["safe", "close"]


def test_the_rigs_watchdog_bit_stops_the_run():
    scenario = lab(2.0)
    rig = PlantRig(scenario, watchdog_at=60)
    run = run_hil(scenario, rig)
    assert (run.outcome, run.exit_code) == ("lost", 3) and len(run.result.t) == 60
    assert run.result.message == "the rig's watchdog zeroed the motors at t = 0.60 s"
    assert rig.calls[-2:] == ["safe", "close"]


def test_the_simulated_rig_drops_bad_commands_and_applies_none_of_them():
    rig = SimulatedRig(lab(30.0), port=0, realtime_factor=1, watchdog=2.0,
                       out=open(os.devnull, "w"))  # noqa: SIM115  # fmt: skip
    stop = threading.Event()
    thread = threading.Thread(target=rig.serve, kwargs={"stop": stop}, daemon=True)
    thread.start()
    host, other = (socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(2))
    try:
        host.settimeout(10.0)  # generous: a busy machine can starve the serving thread
        host.connect(rig.address)
        host.send(P.pack(P.HELLO, 1, 0.0, 100.0))
        assert P.unpack(host.recv(2048)).kind == P.WELCOME

        def measurement(at_least):  # the newest measurement once it is sample at_least
            while True:
                frame = P.unpack(host.recv(2048))
                if frame.kind == P.MEASUREMENT and frame.seq >= at_least:
                    return frame

        def command(seq, answers, force=2.2, **kw):
            return P.pack(P.COMMAND, seq, 0.0, answers, force, force, **kw)

        m = measurement(0)
        host.send(command(1, m.seq))  # applied
        host.send(command(1, m.seq, 50.0))  # duplicate
        host.send(command(3, m.seq))  # applied
        host.send(command(2, m.seq, 50.0))  # out of order
        flipped = bytearray(command(4, m.seq, 50.0))
        flipped[30] ^= 1
        host.send(bytes(flipped))  # corrupt
        host.send(command(4, m.seq, 50.0, version=2))  # another version
        other.sendto(command(4, m.seq, 50.0), rig.address)  # foreign
        old = m.seq
        measurement(old + 4)
        host.send(command(4, old, 50.0))  # stale: answers a sample 4 or more back
        host.send(P.pack(P.BYE, 1, 0.0))
        idle = wait_for(lambda: [e for e in rig.events if e["event"] == "idle"], 5)
    finally:
        stop.set()
        thread.join(5)
        host.close()
        other.close()
    assert idle and idle[0]["applied"] == 2
    drops = idle[0]["drops"]
    assert {k: v for k, v in drops.items() if v} == {
        "duplicate": 1, "out_of_order": 1, "corrupt": 1, "version": 1, "foreign": 1, "stale": 1,
    }  # fmt: skip


def test_the_supervisor_stops_a_rig_run_by_the_engines_loss_of_control_rule():
    # a tight roll envelope: the offline run and the rig run stop at the same sample
    from heli3dof.sim.engine import Limits

    scenario = lab(6.0, limits=Limits(max_roll=0.1))
    offline = scenario.run()
    assert not offline.success and offline.message.startswith("roll angle left its bound")
    run = run_hil(scenario, PlantRig(scenario))
    assert (run.outcome, run.exit_code) == ("lost", 3)
    assert run.result.message.startswith("roll angle left its bound")
    # the rig sees the encoder angle, a sample late (the sensors' delay)
    assert 0 <= run.result.t_fail - offline.t_fail <= 0.02 + 1e-9


def test_supervisor_rules_and_the_command_clamp():
    scenario = preset("realistic")
    sup = Supervisor(scenario, 0.01, (0.002, 0.002))
    y = np.zeros(6)
    assert sup.state(y, 0) is Status.COMPLETED
    assert sup.state(np.r_[1.6, 0, 0, 0, 0, 0], 0) is Status.ROLL_BOUND
    assert sup.state(np.r_[0, 0, -1.6, 0, 0, 0], 0) is Status.PITCH_BOUND
    assert sup.state(np.r_[0, 0, 0, 0, 51.0, 0], 0) is Status.RATE_BOUND
    assert sup.state(np.r_[np.nan, 0, 0, 0, 0, 0], 0) is Status.NON_FINITE_STATE
    on_stop = np.r_[0.554 - 0.001, 0, 0, 0, 0, 0]  # within the band of the roll stop
    assert all(sup.state(on_stop, k) is Status.COMPLETED for k in range(100))
    assert sup.state(on_stop, 100) is Status.ROLL_STOP  # 1 s at 100 Hz
    assert sup.errors(np.r_[0.0, 2.0, 0, 0, 0, 0], np.zeros(6), 0.0) is Status.YAW_ERROR
    assert sup.errors(y, np.zeros(6), 1.6) is Status.PITCH_ERROR
    u1, u2, clamped = clamp(30.0, 10.0, -5.0, 12.0)  # front 20 → 12, back 10
    assert (u1, u2, clamped) == (22.0, 2.0, True)
    assert clamp(4.0, 1.0, -5.0, 12.0) == (4.0, 1.0, False)


def test_timing_statistics_from_known_instants():
    rec = TimingRecord(t0=100.0, period=0.01)
    for k in range(100):  # every 10th tick wakes 3 ms late and writes after the next deadline
        late = 0.003 if k % 10 == 0 else 0.0
        write = 0.012 if k % 10 == 0 else 0.001
        due = 100.0 + k * 0.01
        rec.add(k, due + late, due + late + 1e-4, due + late + 3e-4, due + write)
    s = rec.stats()
    assert s["ticks"] == 100 and s["deadline_misses"] == 10
    assert s["jitter_p50_s"] == pytest.approx(0.0, abs=1e-12)
    assert s["jitter_max_s"] == pytest.approx(0.003)
    assert s["compute_p99_s"] == pytest.approx(2e-4)
    rec.anchor(0, 99.999)  # a sample that came early moves the grid
    assert rec.deadline(3) == pytest.approx(99.999 + 0.03)


def test_hil_refuses_a_scenario_a_rig_cannot_measure():
    with pytest.raises(ConfigError, match="rig gives encoder angles only"):
        run_hil(dataclasses.replace(preset("nominal"), duration=1.0), PlantRig(lab()))


# --------------------------------------------------------------------------- bad input


def run_cli(*argv):
    return subprocess.run([sys.executable, "-m", "heli3dof.cli", *argv], capture_output=True,
                          text=True, timeout=90, env={**os.environ, "PYTHONPATH": SRC})  # fmt: skip


@pytest.mark.parametrize(
    ("uri", "message"),
    [("tcp://127.0.0.1:1", "unknown scheme 'tcp'; valid: udp, quanser"),
     ("udp://127.0.0.1", "expected udp://HOST:PORT"), ("127.0.0.1:18950", "not a rig URI")],
)  # fmt: skip
def test_bad_rig_uris_are_one_line_errors(uri, message, capsys):
    assert main(["hil", "--rig", uri, "realistic", "--duration", "1", "--out", "/nonexistent"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("heli3dof: error: ") and message in err


def free_port():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_no_rig_listening_is_a_one_line_error(tmp_path, capsys):
    code = main(["hil", "--rig", f"udp://127.0.0.1:{free_port()}", "realistic", "--duration",
                 "1", "--out", str(tmp_path)])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "no rig answers at udp://127.0.0.1:" in err
    assert not list(tmp_path.iterdir())


@contextlib.contextmanager
def fake_rig(reply):
    """A UDP socket answering each datagram with ``reply(frame_bytes)`` (None: silence)."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    stop = threading.Event()

    def serve():
        while not stop.is_set():
            if select.select([sock], [], [], 0.05)[0]:
                data, address = sock.recvfrom(2048)
                answer = reply(data)
                if answer:
                    sock.sendto(answer, address)

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    try:
        yield sock.getsockname()[1]
    finally:
        stop.set()
        thread.join(2)
        sock.close()


def test_a_rig_of_another_protocol_version_is_a_one_line_error(tmp_path, capsys):
    welcome = P.pack(P.WELCOME, 1, 0.0, *BODIES[P.WELCOME], version=2)
    with fake_rig(lambda data: welcome) as port:
        code = main(["hil", "--rig", f"udp://127.0.0.1:{port}", "realistic", "--duration", "1",
                     "--out", str(tmp_path)])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1
    assert "speaks protocol version 2; this heli3dof speaks version 1" in err


def test_a_rig_refuses_a_sample_rate_it_cannot_serve(tmp_path, capsys):
    rig = SimulatedRig(lab(), port=0, realtime_factor=10, out=open(os.devnull, "w"))  # noqa: SIM115
    stop = threading.Event()
    thread = threading.Thread(target=rig.serve, kwargs={"stop": stop}, daemon=True)
    thread.start()
    try:
        port = rig.address[1]
        code = main(["hil", "--rig", f"udp://127.0.0.1:{port}", "realistic", "--set", "fs=200",
                     "--duration", "1", "--out", str(tmp_path)])  # fmt: skip
    finally:
        stop.set()
        thread.join(3)
    assert not thread.is_alive() and rig.events[-1]["event"] == "stopped"
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1
    assert "runs at fs = 100 Hz and cannot serve fs = 200 Hz" in err
    with pytest.raises(ConfigError, match=r"fs × realtime-factor = 100 × 30 = 3000 Hz"):
        SimulatedRig(lab(), port=0, realtime_factor=30)
    with pytest.raises(ConfigError, match=r"sensors.counts_per_rev is \(0, 0, 0\)"):
        SimulatedRig(preset("nominal"), port=0)


def test_serving_on_a_busy_port_is_a_one_line_error():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as busy:
        busy.bind(("127.0.0.1", 0))
        port = busy.getsockname()[1]
        with pytest.raises(ConfigError, match=f"--port {port}: the UDP port is busy"):
            SimulatedRig(lab(), port=port)


def test_open_rig_names_the_backends():
    assert isinstance(open_rig("udp://127.0.0.1:18950"), UdpRig)
    with pytest.raises(ConfigError, match="unknown scheme"):
        open_rig("serial:///dev/ttyUSB0")


# --------------------------------------------------------------------------- processes

R = 10  # real-time factor: 20 s of rig time in about 2 s
RT = ["--realtime-priority"]  # SCHED_FIFO where permitted (a line says when not)


def env():
    return {**os.environ, "PYTHONPATH": SRC}


@contextlib.contextmanager
def serving(tmp_path, *extra, name="rig"):
    """``heli3dof rig serve realistic`` on a free loopback port; yields (process, port, log)."""
    log = tmp_path / f"{name}.jsonl"
    proc = subprocess.Popen(
        [sys.executable, "-m", "heli3dof.cli", "rig", "serve", "realistic", "--port", "0",
         "--realtime-factor", str(R), "--log", str(log), *RT, *extra],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env(),
    )  # fmt: skip
    try:
        end, port = time.monotonic() + 90, None
        while port is None and time.monotonic() < end and proc.poll() is None:
            if select.select([proc.stdout], [], [], 1.0)[0]:
                found = re.search(r"serving uri=udp://127\.0\.0\.1:(\d+)", proc.stdout.readline())
                port = int(found.group(1)) if found else None
        assert port is not None, proc.stderr.read() if proc.poll() is not None else "no port"
        yield proc, port, log
    finally:
        if proc.poll() is None:
            proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(10)
        proc.stdout.close()
        proc.stderr.close()


def hil(port, out, *extra, duration=20):
    return subprocess.Popen(
        [sys.executable, "-m", "heli3dof.cli", "hil", "--rig", f"udp://127.0.0.1:{port}",
         "realistic", "--controller", "adaptive-lab", "--duration", str(duration), "--out",
         str(out), "--json", *RT, *extra],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env(),
    )  # fmt: skip


def events(log, after=0):
    """The rig's log events (JSON lines), from the ``after``-th session on."""
    if not log.exists():
        return []
    rows = [json.loads(line) for line in log.read_text().splitlines()]
    starts = [i for i, e in enumerate(rows) if e["event"] == "session"]
    return rows[starts[after]:] if len(starts) > after else []  # fmt: skip


def wait_for(predicate, seconds):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if value := predicate():
            return value
        time.sleep(0.02)
    return None


def stop_host_mid_run(port, out, log, stop):
    """hil against the served rig, stopped by ``stop(host)`` 0.5 s into its session; returns
    (the rig's sessions before it, exit code, stdout, stderr)."""
    sessions = len([e for e in events(log) if e["event"] == "session"])
    host = hil(port, out)
    try:
        assert wait_for(lambda: len(events(log, after=sessions)) > 0, 60), "no session"
        time.sleep(0.5)
        stop(host)
        code, stdout, stderr = finish(host)
    finally:
        if host.poll() is None:
            host.kill()
    return sessions, code, stdout, stderr


def finish(proc, seconds=90):
    try:
        out, err = proc.communicate(timeout=seconds)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    return proc.returncode, out, err


@pytest.fixture(scope="module")
def rig_server(tmp_path_factory):
    with serving(tmp_path_factory.mktemp("rig"), "--watchdog", "0.04") as served:
        yield served


@pytest.mark.slow
def test_serve_and_hil_run_the_lab_controller_like_the_simulation(rig_server, tmp_path):
    proc, port, log = rig_server
    code, out, err = finish(hil(port, tmp_path))
    assert code == 0, (out, err, events(log, after=-1))
    summary = json.loads(out)
    assert summary["success"] is True and summary["outcome"] == "completed"
    offline = lab(20.0).run()
    ratio = summary["sigma_e"] / offline.metrics()["sigma_e"]
    session = events(log, after=-1)
    idle = next(e for e in session if e["event"] == "idle")
    timing = summary["timing"]
    # the rig's x is the encoders', the run's the truth: 1.167 when every command is on time;
    # commands the rig applied late (a loaded machine: 1.51 once in CI) change the loop
    bound = 1.5 if not (idle["late"] or timing["deadline_misses"]) else 2.0
    assert 1 / bound <= ratio <= bound, (ratio, idle, timing)
    csv = tmp_path / "realistic-adaptive-lab.csv"
    header = csv.read_text().splitlines()[0]
    assert header == ",".join(offline.table()[0])  # the columns of `heli3dof run --out`
    data = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert data.shape[0] == len(offline.t)
    # up to the first sample the rig held a late command, the loop is the simulated one
    first_late = idle["first_late"] or len(offline.t)
    cols = offline.table()[0]
    u = data[:, [cols.index("u1"), cols.index("u2")]]
    np.testing.assert_allclose(u[: first_late - 1], offline.u[: first_late - 1], rtol=1e-9,
                               atol=1e-9)  # fmt: skip
    assert first_late > 1 or idle["late"] > 0
    assert timing["ticks"] + timing["samples_skipped"] == len(offline.t)
    assert {"jitter_p50_s", "jitter_p99_s", "jitter_max_s", "compute_p99_s"} <= set(timing)
    assert (tmp_path / "realistic-adaptive-lab-timing.png").stat().st_size > 0


@pytest.mark.slow
def test_ctrl_c_zeroes_the_motors_saves_the_record_and_exits_130(rig_server, tmp_path):
    proc, port, log = rig_server
    ctrl_c = lambda host: host.send_signal(signal.SIGINT)  # noqa: E731 - named for the reader
    sessions, code, out, err = stop_host_mid_run(port, tmp_path, log, ctrl_c)
    assert code == 130, (out, err, events(log, after=sessions))
    summary = json.loads(out)
    assert summary["message"].startswith("interrupted (Ctrl-C) at t = ")
    rows = np.loadtxt(tmp_path / "realistic-adaptive-lab.csv", delimiter=",", skiprows=1)
    assert 0 < rows.shape[0] < 2000
    ended = wait_for(lambda: [e["event"] for e in events(log, after=sessions)][1:], 5)
    assert ended[0] == "bye"  # the host turned the motors off and left; no watchdog needed


@pytest.mark.slow
def test_sigterm_stops_hil_safely_with_the_record_saved(rig_server, tmp_path):
    proc, port, log = rig_server
    sessions, code, out, err = stop_host_mid_run(port, tmp_path, log, subprocess.Popen.terminate)
    assert code == 143, (out, err)
    assert json.loads(out)["message"].startswith("terminated (SIGTERM) at t = ")
    assert (tmp_path / "realistic-adaptive-lab.csv").exists()
    ended = wait_for(lambda: [e["event"] for e in events(log, after=sessions)][1:], 5)
    assert ended[0] == "bye"


@pytest.mark.slow
def test_a_killed_host_has_the_rigs_watchdog_zero_the_motors_within_50_ms(rig_server, tmp_path):
    proc, port, log = rig_server
    sessions, *_ = stop_host_mid_run(port, tmp_path, log, subprocess.Popen.kill)
    dog = wait_for(lambda: [e for e in events(log, after=sessions) if e["event"] == "watchdog"], 5)
    assert dog, events(log, after=sessions)
    gap = dog[0]["expired_wall"] - dog[0]["last_command_wall"]
    assert 0.04 <= gap <= 0.05  # --watchdog 0.04: not before, and within 50 ms
    assert dog[0]["t"] > 0.5 * R * 0.5  # it ran a while before the kill


@pytest.mark.slow
def test_a_killed_rig_stops_hil_within_3_periods_with_the_record_saved(tmp_path):
    with serving(tmp_path, name="doomed") as (rig, port, log):
        host = hil(port, tmp_path)
        try:
            assert wait_for(lambda: len(events(log)) > 0, 60), "no session"
            time.sleep(0.5)
            rig.kill()
            code, out, err = finish(host)
        finally:
            if host.poll() is None:
                host.kill()
    assert code == 3, err
    summary = json.loads(out)
    assert re.fullmatch(r"rig link lost at t = \d+\.\d\d s", summary["message"])
    period = summary["timing"]["period_s"]
    assert summary["timing"]["link_lost_after_s"] <= 3 * period + 1e-3
    rows = np.loadtxt(tmp_path / "realistic-adaptive-lab.csv", delimiter=",", skiprows=1)
    assert 0 < rows.shape[0] < 2000
    assert rows[-1, 0] == pytest.approx(summary["t_fail"] - 0.01)


@pytest.mark.slow
def test_serving_on_a_busy_port_exits_2_with_one_line(tmp_path):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as busy:
        busy.bind(("127.0.0.1", 0))
        port = busy.getsockname()[1]
        done = run_cli("rig", "serve", "realistic", "--port", str(port))
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr == f"heli3dof: error: --port {port}: the UDP port is busy on 127.0.0.1\n"


# --------------------------------------------------------------------------- quanser

FAKE_HARDWARE = '''
"""A stand-in for Quanser's quanser.hardware with the documented signatures: it records
every call and, when SIMULATOR is set, answers task_read_encoder from it."""
import numpy as np

CALLS = []
SIMULATOR = None  # callable(volts (2,)) -> counts (3,), one sample per call
FAIL_ON = None  # the method name that raises HILError


class HILError(Exception):
    def get_error_message(self):
        return "card says no"


class Clock:
    HARDWARE_CLOCK_0 = 0


class HIL:
    INFINITE = -1

    def __init__(self):
        self.volts = np.zeros(2)

    def _call(self, name, *args):
        CALLS.append((name, *args))
        if name == FAIL_ON:
            raise HILError(name)

    def open(self, card_type, card_identifier):
        self._call("open", card_type, card_identifier)

    def close(self):
        self._call("close")

    def write_analog(self, channels, num_channels, buffer):
        self._call("write_analog", tuple(int(c) for c in channels), num_channels,
                   tuple(float(v) for v in buffer))
        self.volts = np.array(buffer[:num_channels], float)

    def set_encoder_counts(self, channels, num_channels, buffer):
        self._call("set_encoder_counts", tuple(int(c) for c in channels), num_channels,
                   tuple(int(v) for v in buffer))

    def watchdog_set_analog_expiration_state(self, channels, num_channels, voltages):
        self._call("watchdog_set_analog_expiration_state", tuple(int(c) for c in channels),
                   num_channels, tuple(float(v) for v in voltages))

    def watchdog_start(self, timeout):
        self._call("watchdog_start", timeout)

    def watchdog_reload(self):
        self._call("watchdog_reload")
        return 1

    def watchdog_stop(self):
        self._call("watchdog_stop")

    def task_create_encoder_reader(self, samples_in_buffer, channels, num_channels):
        self._call("task_create_encoder_reader", samples_in_buffer,
                   tuple(int(c) for c in channels), num_channels)
        return "task"

    def task_start(self, task, clock, frequency, num_samples):
        self._call("task_start", task, clock, frequency, num_samples)

    def task_read_encoder(self, task, num_samples, buffer):
        self._call("task_read_encoder", task, num_samples)
        buffer[:] = SIMULATOR(self.volts) if SIMULATOR else 0
        return num_samples

    def task_stop(self, task):
        self._call("task_stop", task)

    def task_delete(self, task):
        self._call("task_delete", task)
'''


@pytest.fixture
def hardware(tmp_path, monkeypatch):
    """The fake quanser.hardware importable for this test."""
    package = tmp_path / "fake" / "quanser"
    package.mkdir(parents=True)
    (package / "__init__.py").write_text("")
    (package / "hardware.py").write_text(FAKE_HARDWARE)
    monkeypatch.syspath_prepend(str(tmp_path / "fake"))
    for name in ("quanser", "quanser.hardware"):
        monkeypatch.delitem(sys.modules, name, raising=False)
    import quanser.hardware

    yield quanser.hardware
    for name in ("quanser", "quanser.hardware"):
        sys.modules.pop(name, None)


def test_quanser_uris_and_options_are_checked():
    rig = open_rig("quanser://q8_usb/0@tcpip://localhost:18950?signs=1,-1,1&gain=3")
    assert (rig.card_type, rig.identifier) == ("q8_usb", "0@tcpip://localhost:18950")
    assert rig.signs == (1, -1, 1) and rig.gain == (3.0,) and rig.encoders == (2, 0, 1)
    for uri, message in [("quanser://q8_usb", "expected quanser://CARD/ID"),
                         ("quanser://q8_usb/0?speed=3", "unknown option 'speed'"),
                         ("quanser://q8_usb/0?signs=1,2,1", "each sign is 1 or -1"),
                         ("quanser://q8_usb/0?outputs=0,0", "distinct channel numbers"),
                         ("quanser://q8_usb/0?counts=4096", "expected 3 int")]:  # fmt: skip
        with pytest.raises(ConfigError, match=message):
            open_rig(uri)


def test_quanser_without_its_sdk_is_a_one_line_error(monkeypatch, tmp_path, capsys):
    monkeypatch.setitem(sys.modules, "quanser", None)  # import quanser.hardware fails
    code = main(["hil", "--rig", "quanser://q8_usb/0", "quanser-nominal", "--controller",
                 "adaptive-lab", "--duration", "1", "--out", str(tmp_path)])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "not on PyPI: install the Quanser SDK" in err


def test_quanser_backend_calls_units_signs_and_shutdown_order(hardware):
    scenario = dataclasses.replace(preset("quanser-nominal"), duration=0.03,
                                   controller=make_controller("adaptive-lab"))  # fmt: skip
    rig = open_rig("quanser://q8_usb/0?signs=1,1,-1&output_signs=1,-1&gain=3&vmax=20"
                   "&offsets=-0.5,0,0&watchdog=0.2")  # fmt: skip
    hardware.SIMULATOR = lambda volts: np.array([0, 0, 0], np.int32)
    run = run_hil(scenario, rig)
    assert run.outcome == "completed"
    calls = [c[0] for c in hardware.CALLS]
    assert calls[:8] == ["open", "write_analog", "watchdog_set_analog_expiration_state",
                         "set_encoder_counts", "watchdog_start", "task_create_encoder_reader",
                         "task_start", "task_read_encoder"]  # fmt: skip
    assert hardware.CALLS[0] == ("open", "q8_usb", "0")
    assert hardware.CALLS[2] == ("watchdog_set_analog_expiration_state", (0, 1), 2, (0.0, 0.0))
    assert hardware.CALLS[4] == ("watchdog_start", 0.2)
    assert hardware.CALLS[5] == ("task_create_encoder_reader", 10, (2, 0, 1), 3)
    assert hardware.CALLS[6] == ("task_start", "task", 0, 100.0, -1)
    # every write reloads the watchdog just before it; the end: zeros, then the task, the
    # watchdog and the card
    body = calls[7:-5]
    assert body == ["task_read_encoder", "watchdog_reload", "write_analog"] * 4  # 4 samples
    assert calls[-5:] == ["write_analog", "task_stop", "task_delete", "watchdog_stop", "close"]
    assert hardware.CALLS[-5][3] == (0.0, 0.0)
    # the units: V = F / K_f / gain, each output's sign applied; the angles: offsets and signs
    kf = scenario.extensions.thrust_constant
    writes = [c for c in hardware.CALLS if c[0] == "write_analog"][1:-1]
    for (_, channels, n, volts), u in zip(writes, run.result.u, strict=True):
        front, back = np.clip([(u[0] + u[1]) / 2 / kf, (u[0] - u[1]) / 2 / kf], -20, 20)
        assert channels == (0, 1) and n == 2
        assert volts == pytest.approx((front / 3, -back / 3), rel=1e-12)
    assert run.result.x[0, :3] == pytest.approx([-0.5, 0.0, 0.0])


def test_hil_through_the_quanser_backend_closes_the_simulated_loop(hardware):
    # the fake card wired to the quanser-nominal plant, with its pitch encoder and back motor
    # wired backwards: the options put them right, and the loop is the simulation's
    scenario = dataclasses.replace(preset("quanser-nominal"), duration=2.0,
                                   controller=make_controller("adaptive-lab"))  # fmt: skip
    offline = scenario.run()
    plant = SteppablePlant(rig_scenario(scenario, horizon=3.0))
    quanta = np.asarray(scenario.sensors.quanta())
    kf = scenario.extensions.thrust_constant
    state = {"y": plant.reset(), "started": False}

    def card(volts):
        if state["started"]:
            front, back = 2.0 * volts[0] * kf, -2.0 * volts[1] * kf  # gain 2, back reversed
            state["y"] = plant.step(front + back, front - back)
        state["started"] = True
        counts = np.rint(state["y"][:3] / quanta).astype(np.int32)
        counts[2] = -counts[2]
        return counts

    hardware.SIMULATOR = card
    rig = open_rig("quanser://q8_usb/0?signs=1,1,-1&output_signs=1,-1&gain=2&vmax=1000")
    run = run_hil(scenario, rig)
    assert run.outcome == "completed"
    np.testing.assert_allclose(run.result.u, offline.u, rtol=1e-9, atol=1e-9)


def test_a_failing_card_is_closed_and_named(hardware, tmp_path, capsys):
    hardware.FAIL_ON = "task_start"
    code = main(["hil", "--rig", "quanser://q8_usb/0", "quanser-nominal", "--controller",
                 "adaptive-lab", "--duration", "1", "--out", str(tmp_path)])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2 and err == "heli3dof: error: quanser://q8_usb/0: card says no\n"
    calls = [c[0] for c in hardware.CALLS]
    assert calls[-5:] == ["task_start", "task_stop", "task_delete", "watchdog_stop", "close"]


# --------------------------------------------------------------------------- replay


def test_replay_of_a_perfectly_timed_rig_run_shows_no_gap(tmp_path, capsys):
    from heli3dof.rig.commands import save_run

    scenario = lab(3.0)
    run = run_hil(scenario, PlantRig(scenario))
    files = save_run(run, scenario, tmp_path)
    assert [Path(f).name for f in files] == [
        "realistic-adaptive-lab.csv", "realistic-adaptive-lab.json",
        "realistic-adaptive-lab.png", "realistic-adaptive-lab-timing.png",
    ]  # fmt: skip
    assert main(["replay", str(tmp_path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    # the CSV keeps 10 digits: the gap is that rounding (a real rig's is ≥ 1e-3)
    assert out["nrmse"] == pytest.approx({"eps": 0.0, "psi": 0.0, "theta": 0.0}, abs=1e-9)
    assert out["sigma_e_rig"] == pytest.approx(out["sigma_e_sim_measured"], rel=1e-12)
    assert out["sigma_e_sim"] == pytest.approx(scenario.run().metrics()["sigma_e"], rel=1e-12)
    assert Path(out["figure"]).name == "realistic-adaptive-lab-replay.png"
    assert (tmp_path / "realistic-adaptive-lab-replay.png").stat().st_size > 0


def test_a_rig_record_animates_like_a_simulated_run(tmp_path, capsys):
    # hil records a run as heli3dof run does: animate reads the rig's CSV and its summary.
    from heli3dof.animation import Track
    from heli3dof.rig.commands import save_run

    scenario = lab(2.0)
    save_run(run_hil(scenario, PlantRig(scenario)), scenario, tmp_path)
    csv = tmp_path / "realistic-adaptive-lab.csv"
    track = Track.from_csv(csv)
    assert track.t[0] == 0.0 and track.t[-1] == pytest.approx(2.0)
    gif = tmp_path / "rig.gif"
    assert main(["animate", str(csv), "--out", str(gif), "--quality", "draft"]) == 0
    assert gif.stat().st_size > 0 and "Traceback" not in capsys.readouterr().err


def test_replay_needs_a_folder_with_one_rig_run(tmp_path, capsys):
    assert main(["replay", str(tmp_path / "nothing")]) == 2
    assert "is not a folder" in capsys.readouterr().err
    assert main(["replay", str(tmp_path)]) == 2
    assert "holds no heli3dof hil summaries" in capsys.readouterr().err


@pytest.mark.slow
def test_the_rig_benchmark_runs():
    done = subprocess.run(
        [sys.executable, str(Path(SRC).parent / "benchmarks" / "bench_rig.py"), "--samples",
         "50", "--controllers", "pid,adaptive-lab", "--no-loop", "--json"],
        capture_output=True, text=True, timeout=300, env=env(),
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    report = json.loads(done.stdout)
    assert [r["controller"] for r in report["steps"]] == ["pid", "adaptive-lab"]
    for row in report["steps"]:
        assert isinstance(row["kept_control"], bool) and row["status"] in ("PASS", "MISS")
        assert row["ratio_p99"] == row["step_p99_s"] / row["kernel_p99_s"]
