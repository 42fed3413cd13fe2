"""The outer loop's safety layer: every limit on what is sent to the rig is enforced here, once.

Joint-rate set-points (m/s for stages 1-3, rad/s for wheels 1-3) pass `SafetyLimiter.limit`
before they become motor set-points:
1. non-finite values stop the run (`UnsafeCommand`);
2. Table I's joint-rate limits clamp them;
3. soft stage limits `stage_margin_m` inside Table I's 0.285..0.745 m: towards a soft limit a
   stage may move only as fast as it can still brake at its acceleration limit before reaching
   it (discrete braking curve), and not at all beyond it;
4. the acceleration limit bounds the change from the previous set-point
   (`MechanicalParams.joint_accel_limits`: 4.9 m/s^2 stages, 102.6 rad/s^2 wheels).
The returned bits use `model.plant.LimitFlag`: a RATE bit when the joint's set-point was limited
(by 2 or 4), an END bit when braking towards a soft stage limit acted, so controllers stop
integrating as they do when the simulated drives saturate.

`stop_ramp` is the controlled stop: every set-point towards zero at its acceleration limit,
which reaches zero from Table I's top speed in 0.10 s, inside `stop_within_s`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from smp_flightsim.model.params import MechanicalParams
from smp_flightsim.model.plant import LimitFlag

_RATE_BITS = (LimitFlag.STAGE1_RATE, LimitFlag.STAGE2_RATE, LimitFlag.STAGE3_RATE, LimitFlag.WHEEL1_RATE, LimitFlag.WHEEL2_RATE, LimitFlag.WHEEL3_RATE)
_END_BITS = (LimitFlag.STAGE1_END, LimitFlag.STAGE2_END, LimitFlag.STAGE3_END)


class UnsafeCommand(RuntimeError):
    """A set-point that must not reach the drives (non-finite)."""


@dataclass(frozen=True)
class SafetyParams:
    """Limits and timings of the safety layer (SI)."""

    mechanical: MechanicalParams = field(default_factory=MechanicalParams)
    stage_margin_m: float = 0.010  # soft stage limits this far inside the hard ones
    watchdog_cycles: int = 3  # control cycles without valid feedback before a controlled stop
    stop_within_s: float = 0.5  # every actuator at zero within this after a stop begins

    def __post_init__(self) -> None:
        m = self.mechanical
        if not 0 <= self.stage_margin_m < 0.5 * (m.stage_max_m - m.stage_min_m):
            raise ValueError("stage_margin_m must be >= 0 and leave some stage travel")
        if self.watchdog_cycles < 1:
            raise ValueError("watchdog_cycles must be at least 1")
        if float(np.max(self.rate_limits() / self.accel_limits())) > self.stop_within_s:
            raise ValueError("the acceleration limits cannot stop the drives from top speed within stop_within_s")

    @property
    def soft_min_m(self) -> float:
        return self.mechanical.stage_min_m + self.stage_margin_m

    @property
    def soft_max_m(self) -> float:
        return self.mechanical.stage_max_m - self.stage_margin_m

    def rate_limits(self) -> np.ndarray:
        """Joint-rate limits (Table I): m/s x3, rad/s x3."""
        return self.mechanical.joint_rate_limits()

    def accel_limits(self) -> np.ndarray:
        """Joint acceleration limits: m/s^2 x3, rad/s^2 x3."""
        return self.mechanical.joint_accel_limits()


class SafetyLimiter:
    """Limits joint-rate set-points (see the module docstring); remembers the last one sent."""

    def __init__(self, params: SafetyParams, initial_rates: np.ndarray | None = None) -> None:
        self.params = params
        self._vmax = params.rate_limits()
        self._amax = params.accel_limits()
        self.last = np.zeros(6) if initial_rates is None else np.asarray(initial_rates, dtype=float).copy()

    def limit(self, q: np.ndarray, desired: np.ndarray, dt_s: float) -> tuple[np.ndarray, int]:
        """Safe set-points for the next `dt_s` given measured joints q (6,); (rates, LimitFlag bits)."""
        if not (np.all(np.isfinite(desired)) and np.all(np.isfinite(q))):
            raise UnsafeCommand("non-finite joint-rate set-point or measurement")
        p, flags = self.params, 0
        out = np.clip(desired, -self._vmax, self._vmax)
        for i in range(3):
            a = self._amax[i]
            up = _braking_speed(p.soft_max_m - q[i], a, dt_s)
            down = _braking_speed(q[i] - p.soft_min_m, a, dt_s)
            v = min(max(out[i], -down), up)
            if v != out[i]:
                out[i] = v
                flags |= _END_BITS[i]
        step = self._amax * dt_s
        out = np.clip(out, self.last - step, self.last + step)
        for i in range(6):
            if out[i] != desired[i] and not (i < 3 and flags & _END_BITS[i]):
                flags |= _RATE_BITS[i]
        self.last = out
        return out.copy(), flags

    def stop_ramp(self, dt_s: float) -> np.ndarray:
        """The next set-points of a controlled stop: each towards zero at its acceleration limit."""
        step = self._amax * dt_s
        self.last = np.sign(self.last) * np.maximum(np.abs(self.last) - step, 0.0)
        return self.last.copy()

    @property
    def stopped(self) -> bool:
        return not np.any(self.last)


def _braking_speed(distance_m: float, accel: float, dt_s: float) -> float:
    """Largest speed towards a limit `distance_m` away that can still stop before it, braking at
    `accel` after one more interval of `dt_s` at that speed (0 at or beyond the limit)."""
    if distance_m <= 0.0:
        return 0.0
    ad = accel * dt_s
    return -ad + math.sqrt(ad * ad + 2.0 * accel * distance_m)


class Watchdog:
    """Counts control cycles without valid feedback; `fired` after `cycles` in a row."""

    def __init__(self, cycles: int) -> None:
        self.cycles = cycles
        self.missed = 0

    def cycle(self, fresh: bool) -> bool:
        """Record one control cycle (whether valid feedback arrived in it); True once it fires."""
        self.missed = 0 if fresh else self.missed + 1
        return self.fired

    @property
    def fired(self) -> bool:
        return self.missed >= self.cycles
