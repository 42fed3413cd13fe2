"""The cockpit tilted off the aircraft's attitude to present sustained specific force with gravity.

Frames as `washout`: base X forward, Y left, Z up; cockpit body forward-left-up. With the attitude
one to one (R_a, body -> base) the pilot on the platform feels h = R_a^T (a_p + g e_z), gravity
tilted with the aircraft plus the washout's translational acceleration a_p (base frame); the
aircraft's pilot feels f_a (the cue's specific force, body axes). A tilt is a rotation D of the
cockpit in its own body axes: the platform's attitude is R_p = R_a D, so its pilot feels
f_p = D^T h, and its body rate and acceleration are
    omega_p = D^T omega_a + omega_D,
    omega_p_dot = D^T omega_a_dot - omega_D x D^T omega_a + omega_D_dot,
with omega_D the tilt's own body rate (D_dot = D hat(omega_D)). The rotation cue is kept: the
cockpit turns as the aircraft does, seen from the tilted cockpit; omega_D is the tilt rate the
pilot may perceive as rotation (below the canals' threshold, about 3 deg/s, it is taken for
linear self-motion: Groen & Bles; docs/cueing.md).

`tilt_step` is the classical tilt coordination written for a platform that turns without limit
(`--cueing tilt`), one sample at a time (live) and over a recording (`tilt_rule`, the same steps):
D turns toward the least rotation that puts h along f_a (gravity where the aircraft's load points)
at most at `TiltParams.rate_rad_s` and `accel_rad_s2`; it cannot present the load's size (|f_a| beyond g), only its
direction. `perceptual` chooses D by optimisation on knots (starting from the rule's) and hands
them to `offset_on_grid`, which interpolates them with continuous rate and acceleration (scipy's
`RotationSpline`). `apply_tilt` gives the platform's motion from either.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation, RotationSpline

from aircraft.trajectory import continuous

FORCE_FLOOR_M_S2 = 2.0  # below this |f_a| (a push-over near zero g) the load has no direction to follow: the target is held


@dataclass(frozen=True)
class TiltParams:
    """The tilt rule's largest tilt rate (rad/s; default 3 deg/s, the tilt-perception threshold) and
    acceleration (rad/s^2; default 6 deg/s^2: full rate in 0.5 s; without a bound the rate's steps
    asked the wheels for impulses of acceleration, which the rotation stage then cut: measured on
    omct's 0.1 rad/s surge, a 0.23 deg cue gap)."""

    rate_rad_s: float = math.radians(3.0)
    accel_rad_s2: float = math.radians(6.0)

    def __post_init__(self) -> None:
        if not (0 < self.rate_rad_s < 10 and math.isfinite(self.rate_rad_s)):
            raise ValueError("the tilt rate must lie in (0, 10) rad/s")
        if not (0 < self.accel_rad_s2 < 100 and math.isfinite(self.accel_rad_s2)):
            raise ValueError("the tilt acceleration must lie in (0, 100) rad/s^2")


@dataclass(frozen=True)
class TiltOffset:
    """A tilt on a time grid: D (n, 4) as quaternions (w, x, y, z, cockpit body axes), its body
    rate omega_D (n, 3, rad/s) and the rate's derivative (n, 3, rad/s^2)."""

    quat: np.ndarray
    rate: np.ndarray
    accel: np.ndarray

    @property
    def angle_rad(self) -> np.ndarray:
        """(n,) the tilt's angle (rad, in [0, pi]): how far the cockpit is off the aircraft's attitude."""
        return 2.0 * np.arctan2(np.linalg.norm(self.quat[:, 1:4], axis=1), np.abs(self.quat[:, 0]))


def felt_one_to_one(quat: np.ndarray, accel_base_m_s2: np.ndarray, gravity_m_s2: np.ndarray) -> np.ndarray:
    """(n, 3) h = R_a^T (a_p + g e_z): what the pilot feels with the attitude one to one (quat (n, 4),
    body -> base) and the translation's acceleration (n, 3, base frame), gravity (n,) m/s^2."""
    lifted = np.asarray(accel_base_m_s2, dtype=np.float64).copy()
    lifted[:, 2] += gravity_m_s2
    return Rotation.from_quat(quat, scalar_first=True).inv().apply(lifted)


def least_rotation(a: np.ndarray, b: np.ndarray) -> Rotation:
    """The least rotations taking the directions a (n, 3) onto b (n, 3): about a x b by the angle
    between them (none where they are parallel; half a turn about an axis normal to a where they are
    opposite)."""
    a = a / np.linalg.norm(a, axis=1, keepdims=True)
    b = b / np.linalg.norm(b, axis=1, keepdims=True)
    axis = np.cross(a, b)
    s, c = np.linalg.norm(axis, axis=1), np.einsum("ij,ij->i", a, b)
    angle = np.arctan2(s, c)
    unit = np.zeros_like(axis)
    turning = s > 1e-12
    unit[turning] = axis[turning] / s[turning, None]
    opposite = ~turning & (c < 0.0)
    if np.any(opposite):
        other = np.where(np.abs(a[opposite, 0:1]) < 0.9, np.array([[1.0, 0.0, 0.0]]), np.array([[0.0, 1.0, 0.0]]))
        normal = np.cross(a[opposite], other)
        unit[opposite] = normal / np.linalg.norm(normal, axis=1, keepdims=True)
    return Rotation.from_rotvec(unit * angle[:, None])


@dataclass(frozen=True)
class TiltState:
    """The tilt rule between samples: the tilt D (4,) (w, x, y, z), its body rate (3,) (rad/s) over
    the last step, and the last direction of the aircraft's load strong enough to follow (None
    before the first)."""

    quat: np.ndarray
    rate: np.ndarray
    load: np.ndarray | None = None

    @staticmethod
    def level() -> TiltState:
        """No tilt, at rest."""
        return TiltState(np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3))


