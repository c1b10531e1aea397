"""The rig protocol: little-endian UDP frames between a host (``heli3dof hil``) and a rig.

Every frame is one datagram: a 20-byte header, a body fixed by the frame's type, and a CRC-32
(zlib's, of everything before it). docs/rig.md lays them out byte by byte.

    header  magic u32 = 0x52443348 (b"H3DR")   version u16   type u8   flags u8
            seq u32 (the sender's counter)     stamp f64 (the sender's clock [s])

A MEASUREMENT's seq is the rig's sample number k in the session and its stamp the rig's
time k · dt [s]; every other frame's seq counts the sender's frames of that type upward.

The receiver (``Receiver``) drops and counts, never applies, a frame that is

- ``corrupt``: wrong length for its type, wrong magic, bad CRC, unknown type;
- ``version``: another protocol version;
- ``foreign``: from an address other than the peer's;
- ``duplicate``: the sequence number of the last frame accepted;
- ``out_of_order``: a lower sequence number than the last frame accepted;
- ``stale``: too old to act on (a command that answers a measurement more than
  ``STALE_SAMPLES`` samples before the rig's current one; a measurement behind a newer one
  already waiting in the socket).
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass, field
from typing import NamedTuple

from ..errors import Heli3dofError

MAGIC = 0x52443348  # b"H3DR" read as a little-endian u32
VERSION = 1
#: A command older than this many rig samples (by the measurement it answers) is stale.
STALE_SAMPLES = 2

HELLO, WELCOME, COMMAND, MEASUREMENT, BYE = 1, 2, 3, 4, 5
TYPE_NAMES = {HELLO: "hello", WELCOME: "welcome", COMMAND: "command",
              MEASUREMENT: "measurement", BYE: "bye"}  # fmt: skip

#: WELCOME status: the rig serves the session; or why it refuses.
ACCEPTED, REFUSED_FS, REFUSED_BUSY = 0, 1, 2
#: WELCOME unit of the motor commands: forces [N] or voltages [V].
UNIT_NEWTON, UNIT_VOLT = 0, 1
UNIT_NAMES = {UNIT_NEWTON: "N", UNIT_VOLT: "V"}

#: MEASUREMENT status bits.
WATCHDOG = 1  # the rig's watchdog expired: motors at zero
CLIPPED = 2  # the rig clipped the last command to its motor limits
FAULT = 4  # the rig is in a fault state (motors at zero)
SAFE = 8  # the host asked for motors off (a command with the SAFE flag)
STATUS_NAMES = {WATCHDOG: "watchdog", CLIPPED: "clipped", FAULT: "fault", SAFE: "safe"}

#: COMMAND flags.
FLAG_SAFE = 1  # motors off: the rig zeroes its outputs whatever the values

HEADER = struct.Struct("<IHBBId")  # 20 bytes
CRC = struct.Struct("<I")
BODIES = {
    HELLO: struct.Struct("<d"),  # fs [Hz] the host runs at
    WELCOME: struct.Struct("<BBHdd3I2d"),  # status, unit, reserved, fs, period, counts, limits
    COMMAND: struct.Struct("<I2d"),  # measurement seq answered, front, back
    MEASUREMENT: struct.Struct("<3iHHI"),  # counts, status, reserved, last command seq
    BYE: struct.Struct("<"),
}
SIZES = {kind: HEADER.size + body.size + CRC.size for kind, body in BODIES.items()}


class ProtocolError(Heli3dofError):
    """The peer speaks something else (another protocol version, or refuses the session)."""


class Frame(NamedTuple):
    """A decoded frame: its type, flags, sequence number, stamp [s] and body fields."""

    kind: int
    flags: int
    seq: int
    stamp: float
    body: tuple


def pack(kind: int, seq: int, stamp: float, *body, flags: int = 0, version: int = VERSION):
    """The bytes of one frame (``body``: the fields of its type, in order)."""
    head = HEADER.pack(MAGIC, version, kind, flags, seq & 0xFFFFFFFF, stamp)
    data = head + BODIES[kind].pack(*body)
    return data + CRC.pack(zlib.crc32(data))


class Rejected(Exception):
    """Why a datagram was dropped: ``reason`` is one of ``Drops``' fields."""

    def __init__(self, reason: str, version: int | None = None):
        super().__init__(reason)
        self.reason = reason
        self.version = version


def unpack(data: bytes) -> Frame:
    """The frame in ``data``; ``Rejected("corrupt")`` or ``Rejected("version")``."""
    if len(data) < HEADER.size + CRC.size:
        raise Rejected("corrupt")
    magic, version, kind, flags, seq, stamp = HEADER.unpack_from(data)
    if magic != MAGIC:
        raise Rejected("corrupt")
    if CRC.unpack_from(data, len(data) - CRC.size)[0] != zlib.crc32(data[: -CRC.size]):
        raise Rejected("corrupt")
    if version != VERSION:
        raise Rejected("version", version)
    if kind not in BODIES or len(data) != SIZES[kind]:
        raise Rejected("corrupt")
    body = BODIES[kind].unpack_from(data, HEADER.size)
    return Frame(kind, flags, seq, stamp, body)


@dataclass
class Drops:
    """Frames dropped, by reason."""

    corrupt: int = 0
    version: int = 0
    foreign: int = 0
    duplicate: int = 0
    out_of_order: int = 0
    stale: int = 0
    unexpected: int = 0  # a valid frame of a type this end does not take now

    def total(self) -> int:
        return sum(vars(self).values())

    def as_dict(self) -> dict[str, int]:
        return dict(vars(self))


@dataclass
class Receiver:
    """Accepts the frames of one peer in order: ``accept(data, address)`` returns the frame or
    None (the drop counted in ``drops``). ``peer`` None: the first address heard becomes it
    (``bind_peer`` sets it). Sequence numbers are checked per frame type."""

    kinds: tuple[int, ...]
    peer: tuple | None = None
    drops: Drops = field(default_factory=Drops)
    last_seq: dict = field(default_factory=dict)

    def reset(self, peer=None) -> None:
        self.peer = peer
        self.last_seq = {}

    def accept(self, data: bytes, address) -> Frame | None:
        if self.peer is not None and tuple(address[:2]) != tuple(self.peer[:2]):
            self.drops.foreign += 1
            return None
        try:
            frame = unpack(data)
        except Rejected as why:
            setattr(self.drops, why.reason, getattr(self.drops, why.reason) + 1)
            return None
        if frame.kind not in self.kinds:
            self.drops.unexpected += 1
            return None
        last = self.last_seq.get(frame.kind)
        if last is not None and frame.seq == last:
            self.drops.duplicate += 1
            return None
        if last is not None and frame.seq < last:
            self.drops.out_of_order += 1
            return None
        self.last_seq[frame.kind] = frame.seq
        return frame
