"""The cue gap over a run: how far the rotation stage's reference left the aircraft, for how long,
and how soon it came back against the least time the platform's limits allowed (`cue_gap_summary`).
Frames and units as `rotation`."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cueing.rotation import FeasibilityParams, RotationCapability, RotationResult, gap_into, rate_along, rate_range
from smp_flightsim.geometry import attitude as att
from smp_flightsim.jit import kernel

_TWO_PI = 2.0 * math.pi

REACH_WINDOW = 3000  # samples searched for `_first_reachable` (60 s at 50 Hz)


@kernel
def _first_reachable(qr: np.ndarray, wr: np.ndarray, qa: np.ndarray, wa: np.ndarray, amap: np.ndarray, boff: np.ndarray, vm: np.ndarray,
                     am: np.ndarray, t: np.ndarray) -> float:  # fmt: skip
    """A lower bound on the time for a reference leaving attitude qr at body rate wr to be on the
    aircraft (attitude and rate): the first t[j] - t[0] at which the rotation from qr to the
    aircraft's sample j, either way round about its axis n, is within the largest angle a rate
    along n can sweep by then, the rate bounded by the capability at each sample m (amap[m],
    boff[m] with the bounds vm), by the acceleration from the start rate and by the deceleration
    to the aircraft's rate at j; -1 when none within `REACH_WINDOW` samples."""
    base_r, e, n, w = np.empty(3), np.empty(3), np.empty(3), np.empty(3)
    att.rotate_into(qr, wr, base_r)
    for j in range(min(len(qa), REACH_WINDOW)):
        theta = gap_into(qr, qa[j], e)
        if theta < 1e-9:
            return t[j] - t[0]
        att.rotate_into(qa[j], wa[j], w)
        for way in range(2):
            sign = 1.0 if way == 0 else -1.0
            for i in range(3):
                n[i] = sign * e[i] / theta
            need = theta if way == 0 else _TWO_PI - theta
            v0 = n[0] * base_r[0] + n[1] * base_r[1] + n[2] * base_r[2]
            v1 = n[0] * w[0] + n[1] * w[1] + n[2] * w[2]
            acc = 0.0
            for m in range(j + 1):
                acc = max(acc, rate_along(amap[m], n, am))
            tau = t[j] - t[0]
            swept = 0.0
            for m in range(j):
                tm = t[m] - t[0]
                swept += (t[m + 1] - t[m]) * min(rate_range(amap[m], boff[m], w, n, vm)[1], v0 + acc * tm, v1 + acc * (tau - tm))
            if swept >= need:
                return tau
    return -1.0


@dataclass(frozen=True)
class CueGapSummary:
    """The cue gap over a run: its maximum and RMS (deg), the time it spent above 1 deg (s), how
    many times the reference left the aircraft (`episodes`), and for the episode with the largest
    gap: when the aircraft came back within the capability for good (`released_at_s`), how long the
    gap then took to close (`closed_in_s`) and the least time the limits allowed
    (`limits_allow_s`: the first moment the aircraft, as it then flew, was within reach of a
    time-optimal move at the reference's limits, `_first_reachable`); None when the gap did not
    close by the end (or there was none)."""

    max_deg: float
    rms_deg: float
    above_1deg_s: float
    episodes: int
    released_at_s: float | None
    closed_in_s: float | None
    limits_allow_s: float | None

    def as_dict(self) -> dict[str, float | int | None]:
        return {"max_deg": self.max_deg, "rms_deg": self.rms_deg, "above_1deg_s": self.above_1deg_s, "episodes": self.episodes,
                "released_at_s": self.released_at_s, "closed_in_s": self.closed_in_s, "limits_allow_s": self.limits_allow_s}  # fmt: skip


def cue_gap_summary(time_s: np.ndarray, res: RotationResult, aircraft_quat: np.ndarray, aircraft_rate: np.ndarray,
                    capability: RotationCapability, params: FeasibilityParams) -> CueGapSummary:  # fmt: skip
    """The figures of `CueGapSummary` from the stage's output `res` for the aircraft's samples
    (quaternions (n, 4), body rates (n, 3)) on the time grid time_s under `capability`."""
    deg = np.degrees(res.gap_rad)
    n = len(deg)
    dt = float(time_s[1] - time_s[0]) if n > 1 else 0.0
    edges = np.diff(np.r_[0, (~res.locked).astype(np.int8), 0])
    starts, stops = np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0]  # unlocked runs [start, stop)
    released = closed = allow = None
    if starts.size:
        worst = int(np.argmax([deg[a:b].max() for a, b in zip(starts, stops)]))
        a, b = int(starts[worst]), int(stops[worst])
        out = np.nonzero(~res.aircraft_feasible[a:b])[0]
        k = a + (int(out[-1]) + 1 if out.size else 0)  # the aircraft within the capability from k on
        if b < n:  # the gap closed (at b) before the end
            released, closed = float(time_s[k]), float(time_s[b] - time_s[k])
            vm = (1.0 - params.rate_margin) * capability.rate_limit
            am = (1.0 - params.accel_margin) * capability.accel_limit
            c = np.ascontiguousarray
            first = _first_reachable(res.quat[k], res.rate[k], c(aircraft_quat[k:b + 1]), c(aircraft_rate[k:b + 1]), c(capability.actuator_map[k:b + 1]),
                                     c(capability.actuator_offset[k:b + 1]), vm, am, c(time_s[k:b + 1]))  # fmt: skip
            allow = float(first) if first >= 0.0 else None
    return CueGapSummary(float(deg.max()) if n else 0.0, float(np.sqrt(np.mean(deg**2))) if n else 0.0, float(np.count_nonzero(deg > 1.0) * dt),
                         int(starts.size), released, closed, allow)  # fmt: skip
