"""What a pilot perceives of a motion: the vestibular models used to judge motion cueing.

Semicircular canals (angular velocity in, perceived angular velocity out), per body axis:
    omega_hat / omega = T_L T_A s^2 / ((1 + T_L s)(1 + T_S s)(1 + T_A s))
with T_L = 6.1 s (roll), 5.3 s (pitch), 10.2 s (yaw), T_S = 0.1 s and the adaptation T_A = 30 s.
Otoliths (specific force in, perceived specific force out), per axis:
    f_hat / f = K (1 + tau_A s) / ((1 + tau_L s)(1 + tau_S s))
with K = 0.4, tau_A = 13.2 s, tau_L = 5.33 s, tau_S = 0.66 s, which is Young & Meiry's
1.5 (s + 0.076) / ((s + 0.19)(s + 1.5)) written with time constants.

Sources: L. D. Reid and M. A. Nahon, "Flight simulation motion-base drive algorithms: part 1",
UTIAS Report 296 (1985), the canal and otolith models with these constants; L. R. Young and J. L.
Meiry, "A revised dynamic otolith model", Aerospace Medicine 39 (1968). The constants are
parameters (`CanalParams`, `OtolithParams`).

Both are linear and per axis, so the frame only has to be the head's (here the body frame of the
aircraft or the platform, the pilot's head aligned with it). Time is an argument: the models are
discretised by zero-order hold at the caller's step (`scipy.signal.cont2discrete`) and run over a
whole signal (`scipy.signal.lfilter`) from rest. scipy.signal is imported when a model runs, not
with this module: it takes about 0.5 s, which the viewer (it shows a report) should not pay at start.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CanalParams:
    """Semicircular-canal time constants (s): the long one per axis (roll, pitch, yaw), the short
    one and the adaptation."""

    t_long_s: tuple[float, float, float] = (6.1, 5.3, 10.2)
    t_short_s: float = 0.1
    t_adapt_s: float = 30.0

    def __post_init__(self) -> None:
        values = (*self.t_long_s, self.t_short_s, self.t_adapt_s)
        if len(self.t_long_s) != 3 or not all(v > 0 and math.isfinite(v) for v in values):
            raise ValueError("canal time constants must be positive: three long ones, the short one and the adaptation")

    def transfer(self, axis: int) -> tuple[np.ndarray, np.ndarray]:
        """(num, den) in powers of s, highest first, of the canal model about `axis` (0 roll, 1 pitch, 2 yaw)."""
        tl, ts, ta = self.t_long_s[axis], self.t_short_s, self.t_adapt_s
        den = np.polymul(np.polymul([tl, 1.0], [ts, 1.0]), [ta, 1.0])
        return np.array([tl * ta, 0.0, 0.0]), den


@dataclass(frozen=True)
class OtolithParams:
    """Otolith gain and time constants (s), the same on every axis."""

    gain: float = 0.4
    tau_lead_s: float = 13.2  # tau_A
    tau_long_s: float = 5.33  # tau_L
    tau_short_s: float = 0.66  # tau_S

    def __post_init__(self) -> None:
        if not all(v > 0 and math.isfinite(v) for v in (self.gain, self.tau_lead_s, self.tau_long_s, self.tau_short_s)):
            raise ValueError("otolith gain and time constants must be positive")

    def transfer(self) -> tuple[np.ndarray, np.ndarray]:
        """(num, den) in powers of s, highest first, of the otolith model."""
        return self.gain * np.array([self.tau_lead_s, 1.0]), np.polymul([self.tau_long_s, 1.0], [self.tau_short_s, 1.0])


def response(num: np.ndarray, den: np.ndarray, omega_rad_s: np.ndarray) -> np.ndarray:
    """The transfer function num(s) / den(s) at s = j omega (complex, one per frequency)."""
    s = 1j * np.asarray(omega_rad_s, dtype=np.float64)
    return np.polyval(num, s) / np.polyval(den, s)


def _discrete(num: np.ndarray, den: np.ndarray, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """(b, a) of num(s) / den(s) held over dt_s (zero-order hold), for `scipy.signal.lfilter`."""
    from scipy import signal

    bd, ad, _ = signal.cont2discrete((num, den), dt_s, method="zoh")
    return np.ravel(bd), ad


def _check(x: np.ndarray, dt_s: float, what: str) -> np.ndarray:
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] != 3 or not np.all(np.isfinite(x)):
        raise ValueError(f"{what} must be finite, shaped (n, 3)")
    if not (dt_s > 0 and math.isfinite(dt_s)):
        raise ValueError("the perception models need a positive step dt")
    return x


def perceived_rotation(omega_rad_s: np.ndarray, dt_s: float, params: CanalParams = CanalParams()) -> np.ndarray:
    """(n, 3) the perceived angular velocity (rad/s, body axes) of the angular velocity (n, 3)
    sampled every dt_s, from rest."""
    from scipy import signal

    w = _check(omega_rad_s, dt_s, "the angular velocity")
    return np.column_stack([signal.lfilter(*_discrete(*params.transfer(i), dt_s), w[:, i]) for i in range(3)])


def perceived_specific_force(force_m_s2: np.ndarray, dt_s: float, params: OtolithParams = OtolithParams()) -> np.ndarray:
    """(n, 3) the perceived specific force (m/s^2, head axes) of the specific force (n, 3) sampled
    every dt_s; the filter starts in the steady state of the first sample (the pilot has sat in
    it), so a constant 1 g is perceived as K g from the start."""
    from scipy import signal

    f = _check(force_m_s2, dt_s, "the specific force")
    b, a = _discrete(*params.transfer(), dt_s)
    zi = signal.lfilter_zi(b, a)
    return np.column_stack([signal.lfilter(b, a, f[:, i], zi=zi * f[0, i])[0] for i in range(3)])
