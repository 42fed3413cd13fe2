"""The outer loop's configuration: how it reaches and drives the rig (the session with it,
`session`, and the loop that flies it, `link`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from smp_flightsim.hardware.endpoint import Address
from smp_flightsim.hardware.safety import SafetyParams


@dataclass(frozen=True)
class HardwareConfig:
    """How the outer loop reaches and drives the rig (SI)."""

    rig: Address
    control_rate_hz: float = 50.0
    safety: SafetyParams = field(default_factory=SafetyParams)
    connect_timeout_s: float = 3.0
    healthy_packets: int = 5
    approach_speed_m_s: float = 0.02
    approach_rate_rad_s: float = math.radians(5.0)
    start_tolerance_m: float = 0.005
    start_tolerance_rad: float = math.radians(0.5)  # geodesic angle
    bind_host: str | None = None  # None: 127.0.0.1 for a loopback rig, else every interface
    realtime_priority: bool = True  # ask the OS for SCHED_FIFO while flying (needs root or CAP_SYS_NICE)
    key: bytes | None = field(default=None, repr=False)  # the rig's secret key (`hardware.auth`); None: unauthenticated
    hello_interval_s: float = 0.25  # the handshake's HELLO is sent again (the same one) this often until answered

    def __post_init__(self) -> None:
        if not (self.control_rate_hz > 0 and math.isfinite(self.control_rate_hz)):
            raise ValueError("control_rate_hz must be positive")
        if not (self.connect_timeout_s > 0 and self.healthy_packets >= 1):
            raise ValueError("connect_timeout_s must be positive and healthy_packets at least 1")
        if not (self.approach_speed_m_s > 0 and self.approach_rate_rad_s > 0):
            raise ValueError("approach speeds must be positive")
        if self.key is not None and len(self.key) != 32:
            raise ValueError("the rig's key must be 32 bytes")

    @property
    def rig_text(self) -> str:
        return f"{self.rig[0]}:{self.rig[1]}"

    def local_address(self) -> Address:
        host = self.bind_host if self.bind_host is not None else ("127.0.0.1" if self.rig[0].startswith("127.") else "0.0.0.0")
        return host, 0
