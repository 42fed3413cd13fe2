"""`python -m bench.link_auth`: what authenticating the rig link costs the 50 Hz loop.

Per control period the outer loop encodes one command and decodes the feedback of that period
(5 packets at the emulator's 250 Hz); the rig does the reverse. `link_auth_us` is the extra time
per period of protocol version 3 (HMAC-SHA-256 tags, `hardware.auth`) over version 2 (CRC-32) on
the outer loop's side, the median over blocks of 1000 periods, the two versions alternated in
one run; the rig's side and the absolute times are printed beside it.
"""

from __future__ import annotations

import secrets
import time
from typing import Any

import numpy as np

from smp_flightsim.hardware.protocol import (
    Command,
    DriveStatus,
    Feedback,
    Mode,
    SessionKeys,
    decode_command,
    decode_feedback,
    encode_command,
    encode_feedback,
)

FEEDBACK_PER_PERIOD = 5


def _packets(version: int, keys: SessionKeys | None) -> tuple[Command, bytes, Feedback, bytes]:
    cmd = Command(7, 123456789, Mode.ENABLE, (0.1, -0.2, 0.3, 1.5, -2.5, 3.5), version)
    fb = Feedback(9, 7, DriveStatus.ENABLED, 987654321, (1, -2, 3, 40000, -50000, 60000), (0.9, 0.1, 0.3, 0.3), (0.01, -0.02, 0.03), version)
    return cmd, encode_command(cmd, keys), fb, encode_feedback(fb, keys)


def _block(version: int, keys: SessionKeys | None, periods: int) -> tuple[float, float]:
    """(outer loop, rig) seconds per period over `periods` periods."""
    cmd, cmd_pkt, fb, fb_pkt = _packets(version, keys)
    versions = (version,)
    t0 = time.perf_counter()
    for _ in range(periods):
        encode_command(cmd, keys)
        for _ in range(FEEDBACK_PER_PERIOD):
            decode_feedback(fb_pkt, versions, keys)
    t1 = time.perf_counter()
    for _ in range(periods):
        decode_command(cmd_pkt, versions, keys)
        for _ in range(FEEDBACK_PER_PERIOD):
            encode_feedback(fb, keys)
    t2 = time.perf_counter()
    return (t1 - t0) / periods, (t2 - t1) / periods


def measure(blocks: int = 30, periods: int = 1000) -> dict[str, Any]:
    keys = SessionKeys(secrets.randbits(64), secrets.token_bytes(32), secrets.token_bytes(32))
    v2, v3 = [], []
    for _ in range(blocks):
        v2.append(_block(2, None, periods))
        v3.append(_block(3, keys, periods))
    a2, a3 = np.median(np.array(v2), axis=0) * 1e6, np.median(np.array(v3), axis=0) * 1e6
    return {"link_auth_us": float(a3[0] - a2[0]), "link_auth_rig_us": float(a3[1] - a2[1]), "link_v2_period_us": float(a2[0]),
            "link_v3_period_us": float(a3[0])}  # fmt: skip


if __name__ == "__main__":
    r = measure()
    print(f"link_auth_us {r['link_auth_us']:.1f} (outer loop, per 50 Hz period: 1 command + {FEEDBACK_PER_PERIOD} feedback; "
          f"version 2 {r['link_v2_period_us']:.1f} us, version 3 {r['link_v3_period_us']:.1f} us); the rig's side +{r['link_auth_rig_us']:.1f} us")
