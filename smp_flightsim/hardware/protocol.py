"""The UDP protocol between this application (the outer loop) and the rig's real-time target.

Specified for people in `docs/hardware-protocol.md`; this module is its one implementation.
All fields big-endian (network order); a CRC-32 (zlib) of every byte before it ends each packet.
Set-points are motor-side velocities, Eq. (13) in consistent units (rad/s of the ball-screw
motors and of the wheel motors before the 60:1 gearbox); encoders count 10000 per motor
revolution.

Version 2 carries the AHRS attitude as a unit quaternion (w, x, y, z; body -> base, f32);
version 1 (older rigs) carried ZYX Euler angles. Commands are the same in both but for the
version field. Decoded feedback always holds the quaternion: a version-1 packet's Euler angles
become one here, at the edge (`attitude.from_euler_into`), and encoding a version-1 packet (the
emulator of an old rig) derives them from the quaternion.

Version 3 is version 2 authenticated: the same fields, then the session id (u64) and, in place of
the CRC, a 16-byte HMAC-SHA-256 tag of every byte before it with the session's key of that
direction (`SessionKeys`; the handshake that makes them is `hardware.auth`). A version-3 packet
of another session is dropped as `session`, one whose tag is wrong as `auth`.
"""

from __future__ import annotations

import hashlib
import hmac
import math
import struct
import zlib
from dataclasses import dataclass, field
from enum import IntEnum, IntFlag

import numpy as np

from smp_flightsim.geometry import attitude as att
from smp_flightsim.model.params import MechanicalParams

VERSION = 2
VERSIONS = (2, 1)  # every unauthenticated version this side decodes, newest first
VERSION_AUTH = 3  # version 2 with a session id and an HMAC tag (`hardware.auth`)
TAG_BYTES = 16
COMMAND_MAGIC = 0x534D5043  # "SMPC"
FEEDBACK_MAGIC = 0x534D5046  # "SMPF"
_COMMAND = struct.Struct(">IHBBIQ6f")
_FEEDBACK = {1: struct.Struct(">IHHIIQ6q6f"), 2: struct.Struct(">IHHIIQ6q7f")}
_CRC = struct.Struct(">I")
_SESSION = struct.Struct(">Q")
_HEAD = struct.Struct(">IH")  # magic, version
COMMAND_SIZE = _COMMAND.size + _CRC.size  # 48 bytes, both versions
FEEDBACK_SIZE = {v: s.size + _CRC.size for v, s in _FEEDBACK.items()}  # 100 bytes (v1), 104 (v2)
COMMAND_AUTH_SIZE = _COMMAND.size + _SESSION.size + TAG_BYTES  # 68 bytes
FEEDBACK_AUTH_SIZE = _FEEDBACK[2].size + _SESSION.size + TAG_BYTES  # 124 bytes
COUNTS_PER_REV = 10000
QUATERNION_NORM_TOLERANCE = 1e-3  # feedback whose quaternion norm is further from 1 is dropped


class Mode(IntEnum):
    """What the drives are told to do."""

    STOP = 0  # ramp every drive to zero, then disable
    HOLD = 1  # drives enabled, zero velocity
    ENABLE = 2  # follow the set-points


class DriveStatus(IntFlag):
    """Feedback status bits."""

    ENABLED = 1 << 0
    FAULT = 1 << 1
    WATCHDOG = 1 << 2  # the target's own watchdog stopped the drives (no valid command for 100 ms)
    STAGE1_LIMIT = 1 << 3
    STAGE2_LIMIT = 1 << 4
    STAGE3_LIMIT = 1 << 5
    ESTOP = 1 << 6


class ProtocolError(ValueError):
    """A packet that must be dropped; `reason` is one of size, checksum, magic, version, value,
    and for version 3 session (another session's), auth (a wrong tag) and unauthenticated (no
    session is open, or a version-1/2 command to a rig that requires version 3; a version-2
    feedback packet there is dropped by its size)."""

    def __init__(self, message: str, reason: str) -> None:
        super().__init__(message)
        self.reason = reason


@dataclass(frozen=True)
class Command:
    sequence: int
    send_time_ns: int
    mode: Mode
    motor_rates_rad_s: tuple[float, float, float, float, float, float]
    version: int = VERSION


@dataclass(frozen=True)
class Feedback:
    sequence: int
    last_command_sequence: int
    status: DriveStatus
    time_ns: int
    encoder_counts: tuple[int, int, int, int, int, int]
    quaternion: tuple[float, float, float, float]  # AHRS attitude (w, x, y, z), body -> base
    body_rates_rad_s: tuple[float, float, float]  # AHRS p, q, r (body axes)
    version: int = VERSION  # the version it came in (or goes out in)


@dataclass(frozen=True)
class SessionKeys:
    """One authenticated session: its id and the key of each direction (32 bytes each; kept out
    of its repr, so no traceback or log shows them)."""

    session_id: int
    command_key: bytes = field(repr=False)
    feedback_key: bytes = field(repr=False)


