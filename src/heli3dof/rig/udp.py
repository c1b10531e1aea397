"""The ``udp://HOST:PORT`` backend: a rig that speaks ``protocol`` (``heli3dof rig serve``, or
any server written to docs/rig.md).

``open`` sends HELLO (the host's sample rate) and waits for WELCOME (the rig's rate, encoders,
command unit and limits); ``read`` returns the newest measurement not yet read (older ones
waiting behind it are stale), waiting for one at most ``timeout``; ``write`` sends a COMMAND
answering that measurement; ``safe`` a COMMAND with the SAFE flag; ``close`` a BYE.
"""

from __future__ import annotations

import contextlib
import math
import select
import socket
import time
import urllib.parse
from typing import cast

import numpy as np

from ..errors import ConfigError
from . import protocol as P
from .base import LinkLost, Measurement, Rig, RigInfo

HANDSHAKE_TIMEOUT = 2.0  # [s]
HANDSHAKE_TRIES = 4


def parse_address(uri: str, what: str = "--rig") -> tuple[str, int]:
    """(host, port) of udp://HOST:PORT."""
    parts = urllib.parse.urlsplit(uri)
    try:
        port = parts.port
    except ValueError:
        port = None
    if parts.scheme != "udp" or not parts.hostname or port is None or parts.path not in ("", "/"):
        raise ConfigError(f"{what} {uri!r}: expected udp://HOST:PORT (e.g. udp://127.0.0.1:18950)")
    return parts.hostname, port


class UdpRig(Rig):
    """A rig at udp://HOST:PORT (see the module docstring)."""

    def __init__(self, host: str, port: int):
        self.host, self.port = host, port
        self.uri = f"udp://{host}:{port}"
        self.sock: socket.socket | None = None
        self.receiver = P.Receiver(kinds=(P.MEASUREMENT,))
        self.info: RigInfo | None = None
        self._seq = 0
        self._answer = 0
        self._last_read = -1

    @classmethod
    def from_uri(cls, uri: str) -> UdpRig:
        return cls(*parse_address(uri))

    def _opened(self) -> tuple[socket.socket, RigInfo | None]:
        """The socket and the rig's info (None during the handshake) of an open rig."""
        if self.sock is None:
            raise RuntimeError(f"the rig at {self.uri} is not open (call open first)")
        return self.sock, self.info

    def _send(self, kind, *body, flags=0) -> None:
        self._seq += 1
        self._opened()[0].send(P.pack(kind, self._seq, time.monotonic(), *body, flags=flags))

    def open(self, fs: float) -> RigInfo:
        try:
            infos = socket.getaddrinfo(self.host, self.port, type=socket.SOCK_DGRAM)
        except socket.gaierror as exc:
            raise ConfigError(f"--rig {self.uri}: cannot resolve {self.host!r} ({exc})") from None
        family, _, _, _, address = infos[0]
        self.sock = socket.socket(family, socket.SOCK_DGRAM)
        try:
            self.sock.connect(address)
            self.receiver.reset(peer=address)
            self.info = self._handshake(fs)
        except BaseException:
            self.sock.close()
            self.sock = None
            raise
        return self.info

    def _handshake(self, fs: float) -> RigInfo:
        why = "no answer"
        sock = self._opened()[0]
        for _ in range(HANDSHAKE_TRIES):
            self._send(P.HELLO, float(fs))
            end = time.monotonic() + HANDSHAKE_TIMEOUT / HANDSHAKE_TRIES
            while (left := end - time.monotonic()) > 0:
                if not select.select([sock], [], [], left)[0]:
                    break
                try:
                    data = sock.recv(2048)
                except ConnectionRefusedError:
                    why = "connection refused: nothing listens there"
                    break
                try:
                    frame = P.unpack(data)
                except P.Rejected as bad:
                    if bad.reason == "version":
                        raise P.ProtocolError(
                            f"the rig at {self.uri} speaks protocol version {bad.version}; "
                            f"this heli3dof speaks version {P.VERSION}"
                        ) from None
                    continue
                if frame.kind == P.WELCOME:
                    return self._welcome(frame, fs)
        raise ConfigError(f"no rig answers at {self.uri} ({why} within "
                          f"{HANDSHAKE_TIMEOUT:g} s)")  # fmt: skip

    def _welcome(self, frame: P.Frame, fs: float) -> RigInfo:
        status, unit, _, rig_fs, period, c1, c2, c3, lo, hi = frame.body
        if status == P.REFUSED_FS:
            raise ConfigError(
                f"the rig at {self.uri} runs at fs = {rig_fs:g} Hz and cannot serve fs = "
                f"{fs:g} Hz (set the scenario's fs to {rig_fs:g})"
            )
        if status == P.REFUSED_BUSY:
            raise ConfigError(f"the rig at {self.uri} is busy with another host")
        valid = status == P.ACCEPTED and unit in P.UNIT_NAMES and min(c1, c2, c3) > 0
        if not (valid and period > 0 and math.isfinite(period)):
            raise P.ProtocolError(f"the rig at {self.uri} sent an invalid WELCOME {frame.body}")
        if unit == P.UNIT_VOLT and self.thrust_constant is None:
            raise ConfigError(f"the rig at {self.uri} takes voltages: the scenario needs "
                              "extensions.thrust_constant [N/V]")  # fmt: skip
        return RigInfo(rig_fs, period, (c1, c2, c3), P.UNIT_NAMES[unit], (lo, hi))

    def read(self, timeout: float) -> Measurement:
        end = time.monotonic() + timeout
        newest = None
        sock, info = self._opened()
        while True:
            wait = 0.0 if newest is not None else max(0.0, end - time.monotonic())
            if not select.select([sock], [], [], wait)[0]:
                if newest is not None:
                    break
                if time.monotonic() >= end:
                    raise LinkLost(f"no measurement from {self.uri} within {timeout:.3g} s")
                continue
            try:
                data, address = sock.recvfrom(2048)
            except ConnectionRefusedError:
                raise LinkLost(f"the rig at {self.uri} is gone (connection refused)") from None
            frame = self.receiver.accept(data, address)
            if frame is None or frame.seq <= self._last_read:
                continue
            if newest is not None:
                self.receiver.drops.stale += 1
            newest = frame
        self._last_read = newest.seq
        self._answer = newest.seq
        c = newest.body[:3]
        q = 2.0 * math.pi / np.asarray(cast(RigInfo, info).counts_per_rev, float)
        return Measurement(newest.seq, newest.stamp, np.asarray(c, float) * q, c, newest.body[3])

    def write(self, u1: float, u2: float) -> None:
        front, back = 0.5 * (u1 + u2), 0.5 * (u1 - u2)
        if cast(RigInfo, self._opened()[1]).unit == "V":
            k = cast(float, self.thrust_constant)  # _welcome refuses a voltage rig without it
            front, back = front / k, back / k
        self._send(P.COMMAND, self._answer, front, back)

    def safe(self) -> None:
        if self.sock is not None:
            with contextlib.suppress(OSError):
                self._send(P.COMMAND, self._answer, 0.0, 0.0, flags=P.FLAG_SAFE)

    def close(self) -> None:
        if self.sock is not None:
            with contextlib.suppress(OSError):
                self._send(P.BYE)
            self.sock.close()
            self.sock = None

    def drops(self) -> dict[str, int]:
        return self.receiver.drops.as_dict()
