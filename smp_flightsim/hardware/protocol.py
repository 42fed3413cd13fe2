"""The UDP protocol between this application (the outer loop) and the rig's real-time target.

Specified for people in `docs/hardware-protocol.md`; this module is its one implementation.
All fields big-endian (network order); a CRC-32 (zlib) of every byte before it ends each packet.
Set-points are motor-side velocities, Eq. (13) in consistent units (rad/s of the ball-screw
motors and of the wheel motors before the 60:1 gearbox); encoders count 10000 per motor
revolution.
"""

from __future__ import annotations

import math
import struct
import zlib
from dataclasses import dataclass
from enum import IntEnum, IntFlag

import numpy as np

from smp_flightsim.model.params import MechanicalParams

VERSION = 1
COMMAND_MAGIC = 0x534D5043  # "SMPC"
FEEDBACK_MAGIC = 0x534D5046  # "SMPF"
_COMMAND = struct.Struct(">IHBBIQ6f")
_FEEDBACK = struct.Struct(">IHHIIQ6q6f")
_CRC = struct.Struct(">I")
COMMAND_SIZE = _COMMAND.size + _CRC.size  # 48 bytes
FEEDBACK_SIZE = _FEEDBACK.size + _CRC.size  # 100 bytes
COUNTS_PER_REV = 10000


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
    """A packet that must be dropped; `reason` is one of size, checksum, magic, version, value."""

    def __init__(self, message: str, reason: str) -> None:
        super().__init__(message)
        self.reason = reason


@dataclass(frozen=True)
class Command:
    sequence: int
    send_time_ns: int
    mode: Mode
    motor_rates_rad_s: tuple[float, float, float, float, float, float]


@dataclass(frozen=True)
class Feedback:
    sequence: int
    last_command_sequence: int
    status: DriveStatus
    time_ns: int
    encoder_counts: tuple[int, int, int, int, int, int]
    euler_rad: tuple[float, float, float]  # AHRS roll, pitch, yaw (ZYX, platform base frame)
    body_rates_rad_s: tuple[float, float, float]


def _seal(body: bytes) -> bytes:
    return body + _CRC.pack(zlib.crc32(body))


def _open(packet: bytes, size: int, magic: int, what: str) -> bytes:
    if len(packet) != size:
        raise ProtocolError(f"{what}: {len(packet)} bytes, expected {size}", "size")
    body, (crc,) = packet[:-4], _CRC.unpack(packet[-4:])
    if zlib.crc32(body) != crc:
        raise ProtocolError(f"{what}: bad checksum", "checksum")
    got_magic, version = struct.unpack(">IH", body[:6])
    if got_magic != magic:
        raise ProtocolError(f"{what}: bad magic 0x{got_magic:08x}", "magic")
    if version != VERSION:
        raise ProtocolError(f"{what}: unsupported version {version} (this side speaks {VERSION})", "version")
    return body


def encode_command(c: Command) -> bytes:
    if not all(math.isfinite(v) for v in c.motor_rates_rad_s):
        raise ProtocolError("command: non-finite set-point", "value")
    return _seal(_COMMAND.pack(COMMAND_MAGIC, VERSION, int(c.mode), 0, c.sequence & 0xFFFFFFFF, c.send_time_ns, *c.motor_rates_rad_s))


def decode_command(packet: bytes) -> Command:
    body = _open(packet, COMMAND_SIZE, COMMAND_MAGIC, "command")
    _, _, mode, _, seq, t, *rates = _COMMAND.unpack(body)
    if mode not in Mode._value2member_map_:
        raise ProtocolError(f"command: unknown mode {mode}", "value")
    if not all(math.isfinite(v) for v in rates):
        raise ProtocolError("command: non-finite set-point", "value")
    return Command(seq, t, Mode(mode), tuple(rates))  # type: ignore[arg-type]


def encode_feedback(f: Feedback) -> bytes:
    return _seal(
        _FEEDBACK.pack(FEEDBACK_MAGIC, VERSION, int(f.status), f.sequence & 0xFFFFFFFF, f.last_command_sequence & 0xFFFFFFFF,
                       f.time_ns, *f.encoder_counts, *f.euler_rad, *f.body_rates_rad_s)  # fmt: skip
    )


def decode_feedback(packet: bytes) -> Feedback:
    body = _open(packet, FEEDBACK_SIZE, FEEDBACK_MAGIC, "feedback")
    vals = _FEEDBACK.unpack(body)
    _, _, status, seq, last, t = vals[:6]
    counts, ahrs = vals[6:12], vals[12:18]
    if not all(math.isfinite(v) for v in ahrs):
        raise ProtocolError("feedback: non-finite AHRS value", "value")
    return Feedback(seq, last, DriveStatus(status), t, tuple(counts), tuple(ahrs[:3]), tuple(ahrs[3:]))  # type: ignore[arg-type]


def motor_rates(joint_rates: np.ndarray, mech: MechanicalParams = MechanicalParams()) -> np.ndarray:
    """Eq. (13): motor-side velocity set-points (rad/s) for joint rates (m/s x3, rad/s x3)."""
    return mech.motor_rate_factors() * np.asarray(joint_rates, dtype=float)


def joints_from_counts(counts: np.ndarray, mech: MechanicalParams = MechanicalParams()) -> np.ndarray:
    """Joint positions (m x3, rad x3) from motor encoder counts."""
    return np.asarray(counts, dtype=float) * (2 * math.pi / COUNTS_PER_REV) / mech.motor_rate_factors()


def counts_from_joints(q: np.ndarray, mech: MechanicalParams = MechanicalParams()) -> np.ndarray:
    """Motor encoder counts (rounded) of joint positions, as the rig's drives report them."""
    return np.round(np.asarray(q, dtype=float) * mech.motor_rate_factors() * COUNTS_PER_REV / (2 * math.pi)).astype(np.int64)