def check_head(packet: bytes, size: int, layout: struct.Struct, magic: int, what: str) -> tuple[object, ...]:
    """The fields of a version-3 packet laid out as `layout` (magic and version first) whose size,
    magic and version are right; ProtocolError (size, magic, version) otherwise."""
    if len(packet) != size:
        raise ProtocolError(f"{what}: {len(packet)} bytes, expected {size} for version {VERSION_AUTH}", "size")
    fields = layout.unpack(packet[: layout.size])
    if fields[0] != magic:
        raise ProtocolError(f"{what}: bad magic 0x{fields[0]:08x}", "magic")
    if fields[1] != VERSION_AUTH:
        raise ProtocolError(f"{what}: version {fields[1]}, expected {VERSION_AUTH}", "version")
    return fields


def mac(key: bytes, body: bytes) -> bytes:
    """HMAC-SHA-256 of body with key, truncated to `TAG_BYTES`."""
    return hmac.new(key, body, hashlib.sha256).digest()[:TAG_BYTES]


def _seal_auth(body: bytes, session_id: int, key: bytes) -> bytes:
    body += _SESSION.pack(session_id)
    return body + mac(key, body)


def _open_auth(packet: bytes, size: int, magic: int, what: str, session: SessionKeys | None, key: bytes | None) -> bytes:
    """The version-2 body of a version-3 packet whose size, magic, session and tag are right."""
    check_head(packet, size, _HEAD, magic, what)
    if session is None or key is None:
        raise ProtocolError(f"{what}: no authenticated session is open", "unauthenticated")
    split = size - TAG_BYTES - _SESSION.size
    (sid,) = _SESSION.unpack(packet[split : split + _SESSION.size])
    if sid != session.session_id:
        raise ProtocolError(f"{what}: of another session", "session")
    if not tag_intact(key, packet):
        raise ProtocolError(f"{what}: wrong authentication tag", "auth")
    return packet[:split]


def tag_intact(key: bytes, packet: bytes) -> bool:
    """Whether the packet's last `TAG_BYTES` are `mac` of the bytes before them (constant time)."""
    return hmac.compare_digest(mac(key, packet[:-TAG_BYTES]), packet[-TAG_BYTES:])


def seal(body: bytes) -> bytes:
    """body and its CRC-32."""
    return body + _CRC.pack(zlib.crc32(body))


def crc_intact(packet: bytes) -> bool:
    """Whether the packet's last 4 bytes are the CRC-32 of the bytes before them."""
    return len(packet) >= _CRC.size and zlib.crc32(packet[:-4]) == _CRC.unpack(packet[-4:])[0]


def _open(packet: bytes, sizes: dict[int, int], magic: int, what: str, versions: tuple[int, ...]) -> tuple[bytes, int]:
    """The body and version of a packet whose size (`sizes`: per known version), checksum, magic
    and version (one of `versions`) are right."""
    if len(packet) not in sizes.values():
        expected = " or ".join(str(s) for s in sorted(set(sizes.values())))
        raise ProtocolError(f"{what}: {len(packet)} bytes, expected {expected}", "size")
    body = packet[:-4]
    if not crc_intact(packet):
        raise ProtocolError(f"{what}: bad checksum", "checksum")
    got_magic, version = struct.unpack(">IH", body[:6])
    if got_magic != magic:
        raise ProtocolError(f"{what}: bad magic 0x{got_magic:08x}", "magic")
    if version not in versions:
        speaks = "/".join(str(v) for v in versions)
        raise ProtocolError(f"{what}: unsupported version {version} (this side speaks {speaks})", "version")
    if len(packet) != sizes[version]:
        raise ProtocolError(f"{what}: {len(packet)} bytes, expected {sizes[version]} for version {version}", "size")
    return body, version


def encode_command(c: Command, session: SessionKeys | None = None) -> bytes:
    """The packet of `c` in `c.version`; version 3 needs the session."""
    if c.version not in (*VERSIONS, VERSION_AUTH):
        raise ValueError(f"command: no protocol version {c.version}")
    if not all(math.isfinite(v) for v in c.motor_rates_rad_s):
        raise ProtocolError("command: non-finite set-point", "value")
    body = _COMMAND.pack(COMMAND_MAGIC, c.version, int(c.mode), 0, c.sequence & 0xFFFFFFFF, c.send_time_ns, *c.motor_rates_rad_s)
    if c.version == VERSION_AUTH:
        if session is None:
            raise ValueError("command: version 3 needs an authenticated session")
        return _seal_auth(body, session.session_id, session.command_key)
    return seal(body)


