"""Where a flight meets the ground: a crash is not cued as flight.

From the aircraft's own ground state (JSBSim's, or a JSBSim CSV's; the properties in
docs/jsbsim.md, Ground contact): the height of its centre of gravity above the ground, whether its
landing gear has weight on it, whether any structural contact point (a wing tip, the tail; JSBSim's
`contact/unit[i]`, which a sound landing never loads) has, and its rate of descent. The first sample at which any of these holds is the impact:
- a structural contact point on the ground (the airframe struck it);
- weight on the gear while descending faster than `SINK_LIMIT_M_S`, the 10 ft/s limit descent
  velocity a landing gear is designed to absorb (14 CFR 23.473 and 25.473): beyond it the gear does
  not land the aircraft, it fails;
- the centre of gravity below the ground (the airframe is in it).
Landing within the limit and taxiing are not impacts. The product ends the cued flight at the
impact and says so (`Impact.sentence`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SINK_LIMIT_M_S = 3.048  # 10 ft/s (14 CFR 23.473(d), 25.473(a)(2): the limit descent velocity at the design landing weight)


@dataclass(frozen=True)
class Impact:
    """The impact: when (s, on the flight's time axis), which rule and the numbers."""

    at_s: float
    reason: str

    def sentence(self, duration_s: float) -> str:
        """The one line a user reads."""
        return f"the aircraft hit the ground at t = {self.at_s:.2f} s, {self.reason}: the cued flight ends there ({self.at_s:.2f} of {duration_s:g} s)"

    def as_dict(self) -> dict[str, float | str]:
        return {"at_s": self.at_s, "reason": self.reason}

    def summary(self, duration_s: float) -> dict[str, float | str]:
        """For a run's summary: `as_dict` and the sentence for a flight of duration_s."""
        return self.as_dict() | {"sentence": self.sentence(duration_s)}


def find_impact(time_s: np.ndarray, descent_m_s: np.ndarray, gear_on_ground: np.ndarray | None = None,
                structure_on_ground: np.ndarray | None = None, height_agl_m: np.ndarray | None = None,
                structure_names: tuple[str, ...] = ()) -> Impact | None:  # fmt: skip
    """The first impact (module docstring) over samples at time_s (n,): the rate of descent
    (n, m/s, down positive), and where known whether the gear (n, bool), any structural contact
    point (n, bool) is on the ground and the centre of gravity's height above it (n, m); None
    when the flight never meets the ground that way. `structure_names` name the contact points
    for the message when one of them is given per column (structure_on_ground (n, k))."""
    n = len(time_s)
    hits: list[tuple[int, str]] = []
    if structure_on_ground is not None:
        s = np.asarray(structure_on_ground, dtype=bool).reshape(n, -1)
        rows = np.flatnonzero(s.any(axis=1))
        if rows.size:
            k = int(rows[0])
            which = [structure_names[j] for j in np.flatnonzero(s[k])] if structure_names else []
            hits.append((k, "its airframe struck it" + (f" (JSBSim's {', '.join(which)})" if which else "") + f" descending at {descent_m_s[k]:.1f} m/s"))
    if gear_on_ground is not None:
        rows = np.flatnonzero(np.asarray(gear_on_ground, dtype=bool) & (np.asarray(descent_m_s) > SINK_LIMIT_M_S))
        if rows.size:
            k = int(rows[0])
            hits.append((k, f"on its gear descending at {descent_m_s[k]:.1f} m/s (a gear is designed to land at up to {SINK_LIMIT_M_S:.2f})"))
    if height_agl_m is not None:
        rows = np.flatnonzero(np.asarray(height_agl_m) < 0.0)
        if rows.size:
            k = int(rows[0])
            hits.append((k, f"its centre of gravity {-height_agl_m[k]:.1f} m below it descending at {descent_m_s[k]:.1f} m/s"))
    if not hits:
        return None
    k, why = min(hits, key=lambda h: h[0])  # the earliest; on one sample, the first rule listed
    return Impact(float(time_s[k]), why)
