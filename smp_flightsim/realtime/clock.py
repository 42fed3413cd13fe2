"""The real-time loops' time: a clock is a parameter of every loop that keeps one (the rig link,
`live`), so that tests run the same loop on simulated time.

`RealtimeClock` keeps deadlines on the monotonic clock: it sleeps to 0.3 ms before each deadline and
spins the rest. Lateness (wake time minus deadline) is recorded every period (`LoopStats`); a
deadline is missed when a period starts a whole period late: `wait` then advances by the periods
it missed. `SteppedClock` is simulated time: every `wait` is one period, on time.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

_SPIN_NS = 300_000


@dataclass
class LoopStats:
    """Timing of the control periods."""

    period_ns: int
    lateness_ns: list[int] = field(default_factory=list)
    missed_deadlines: int = 0

    def summary(self) -> dict[str, Any]:
        late = np.asarray(self.lateness_ns, dtype=float) * 1e-6
        pct = (lambda p: float(np.percentile(late, p))) if late.size else (lambda p: math.nan)
        return {
            "periods": int(late.size),
            "jitter_p50_ms": pct(50),
            "jitter_p99_ms": pct(99),
            "jitter_max_ms": float(late.max()) if late.size else math.nan,
            "missed_deadlines": self.missed_deadlines,
        }


class Clock(Protocol):
    """The loop's time: `now_ns` (ns, any origin), `wait` for the next period (returns how many
    periods it advanced), and the timing it recorded."""

    stats: LoopStats

    def now_ns(self) -> int: ...

    def wait(self) -> int: ...


class RealtimeClock:
    """Deadlines every `period_ns` on the monotonic clock, from its creation."""

    def __init__(self, period_ns: int) -> None:
        self.period_ns = period_ns
        self.stats = LoopStats(period_ns)
        self.next_ns = time.monotonic_ns() + period_ns

    def now_ns(self) -> int:
        return time.monotonic_ns()

    def wait(self) -> int:
        """Sleep until the next deadline; the number of periods it advances (> 1 after a miss)."""
        while (left := self.next_ns - time.monotonic_ns()) > _SPIN_NS:
            time.sleep((left - _SPIN_NS) * 1e-9)
        while time.monotonic_ns() < self.next_ns:
            pass
        late = time.monotonic_ns() - self.next_ns
        self.stats.lateness_ns.append(late)
        periods = 1 + late // self.period_ns
        self.stats.missed_deadlines += periods - 1
        self.next_ns += periods * self.period_ns
        return periods


class SteppedClock:
    """Simulated time for `run_live`: `wait` advances one period at once (no real time passes)."""

    def __init__(self, period_ns: int) -> None:
        self.period_ns = period_ns
        self.next_ns = period_ns
        self.stats = LoopStats(period_ns)

    def now_ns(self) -> int:
        return self.next_ns - self.period_ns

    def wait(self) -> int:
        self.next_ns += self.period_ns
        self.stats.lateness_ns.append(0)
        return 1