def tilt_target(felt: np.ndarray, aircraft_force: np.ndarray, load: np.ndarray | None) -> tuple[Rotation, np.ndarray | None]:
    """The tilt D that puts the one-to-one felt force h (3,) along the aircraft's load f_a (3,):
    D^T h parallel to f_a, the least such rotation (D takes f_a's direction onto h's); where |f_a|
    is below `FORCE_FLOOR_M_S2` the last stronger direction `load` is used (none yet: h's, no tilt).
    Also the load direction to carry on."""
    if float(np.linalg.norm(aircraft_force)) >= FORCE_FLOOR_M_S2:
        load = aircraft_force / np.linalg.norm(aircraft_force)
    toward = felt if load is None else load
    return least_rotation(toward[None, :], felt[None, :])[0], load


def tilt_step(state: TiltState, felt: np.ndarray, aircraft_force: np.ndarray, dt_s: float, params: TiltParams = TiltParams()
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, TiltState]:  # fmt: skip
    """One sample of the tilt rule: D steered from the state's toward its target (`tilt_target`,
    `steer`); D (4,), its body rate (3,), the rate's change over the step / dt (3,), and the next state."""
    target, load = tilt_target(felt, aircraft_force, state.load)
    q, rate, accel, nxt = steer(state, target, dt_s, params)
    return q, rate, accel, TiltState(nxt.quat, nxt.rate, load)


def steer(state: TiltState, target: Rotation, dt_s: float, params: TiltParams = TiltParams()
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray, TiltState]:  # fmt: skip
    """D turned from the state's toward `target` at a body rate that is at most the rate bound,
    changes by at most the acceleration bound per second, and is at most what stops on the target
    (sqrt(2 a |e|), |e| / dt); D (4,), that rate (3,), its change over the step / dt (3,), and the
    next state (the load carried)."""
    d = Rotation.from_quat(state.quat, scalar_first=True)
    e = (d.inv() * target).as_rotvec()
    gap = float(np.linalg.norm(e))
    a = params.accel_rad_s2
    wanted = np.zeros(3) if gap < 1e-12 else e / gap * min(params.rate_rad_s, math.sqrt(2.0 * a * gap), gap / dt_s)
    change = wanted - state.rate
    size = float(np.linalg.norm(change))
    if size > a * dt_s:
        change *= a * dt_s / size
    rate = state.rate + change
    q = (d * Rotation.from_rotvec(rate * dt_s)).as_quat(scalar_first=True)
    if float(q @ state.quat) < 0.0:
        q = -q
    return q, rate, change / dt_s, TiltState(q, rate, state.load)


def tilt_rule(felt: np.ndarray, aircraft_force: np.ndarray, dt_s: float, params: TiltParams = TiltParams()) -> TiltOffset:
    """The tilt rule over a recording (`tilt_step` on each sample from no tilt, at rest), the
    samples (n, 3) on a grid of step dt_s."""
    n = len(felt)
    quat, rate, accel = np.empty((n, 4)), np.empty((n, 3)), np.empty((n, 3))
    state = TiltState.level()
    for k in range(n):
        quat[k], rate[k], accel[k], state = tilt_step(state, felt[k], aircraft_force[k], dt_s, params)
    return TiltOffset(quat, rate, accel)


def offset_on_grid(knot_s: np.ndarray, knots: Rotation, t_s: np.ndarray) -> TiltOffset:
    """The tilt D given at the times knot_s interpolated at t_s (inside them) with continuous body
    rate and acceleration (`RotationSpline`: a cubic in the rotation vector between knots)."""
    if len(knot_s) == 1:
        n = len(t_s)
        return TiltOffset(np.tile(knots.as_quat(scalar_first=True).reshape(-1, 4)[0], (n, 1)), np.zeros((n, 3)), np.zeros((n, 3)))
    spline = RotationSpline(knot_s, knots)
    t = np.clip(t_s, knot_s[0], knot_s[-1])
    return TiltOffset(continuous(spline(t).as_quat(scalar_first=True)), spline(t, 1), spline(t, 2))


def apply_tilt(quat: np.ndarray, rate: np.ndarray, accel: np.ndarray, tilt: TiltOffset) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The platform's attitude (n, 4), body rate and acceleration (n, 3) with the aircraft's
    one-to-one quat, rate, accel tilted by D (module docstring); sign-continuous."""
    d = Rotation.from_quat(tilt.quat, scalar_first=True)
    a = Rotation.from_quat(quat, scalar_first=True)
    seen = d.inv().apply(rate)  # D^T omega_a
    q = continuous((a * d).as_quat(scalar_first=True))
    if float(q[0] @ quat[0]) < 0.0:
        q = -q
    return q, seen + tilt.rate, d.inv().apply(accel) - np.cross(tilt.rate, seen) + tilt.accel
