"""FlightGear's net-FDM packet, version 24, as JSBSim's `<output type="FLIGHTGEAR">` and FlightGear's
native-fdm output send it: 408 bytes, big-endian (FlightGear's `net_fdm.hxx`; layout checked in
docs/live.md, The net-FDM packet).

`decode` turns one datagram into a `NetFdmSample` in SI units and the aircraft's own conventions
(NED world, forward-right-down body), or raises `PacketError` naming why it is dropped: the wrong
size, the wrong version, or a value that is not finite or not physical. The packet carries ZYX
Euler angles and their rates only (no quaternion, no body rates): the attitude is rebuilt from
the angles, and the body rates from the Euler rates (omega = E(phi, theta) eta_dot); near pitch
+/-90 deg both are as good as the sender's angles. `encode` is its inverse, for test senders.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

import numpy as np

from smp_flightsim.geometry import attitude as att

VERSION = 24
LAYOUT = struct.Struct("!II3d22fI4I36fI4fI3I9fIif10f")  # 408 bytes
SIZE = LAYOUT.size
FT = 0.3048
KT = 1852.0 / 3600.0

# indices into LAYOUT's unpacked tuple
_LON, _LAT, _ALT = 2, 3, 4
_AGL, _PHI, _THETA, _PSI, _ALPHA, _BETA = 5, 6, 7, 8, 9, 10
_PHIDOT, _THETADOT, _PSIDOT, _VCAS, _CLIMB = 11, 12, 13, 14, 15
_VN, _VE, _VD, _VU, _VV, _VW = 16, 17, 18, 19, 20, 21
_AX, _AY, _AZ = 22, 23, 24
_FIELDS_USED = 25  # everything before the stall warning; the rest (engines, gear, controls) is not used
_PLAUSIBLE_ABS = {_ALT: 1e6, _AGL: 1e6, _VCAS: 1e4, _CLIMB: 1e5, _VN: 1e5, _VE: 1e5, _VD: 1e5, _VU: 1e5, _VV: 1e5, _VW: 1e5, _AX: 3e4,
                  _AY: 3e4, _AZ: 3e4, _PHIDOT: 100.0, _THETADOT: 100.0, _PSIDOT: 100.0}  # fmt: skip


class PacketError(ValueError):
    """A datagram that is not a usable net-FDM packet; `reason` is one of "size", "version",
    "non-finite", "implausible"."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(f"{reason}: {detail}")
        self.reason = reason


@dataclass(frozen=True)
class NetFdmSample:
    """One packet in SI units: geodetic position (rad, rad, m), ZYX Euler angles of the body ->
    NED attitude (rad) and their rates (rad/s), airspeed (calibrated, m/s), the body-axis velocity
    (m/s) and the specific force at the pilot (m/s^2, forward-right-down)."""

    longitude_rad: float
    latitude_rad: float
    altitude_m: float
    euler_rad: tuple[float, float, float]  # phi, theta, psi
    euler_rates_rad_s: tuple[float, float, float]
    alpha_rad: float
    beta_rad: float
    airspeed_cas_m_s: float
    velocity_body_m_s: tuple[float, float, float]
    specific_force_body_m_s2: tuple[float, float, float]

    def quaternion(self) -> np.ndarray:
        """The attitude (w, x, y, z), body -> NED, from the Euler angles (either sign: keeping a
        stream sign-continuous is the receiver's)."""
        q = np.empty(4)
        att.from_euler_into(self.euler_rad[0], self.euler_rad[1], self.euler_rad[2], q)
        return q

    def body_rates_rad_s(self) -> np.ndarray:
        """p, q, r (rad/s) from the Euler rates: E(phi, theta) eta_dot."""
        out = np.empty(3)
        att.body_from_euler_rates_into(self.euler_rad[0], self.euler_rad[1], np.asarray(self.euler_rates_rad_s, dtype=np.float64), out)
        return out


def decode(data: bytes) -> NetFdmSample:
    """The sample in one datagram; `PacketError` when it is not a usable version-24 packet."""
    if len(data) != SIZE:
        raise PacketError("size", f"{len(data)} bytes, a version-{VERSION} packet has {SIZE}")
    v = LAYOUT.unpack(data)
    if v[0] != VERSION:
        raise PacketError("version", f"version {v[0]}, expected {VERSION}")
    used = v[2:_FIELDS_USED]
    if not all(math.isfinite(x) for x in used):
        raise PacketError("non-finite", "a position, attitude, rate, velocity or acceleration is NaN or infinite")
    if not (abs(v[_LAT]) <= math.pi / 2 + 1e-6 and abs(v[_LON]) <= 2 * math.pi + 1e-6 and all(abs(v[i]) <= 4 * math.pi for i in (_PHI, _THETA, _PSI))
            and all(abs(v[i]) <= lim for i, lim in _PLAUSIBLE_ABS.items())):  # fmt: skip
        raise PacketError("implausible", "a value is outside what an aircraft can do (angles, rates, speeds or accelerations)")
    return NetFdmSample(
        v[_LON], v[_LAT], v[_ALT], (v[_PHI], v[_THETA], v[_PSI]), (v[_PHIDOT], v[_THETADOT], v[_PSIDOT]), v[_ALPHA], v[_BETA], v[_VCAS] * KT,
        (v[_VU] * FT, v[_VV] * FT, v[_VW] * FT), (v[_AX] * FT, v[_AY] * FT, v[_AZ] * FT),
    )  # fmt: skip


def encode(s: NetFdmSample) -> bytes:
    """The version-24 packet of a sample (engines, tanks, gear and controls zero), as a sender makes it."""
    fields: list[float | int] = [VERSION, 0, s.longitude_rad, s.latitude_rad, s.altitude_m, 0.0, *s.euler_rad, s.alpha_rad, s.beta_rad,
                                 *s.euler_rates_rad_s, s.airspeed_cas_m_s / KT, 0.0, 0.0, 0.0, 0.0, *(x / FT for x in s.velocity_body_m_s),
                                 *(x / FT for x in s.specific_force_body_m_s2), 0.0, 0.0]  # fmt: skip
    fields += [0] + [0] * 4 + [0.0] * 36 + [0] + [0.0] * 4 + [0] + [0] * 3 + [0.0] * 9 + [0, 0, 0.0] + [0.0] * 10
    return LAYOUT.pack(*fields)
