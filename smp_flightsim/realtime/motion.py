"""Motion planning for the real-time loops: the minimum-jerk time law (the rig link's approach to
the start pose, `live`'s park and resume moves)."""

from __future__ import annotations


def minimum_jerk(duration_s: float, t_s: float) -> tuple[float, float, float]:
    """(s, s_dot, s_ddot) of the minimum-jerk law from 0 to 1 over duration_s (zero rate and
    acceleration at both ends; held at the ends outside it); peak s_dot 1.875 / duration_s."""
    tau = min(max(t_s / duration_s, 0.0), 1.0)
    s = tau**3 * (10 - 15 * tau + 6 * tau * tau)
    sd = 30 * tau**2 * (1 - tau) ** 2 / duration_s
    sdd = 60 * tau * (1 - tau) * (1 - 2 * tau) / duration_s**2
    return s, sd, sdd
