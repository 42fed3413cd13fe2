"""The translational washout filter per axis, designed and discretised with scipy.signal.

Acceleration in, platform position out: the classical high-pass (Reid & Nahon)
    HP(s) = s^2 / (s^2 + 2 zeta w s + w^2) * s / (s + w_b)        (the first-order stage optional)
followed by double integration, so position P(s) = HP(s) / s^2. Discretised by zero-order hold
on the input. The outputs at sample k: position and velocity, the continuous filter's at t_k, and
acceleration, the mean of its acceleration over the step the held input u_k drives,
(v_k+1 - v_k) / dt, so that the velocity output is exactly the sum of the acceleration output
(the instantaneous s^2 P at t_k, C A^2 x_k + C A B u_k, is not: it departed from the velocity's
differences by tens of percent on a fast onset).

The state-space form and the discretisation are `scipy.signal.tf2ss` and
`cont2discrete(..., method="zoh")` written out (the same operations, so the same numbers, tested):
importing scipy.signal costs about 0.7 s, most of a cold `launch.py fly`'s start.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm


@dataclass(frozen=True)
class DiscreteFilter:
    """x_k+1 = A x_k + B u_k, y_k = C x_k + D u_k with y = [position, velocity, acceleration]."""

    a: np.ndarray
    b: np.ndarray  # (n,)
    c: np.ndarray  # (3, n)
    d: np.ndarray  # (3,)

    @property
    def order(self) -> int:
        return self.a.shape[0]


def translation_filter(omega_n_rad_s: float, zeta: float, omega_b_rad_s: float | None, dt_s: float) -> DiscreteFilter:
    """Design and discretise P(s) (see module docstring) at step dt_s."""
    if not (omega_n_rad_s > 0 and zeta > 0 and dt_s > 0) or (omega_b_rad_s is not None and not omega_b_rad_s > 0):
        raise ValueError("washout filter needs omega_n > 0, zeta > 0, omega_b > 0 (or none) and dt > 0")
    den = np.array([1.0, 2 * zeta * omega_n_rad_s, omega_n_rad_s**2])
    num = np.array([1.0])
    if omega_b_rad_s is not None:
        den = np.polymul(den, [1.0, omega_b_rad_s])
        num = np.array([1.0, 0.0])
    a, b, c = controllable_form(num, den)
    if abs(c @ b) > 1e-12:
        raise AssertionError("position filter must have relative degree >= 2")
    ad, bd = zero_order_hold(a, b, dt_s)
    cv = c @ a
    c3 = np.vstack([c, cv, cv @ (ad - np.eye(len(ad))) / dt_s])
    d3 = np.array([0.0, 0.0, cv @ bd / dt_s])
    return DiscreteFilter(ad, bd, c3, d3)


def controllable_form(num: np.ndarray, den: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A, B, C of a strictly proper num(s) / den(s) with den[0] = 1, as `scipy.signal.tf2ss` builds
    them (controllable canonical form: the first row of A is -den[1:])."""
    k = len(den)
    if den[0] != 1.0 or len(num) >= k:
        raise ValueError("controllable_form needs a monic denominator of higher degree than the numerator")
    num = np.concatenate([np.zeros(k - len(num)), num])
    a = np.vstack([-den[1:], np.eye(k - 2, k - 1)])
    return a, np.eye(k - 1, 1)[:, 0], num[1:] - num[0] * den[1:]


def zero_order_hold(a: np.ndarray, b: np.ndarray, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """A_d, B_d of x' = A x + B u held over dt_s: expm(dt [[A, B], [0, 0]]), as
    `scipy.signal.cont2discrete(..., method="zoh")` computes them."""
    n = len(a)
    em = np.vstack([np.hstack([a, b[:, None]]), np.zeros((1, n + 1))])
    ms = expm(dt_s * em)[:n, :]
    return ms[:, :n], ms[:, n]