def decode_command(packet: bytes, versions: tuple[int, ...] = (VERSION,), session: SessionKeys | None = None) -> Command:
    """The command in `packet` if it is valid and in one of `versions` (a rig speaks one); with
    versions (3,), authentic in `session` (None: no session open, every packet is refused)."""
    if VERSION_AUTH in versions and versions != (VERSION_AUTH,):
        raise ValueError("version 3 is spoken alone: a rig that authenticates takes no unauthenticated version")
    if versions == (VERSION_AUTH,):
        if len(packet) == COMMAND_SIZE and packet[:4] == COMMAND_MAGIC.to_bytes(4, "big"):
            raise ProtocolError("command: unauthenticated (version 1 or 2) to a rig that requires authentication", "unauthenticated")
        body = _open_auth(packet, COMMAND_AUTH_SIZE, COMMAND_MAGIC, "command", session, session.command_key if session else None)
        version = VERSION_AUTH
    else:
        body, version = _open(packet, {v: COMMAND_SIZE for v in VERSIONS}, COMMAND_MAGIC, "command", versions)
    _, _, mode, _, seq, t, *rates = _COMMAND.unpack(body)
    if mode not in Mode._value2member_map_:
        raise ProtocolError(f"command: unknown mode {mode}", "value")
    if not all(math.isfinite(v) for v in rates):
        raise ProtocolError("command: non-finite set-point", "value")
    return Command(seq, t, Mode(mode), tuple(rates), version)  # type: ignore[arg-type]


def encode_feedback(f: Feedback, session: SessionKeys | None = None) -> bytes:
    """The packet of `f` in `f.version`; version 1 carries the ZYX Euler angles of f's quaternion
    (roll and yaw in [-pi, pi], as an old rig's AHRS reports them); version 3 needs the session."""
    head = (FEEDBACK_MAGIC, f.version, int(f.status), f.sequence & 0xFFFFFFFF, f.last_command_sequence & 0xFFFFFFFF, f.time_ns)
    if f.version == VERSION_AUTH:
        if session is None:
            raise ValueError("feedback: version 3 needs an authenticated session")
        body = _FEEDBACK[2].pack(*head, *f.encoder_counts, *f.quaternion, *f.body_rates_rad_s)
        return _seal_auth(body, session.session_id, session.feedback_key)
    if f.version == 2:
        ahrs: tuple[float, ...] = f.quaternion
    elif f.version == 1:
        euler = np.empty(3)
        att.euler_into(np.asarray(f.quaternion, dtype=np.float64), np.zeros(3), euler)
        ahrs = tuple(float(a) for a in euler)
    else:
        raise ValueError(f"feedback: no protocol version {f.version}")
    return seal(_FEEDBACK[f.version].pack(*head, *f.encoder_counts, *ahrs, *f.body_rates_rad_s))


def decode_feedback(packet: bytes, versions: tuple[int, ...] = VERSIONS, session: SessionKeys | None = None) -> Feedback:
    """The feedback in `packet` if it is valid and in one of `versions` (with versions (3,),
    authentic in `session`); the attitude as a quaternion whatever the version (checked to be
    finite and unit to within 1e-3, not normalised)."""
    if VERSION_AUTH in versions and versions != (VERSION_AUTH,):
        raise ValueError("version 3 is spoken alone: a rig that authenticates takes no unauthenticated version")
    if versions == (VERSION_AUTH,):
        body = _open_auth(packet, FEEDBACK_AUTH_SIZE, FEEDBACK_MAGIC, "feedback", session, session.feedback_key if session else None)
        version, layout = VERSION_AUTH, 2
    else:
        body, version = _open(packet, FEEDBACK_SIZE, FEEDBACK_MAGIC, "feedback", versions)
        layout = version
    vals = _FEEDBACK[layout].unpack(body)
    _, _, status, seq, last, t = vals[:6]
    counts, ahrs = vals[6:12], vals[12:]
    if not all(math.isfinite(v) for v in ahrs):
        raise ProtocolError("feedback: non-finite AHRS value", "value")
    if version == 1:
        q = np.empty(4)
        att.from_euler_into(ahrs[0], ahrs[1], ahrs[2], q)
        quat = tuple(float(c) for c in q)
    else:
        quat = tuple(ahrs[:4])
        norm = math.sqrt(sum(c * c for c in quat))
        if not abs(norm - 1.0) <= QUATERNION_NORM_TOLERANCE:
            raise ProtocolError(f"feedback: attitude quaternion of norm {norm:.6g}, not unit", "value")
    return Feedback(seq, last, DriveStatus(status), t, tuple(counts), quat, tuple(ahrs[-3:]), version)  # type: ignore[arg-type]


def motor_rates(joint_rates: np.ndarray, mech: MechanicalParams = MechanicalParams()) -> np.ndarray:
    """Eq. (13): motor-side velocity set-points (rad/s) for joint rates (m/s x3, rad/s x3)."""
    return mech.motor_rate_factors() * np.asarray(joint_rates, dtype=float)


def joints_from_counts(counts: np.ndarray, mech: MechanicalParams = MechanicalParams()) -> np.ndarray:
    """Joint positions (m x3, rad x3) from motor encoder counts."""
    return np.asarray(counts, dtype=float) * (2 * math.pi / COUNTS_PER_REV) / mech.motor_rate_factors()


def counts_from_joints(q: np.ndarray, mech: MechanicalParams = MechanicalParams()) -> np.ndarray:
    """Motor encoder counts (rounded) of joint positions, as the rig's drives report them."""
    return np.round(np.asarray(q, dtype=float) * mech.motor_rate_factors() * COUNTS_PER_REV / (2 * math.pi)).astype(np.int64)
