"""The rotation stage: the aircraft's attitude one to one while the platform can follow it, and
otherwise the best attitude the platform can reach, with the cue gap between the two.

Frames and units: attitudes are unit quaternions (w, x, y, z), body -> base, in the platform's
frames (after the washout's frame change, `washout.platform_attitude`); body rates and their
derivatives about the body axes (rad/s, rad/s^2); Omega = R omega is the angular velocity in the
base frame, where the platform's drive capability is fixed for given stage positions.

The capability (`RotationCapability`, handed in: this module knows no platform) is a polytope of
base-frame angular velocities per sample: actuator rates u = A Omega - b (A (3, 3), b the rates the
translation already takes) within |u_i| <= rate_limit_i, and actuator rate changes within
|u_i(k) - u_i(k-1)| <= accel_limit_i dt. The stage uses (1 - margin) of both (`FeasibilityParams`),
leaving the rest to the controller's corrections.

Algorithm (`FeasibleRotation.run`, one compiled loop over the samples, streaming-safe):
1. **Locked**: while the aircraft's sample is inside the capability (its rate, its acceleration,
   and the change of actuator rates from the previous output) and its attitude is within
   `jump_angle_rad` of where the previous output's motion leads, the output is the aircraft's
   sample exactly: attitude, rate and acceleration. An attitude that steps (bad data, a
   simulator's reset or trim) unlocks the stage, which then goes after it within the limits.
2. **Tracking at the limits** otherwise: the reference (R_r, Omega_r) is a double integrator on
   SO(3) steered toward the aircraft along the rotation between them (the gap e, base frame,
   R_a = exp(e) R_r). Along the gap's axis n the gap obeys d(theta)/dt = n . (Omega_a - Omega_r)
   exactly, and the acceleration is chosen by the discrete-time minimum-time law of Zanasi, Guarino
   Lo Bianco & Tonielli, "Nonlinear filters for the generation of smooth trajectories", Automatica
   36 (2000) 439-448 (the sliding surface sigma of their Eq. 20, the trapezoidal update of their
   discrete model): bang-bang on the reference while far from the aircraft, and on the last steps
   relative to the aircraft, its acceleration fed forward; for a target moving at constant rate it
   brings gap and rate gap to zero together in the minimum number of steps, without overshoot.
   The acceleration is chosen at each sample for the step after it and reported with the sample,
   so the controller's feedforward is what the reference will do.
   The rate gap across the axis is cancelled (deadbeat) with what acceleration is left.
   Constraints are enforced in actuator space: the new rate is scaled radially into the rate box
   (the rotation axis is kept), the step toward it into the acceleration box, and the cross-axis
   correction shrunk until it fits both. The output rate is continuous (each step changes it by at
   most the acceleration bound) and the output never needs more than (1 - margin) of the limits.
3. **The way round**: the gap is measured the short way (<= 180 deg) or the long way, whichever is
   continuous with the last step, and switches to the short way when both can catch the aircraft
   and that one sooner by more than `switch_s` (`closing_time`: the time-optimal catch-up of a
   double integrator with rate and acceleration bounds, the aircraft holding its rate): while the
   aircraft turns faster than the platform can, the platform keeps turning its way (the rotation
   cue keeps its sense rather than meeting the aircraft head on, and the aircraft may lap it);
   once the aircraft slows, the platform takes the way that catches up first.
4. **Relock** when the gap is below `lock_angle_rad` and the step to the aircraft's rate is within
   the acceleration bound (the law lands on the aircraft up to the aircraft's own discretisation:
   JSBSim's rates and attitude disagree by a few ms), the aircraft's sample being feasible: the
   output is the aircraft's again, the attitude snapping by at most `lock_angle_rad`.

Why this is the best feasible reference: along a fixed axis (a roll, a loop) it is the
time-optimal solution of reaching the aircraft under the rate and acceleration bounds (Zanasi et
al.'s law is minimum-time for the double integrator; the rate bound only clips the cruise); for
general motion the axis of the gap turns and the law is near time-optimal (it re-plans every step).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from smp_flightsim.geometry import attitude as att
from smp_flightsim.geometry.linalg3 import solve3_into
from smp_flightsim.jit import kernel

_TWO_PI = 2.0 * math.pi
STATE_SIZE = 30


@dataclass(frozen=True)
class RotationCapability:
    """The platform's angular capability over n samples: actuator rates u = A Omega - b for the
    base-frame angular velocity Omega (rad/s): A `actuator_map` (n, 3, 3), b `actuator_offset`
    (n, 3) (actuator units/s); limits on |u| (`rate_limit`, (3,)) and on its rate of change
    (`accel_limit`, (3,), actuator units/s^2)."""

    actuator_map: np.ndarray
    actuator_offset: np.ndarray
    rate_limit: np.ndarray
    accel_limit: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.actuator_map)
        if self.actuator_map.shape != (n, 3, 3) or self.actuator_offset.shape != (n, 3):
            raise ValueError("RotationCapability: actuator_map must be (n, 3, 3) and actuator_offset (n, 3)")
        for name in ("rate_limit", "accel_limit"):
            v = np.asarray(getattr(self, name))
            if v.shape != (3,) or not np.all((v > 0) & np.isfinite(v)):
                raise ValueError(f"RotationCapability.{name} must be three positive numbers")
        if not (np.all(np.isfinite(self.actuator_map)) and np.all(np.isfinite(self.actuator_offset))):
            raise ValueError("RotationCapability: the actuator map is not finite (a pose outside the workspace?)")

    def __len__(self) -> int:
        return len(self.actuator_map)

    def window(self, start: int, stop: int) -> RotationCapability:
        """Samples start .. stop - 1."""
        return RotationCapability(self.actuator_map[start:stop], self.actuator_offset[start:stop], self.rate_limit, self.accel_limit)


@dataclass(frozen=True)
class FeasibilityParams:
    """The stage's tuning. `rate_margin` and `accel_margin`: shares of the actuator limits left to
    the controller (the reference uses the rest); `switch_s`: how much sooner the other way round
    must close the gap before the reference turns to it; `lock_angle_rad`, how near the aircraft
    the reference must come to be the aircraft's again (its rate must then be within one step's
    acceleration of the aircraft's); `jump_angle_rad`, how far the aircraft's attitude may lie
    from where the locked reference's motion leads in one step before the stage takes it for a
    step and unlocks (an aircraft's own motion lands well within 0.1 deg of it).

    The margins were measured on the SMP (`model.capability`) with DOB-SMC and I-SMC flying the
    fighter-roll, hard-loop, spin-entry and slow-roll maneuvers (uncertainty `none` seed 0, `rig`
    seeds 0-2): with 15 % / 25 % the controller's corrections still reached a wheel's rate limit
    on the spin entry without uncertainty (7 and 2 control steps with 25 % and 50 % acceleration
    margin); with 20 % / 40 % no limit acted in any of them and the attitude error stayed at or
    below 0.68 deg."""

    rate_margin: float = 0.2
    accel_margin: float = 0.4
    switch_s: float = 0.25
    lock_angle_rad: float = 5e-4
    jump_angle_rad: float = math.radians(2.0)

    def __post_init__(self) -> None:
        if not (0.0 <= self.rate_margin < 1.0 and 0.0 <= self.accel_margin < 1.0):
            raise ValueError("rotation margins must lie in [0, 1)")
        if not (self.switch_s >= 0.0 and self.lock_angle_rad > 0.0 and self.jump_angle_rad > self.lock_angle_rad):
            raise ValueError("rotation switch_s must be >= 0, lock_angle_rad positive and jump_angle_rad above it")

    def array(self) -> np.ndarray:
        return np.array([self.rate_margin, self.accel_margin, self.switch_s, self.lock_angle_rad, self.jump_angle_rad])


@dataclass(frozen=True)
class RotationState:
    """The stage's memory between samples (a plain array for the compiled loop; `STATE_SIZE`):
    [0:4] the last output attitude, [4:7] its base-frame rate, [7:10] its actuator rates,
    [10:13] the gap (base-frame rotation vector from the output to the aircraft, the way round in
    use), [13] locked (1/0), [14] started (1/0), [15:18] the base-frame acceleration chosen for the
    next step, [18:21] and [21:30] the last actuator offset b and map A (row-major)."""

    values: np.ndarray = field(default_factory=lambda: np.zeros(STATE_SIZE))


@dataclass(frozen=True)
class RotationResult:
    """The stage's output over n samples and its state after them.

    quat (n, 4), rate (n, 3), accel (n, 3): the platform's attitude reference (body rates);
    gap_rad (n,): the cue gap, the geodesic angle between the aircraft and the reference;
    locked (n,): the reference was the aircraft's sample; aircraft_feasible (n,): the aircraft's
    own motion was within the capability; axis_capability_rad_s (n, 3): the largest rate the platform has about
    each of the aircraft's body axes (the full limits, no margin), at the sample's stage state;
    demand (n, 2): the share of the actuators' rate limit (with the translation's) and of their
    acceleration limit that following the aircraft exactly would take (1 = all of it)."""

    quat: np.ndarray
    rate: np.ndarray
    accel: np.ndarray
    gap_rad: np.ndarray
    locked: np.ndarray
    aircraft_feasible: np.ndarray
    axis_capability_rad_s: np.ndarray
    demand: np.ndarray
    final_state: RotationState


@kernel
def closing_time(gap: float, rate: float, target_rate: float, rate_lo: float, rate_hi: float, accel_max: float) -> float:
    """The least time (s) for a double integrator at `rate` with rate_lo <= rate <= rate_hi and
    |accel| <= accel_max to reach a target `gap` ahead moving at `target_rate`, matching its rate
    (bang-cruise-bang); inf when the target's rate is outside (rate_lo, rate_hi) (it cannot be held)."""
    if not rate_lo < target_rate < rate_hi or accel_max <= 0.0:
        return math.inf
    y = -gap  # position relative to the target
    w = rate - target_rate
    if y == 0.0 and w == 0.0:
        return 0.0
    a = accel_max
    s = -1.0 if y + w * abs(w) / (2.0 * a) > 0.0 else 1.0  # direction of the final approach
    p = -s * y
    u0 = s * w
    cap = rate_hi - target_rate if s > 0.0 else target_rate - rate_lo  # speed toward the goal the bounds allow
    peak = math.sqrt(max(a * p + 0.5 * u0 * u0, 0.0))
    if peak <= cap:
        return (peak - u0) / a + peak / a
    d1 = (cap * cap - u0 * u0) / (2.0 * a) if u0 <= cap else (u0 * u0 - cap * cap) / (2.0 * a)
    return abs(cap - u0) / a + cap / a + max(p - d1 - cap * cap / (2.0 * a), 0.0) / cap


@kernel
def _minimum_time_sigma(e: float, e_dot: float, u_max: float, dt: float) -> float:
    """Zanasi et al. (2000), Eq. 20: the sliding variable sigma of a discrete double integrator's
    error e, e_dot (trapezoidal update over dt) under |u| <= u_max; u = -u_max sat(sigma) takes it
    to zero in the fewest steps (bang-bang while |sigma| >= 1, the last steps inside)."""
    tu = dt * u_max
    z = (e / dt + 0.5 * e_dot) / tu
    zd = e_dot / tu
    m = math.floor(0.5 * (1.0 + math.sqrt(1.0 + 8.0 * abs(z))))
    return zd + z / m + 0.5 * (m - 1.0) * (1.0 if z > 0 else (-1.0 if z < 0 else 0.0))


@kernel
def rate_along(a: np.ndarray, v: np.ndarray, limit: np.ndarray) -> float:
    """The largest s with |(A s v)_i| <= limit_i (inf when A v = 0)."""
    best = math.inf
    for i in range(3):
        d = abs(a[i, 0] * v[0] + a[i, 1] * v[1] + a[i, 2] * v[2])
        if d > 0.0:
            best = min(best, limit[i] / d)
    return best


@kernel
def rate_range(a: np.ndarray, b: np.ndarray, w: np.ndarray, v: np.ndarray, limit: np.ndarray) -> tuple[float, float]:
    """[lo, hi]: the rates s along the unit axis v that the angular velocity w_perp + s v allows
    within |(A (w_perp + s v) - b)_i| <= limit_i, w_perp the part of w across v (the rate the
    target has besides the axis, which the reference must keep too)."""
    along = w[0] * v[0] + w[1] * v[1] + w[2] * v[2]
    lo, hi = -math.inf, math.inf
    for i in range(3):
        d = a[i, 0] * v[0] + a[i, 1] * v[1] + a[i, 2] * v[2]
        c = a[i, 0] * (w[0] - along * v[0]) + a[i, 1] * (w[1] - along * v[1]) + a[i, 2] * (w[2] - along * v[2]) - b[i]
        if d > 0.0:
            lo, hi = max(lo, (-limit[i] - c) / d), min(hi, (limit[i] - c) / d)
        elif d < 0.0:
            lo, hi = max(lo, (limit[i] - c) / d), min(hi, (-limit[i] - c) / d)
    return lo, hi


@kernel
def _fit(u: np.ndarray, du: np.ndarray, vm: np.ndarray, dm: np.ndarray, extra: np.ndarray | None = None) -> float:
    """The largest s in [0, 1] with u + du + s extra (or u + s du without extra) inside both boxes
    |v| <= vm and |v - u| <= dm; 0 when the fixed part is already outside."""
    s = 1.0
    for i in range(3):
        lo, hi = max(-vm[i], u[i] - dm[i]), min(vm[i], u[i] + dm[i])
        base, d = (u[i] + du[i], extra[i]) if extra is not None else (u[i], du[i])
        if base < lo - 1e-12 or base > hi + 1e-12:
            return 0.0
        if d > 0.0:
            s = min(s, max(0.0, (hi - base) / d))
        elif d < 0.0:
            s = min(s, max(0.0, (lo - base) / d))
    return s


@kernel
def _scale_into(u: np.ndarray, limit: np.ndarray) -> None:
    """Scale u in place, keeping its direction, until |u_i| <= limit_i for every i."""
    s = 1.0
    for i in range(3):
        if abs(u[i]) > limit[i]:
            s = min(s, limit[i] / abs(u[i]))
    for i in range(3):
        u[i] *= s


@kernel
def _copy(src: np.ndarray, dst: np.ndarray) -> None:
    for i in range(len(src)):
        dst[i] = src[i]


@kernel
def _apply(a: np.ndarray, v: np.ndarray, out: np.ndarray) -> None:
    for i in range(3):
        out[i] = a[i, 0] * v[0] + a[i, 1] * v[1] + a[i, 2] * v[2]


@kernel
def _within(u: np.ndarray, limit: np.ndarray) -> bool:
    for i in range(3):
        if abs(u[i]) > limit[i]:
            return False
    return True


@kernel
def gap_into(q_ref: np.ndarray, q_target: np.ndarray, out: np.ndarray) -> float:
    """out = the base-frame rotation vector e with R_target = exp(e) R_ref, the short way; its angle."""
    rel = np.empty(4)
    att.conj_mul_into(q_ref, q_target, rel)
    body = np.empty(3)
    theta = att.log_into(rel, body)
    att.rotate_into(q_ref, body, out)
    return theta


@kernel
def _choose_way(sq: np.ndarray, sw: np.ndarray, q: np.ndarray, tw: np.ndarray, a: np.ndarray, b: np.ndarray, vm: np.ndarray, am: np.ndarray,
                switch_s: float, sgap: np.ndarray) -> float:  # fmt: skip
    """The gap from the reference (sq, base rate sw) to the aircraft (q, tw) into sgap, the way round
    continuous with the last one (sgap on entry) or the short way when that catches up first;
    returns the geodesic angle."""
    ways, n, times = np.empty((2, 3)), np.empty(3), np.zeros(2)  # [the short way, the long way]
    theta = gap_into(sq, q, ways[0])
    dist = np.zeros(2)
    for i in range(3):
        ways[1, i] = ways[0, i] * (theta - _TWO_PI) / theta if theta > 1e-12 else ways[0, i]
        for j in range(2):
            dist[j] += (ways[j, i] - sgap[i]) ** 2
    for j in range(2):
        size = math.sqrt(ways[j, 0] ** 2 + ways[j, 1] ** 2 + ways[j, 2] ** 2)
        if size > 1e-12:
            for i in range(3):
                n[i] = ways[j, i] / size
            lo, hi = rate_range(a, b, tw, n, vm)
            times[j] = closing_time(size, n[0] * sw[0] + n[1] * sw[1] + n[2] * sw[2], n[0] * tw[0] + n[1] * tw[1] + n[2] * tw[2], lo, hi,
                                    rate_along(a, n, am))  # fmt: skip
    cont = 0 if dist[0] <= dist[1] else 1
    # switch only to the short way, and only when the continuous way catches up too: while the
    # aircraft outruns the platform the continuous way's time is infinite and the platform keeps
    # turning the aircraft's way (the other way would meet it head on, against its rotation)
    use = 0 if cont == 1 and times[1] < math.inf and times[0] + switch_s < times[1] else cont
    for i in range(3):
        sgap[i] = ways[use, i]
    return theta


@kernel
def _law(sw: np.ndarray, su: np.ndarray, tw: np.ndarray, ta: np.ndarray, sgap: np.ndarray, a_next: np.ndarray, b_next: np.ndarray,
         vm: np.ndarray, am: np.ndarray, dt: float, acc: np.ndarray) -> None:  # fmt: skip
    """acc = the base-frame acceleration over the next step of a reference at rate sw (actuator
    rates su) chasing the aircraft (rate tw, acceleration ta) across the gap sgap: the minimum-time
    law along the gap, the rate gap across it cancelled with what is left, within the rate and
    acceleration boxes of the capability a_next, b_next at the next sample."""
    n, rel, u1, d2, tmp = np.empty(3), np.empty(3), np.empty(3), np.empty(3), np.empty(3)
    for i in range(3):
        rel[i] = sw[i] - tw[i]  # the reference's rate relative to the aircraft's
    theta = math.sqrt(sgap[0] ** 2 + sgap[1] ** 2 + sgap[2] ** 2)
    if theta > 1e-12:
        for i in range(3):
            n[i] = sgap[i] / theta
    else:
        size = math.sqrt(rel[0] ** 2 + rel[1] ** 2 + rel[2] ** 2)
        for i in range(3):
            n[i] = -rel[i] / size if size > 0.0 else (1.0 if i == 0 else 0.0)
    e_dot = n[0] * rel[0] + n[1] * rel[1] + n[2] * rel[2]
    u_max = rate_along(a_next, n, am)
    sigma = _minimum_time_sigma(-theta, e_dot, u_max, dt)
    ff_n = n[0] * ta[0] + n[1] * ta[1] + n[2] * ta[2]
    # far from the aircraft bang-bang on the reference itself (the aircraft's acceleration would
    # only slow the chase); on the last steps relative to the aircraft, its acceleration fed forward
    acc_n = -u_max * (1.0 if sigma > 0 else -1.0) if abs(sigma) >= 1.0 else ff_n - u_max * sigma
    # along the axis: radially into the rate box, the step into the acceleration box
    for i in range(3):
        tmp[i] = sw[i] + dt * acc_n * n[i]
    _apply(a_next, tmp, u1)
    for i in range(3):
        u1[i] -= b_next[i]
    _scale_into(u1, vm)
    s2 = 1.0
    for i in range(3):
        if abs(u1[i] - su[i]) > am[i] * dt:
            s2 = min(s2, am[i] * dt / abs(u1[i] - su[i]))
    for i in range(3):
        u1[i] = s2 * (u1[i] - su[i])  # the step along the axis
    # across the axis: cancel the rate gap with what is left of both boxes
    for i in range(3):
        tmp[i] = dt * (ta[i] - ff_n * n[i]) - (rel[i] - e_dot * n[i])
    _apply(a_next, tmp, d2)
    s3 = _fit(su, u1, vm, am * dt, d2)
    for i in range(3):
        tmp[i] = su[i] + u1[i] + s3 * d2[i] + b_next[i]
    solve3_into(a_next, tmp, u1)
    for i in range(3):
        acc[i] = (u1[i] - sw[i]) / dt


@kernel
def _hold(sw: np.ndarray, su: np.ndarray, ta: np.ndarray, a_next: np.ndarray, b_next: np.ndarray, vm: np.ndarray, am: np.ndarray,
          dt: float, acc: np.ndarray) -> None:  # fmt: skip
    """acc = the aircraft's acceleration ta for a reference locked on it (rate sw, actuator rates
    su), cut to keep the next rate within the boxes: where the reference goes should the aircraft
    leave the capability at the next sample."""
    tmp, d = np.empty(3), np.empty(3)
    for i in range(3):
        tmp[i] = sw[i] + dt * ta[i]
    _apply(a_next, tmp, d)
    for i in range(3):
        d[i] -= b_next[i] + su[i]
    s = _fit(su, d, vm, am * dt)
    for i in range(3):
        tmp[i] = su[i] + s * d[i] + b_next[i]
    solve3_into(a_next, tmp, d)
    for i in range(3):
        acc[i] = (d[i] - sw[i]) / dt


@kernel
def _run(
    qa: np.ndarray, wa: np.ndarray, aa: np.ndarray, amap: np.ndarray, boff: np.ndarray, vlim: np.ndarray, alim: np.ndarray, dt: float,
    prm: np.ndarray, st: np.ndarray, oq: np.ndarray, ow: np.ndarray, oa: np.ndarray, gap: np.ndarray, locked: np.ndarray,
    feasible: np.ndarray, axis_cap: np.ndarray, demand: np.ndarray,
) -> None:
    """The stage over the samples (module docstring); st (`STATE_SIZE`,) is read and updated.

    Per sample k: the reference moves from k-1 with the acceleration chosen there (trapezoidal
    rate, Zanasi et al.'s discrete model); it is the aircraft's sample instead when that is within
    the capability and the reference was locked or has reached it; then the acceleration over
    [k, k+1] is chosen (`_hold` when locked, `_law` otherwise) and reported with the sample, so
    the controller's feedforward is the acceleration the reference will have."""
    vm = (1.0 - prm[0]) * vlim
    am = (1.0 - prm[1]) * alim
    switch_s, lock_angle, jump_angle = prm[2], prm[3], prm[4]
    tw, ta, ua, tmp, new_rate, mid, body = np.empty(3), np.empty(3), np.empty(3), np.empty(3), np.empty(3), np.empty(3), np.empty(3)
    new_q, r = np.empty(4), np.empty((3, 3))
    sq, sw, su, sgap, sacc, sb, sa = st[0:4], st[4:7], st[7:10], st[10:13], st[15:18], st[18:21], st[21:30]  # sa: A row-major
    b_next, a_next = np.empty(3), np.empty((3, 3))
    for k in range(len(qa)):
        a, b, q = amap[k], boff[k], qa[k]
        att.rotate_into(q, wa[k], tw)
        att.rotate_into(q, aa[k], ta)
        for i in range(3):
            ua[i] = a[i, 0] * tw[0] + a[i, 1] * tw[1] + a[i, 2] * tw[2] - b[i]
        _apply(a, ta, tmp)
        ok = _within(ua, vm) and _within(tmp, am)
        demand[k, 0] = 0.0
        demand[k, 1] = 0.0
        for i in range(3):
            demand[k, 0] = max(demand[k, 0], abs(ua[i]) / vlim[i])
            demand[k, 1] = max(demand[k, 1], abs(tmp[i]) / alim[i])
        att.matrix_into(q, r)
        for i in range(3):
            axis_cap[k, i] = rate_along(a, r[:, i], vlim)
        # the reference at k
        if st[14] == 0.0:  # the first sample: on the aircraft, at the nearest feasible rate
            st[14] = 1.0
            _copy(b, sb)
            _copy(a.ravel(), sa)
            lock = ok
            _copy(q, sq)
            _copy(ua, su)
            _scale_into(su, vm)
            for i in range(3):
                tmp[i] = su[i] + b[i]
            solve3_into(a, tmp, sw)
            sgap[0] = sgap[1] = sgap[2] = 0.0
        else:
            for i in range(3):
                new_rate[i] = sw[i] + dt * sacc[i]
                mid[i] = 0.5 * dt * (sw[i] + new_rate[i])
            att.rotate_inv_into(sq, mid, body)
            att.step_into(sq, body, new_q)
            lock = ok
            for i in range(3):
                if abs(ua[i] - su[i]) > am[i] * dt:
                    lock = False
            if lock and st[13] == 0.0:  # relock only on reaching the aircraft (its rate within one step's acceleration)
                lock = att.geodesic(new_q, q) < lock_angle
            elif lock and att.geodesic(new_q, q) > jump_angle:  # the aircraft's attitude stepped (bad data, a reset): go after it within the limits
                lock = False
            if not lock:
                _copy(new_q, sq)
                _copy(new_rate, sw)
                _apply(a, sw, su)
                for i in range(3):
                    su[i] -= b[i]
        if lock:
            _copy(q, sq)
            _copy(tw, sw)
            _copy(ua, su)
            sgap[0] = sgap[1] = sgap[2] = 0.0
        st[13] = 1.0 if lock else 0.0
        for i in range(3):  # the capability extrapolated to k+1, for the acceleration chosen now
            b_next[i] = 2.0 * b[i] - sb[i]
            for j in range(3):
                a_next[i, j] = 2.0 * a[i, j] - sa[3 * i + j]
        _copy(b, sb)
        _copy(a.ravel(), sa)
        locked[k] = lock
        feasible[k] = ok
        if k > 0 and oq[k - 1, 0] * sq[0] + oq[k - 1, 1] * sq[1] + oq[k - 1, 2] * sq[2] + oq[k - 1, 3] * sq[3] < 0.0:
            for i in range(4):
                sq[i] = -sq[i]
        _copy(sq, oq[k])
        if lock:
            _copy(wa[k], ow[k])
            _copy(aa[k], oa[k])
            _hold(sw, su, ta, a_next, b_next, vm, am, dt, sacc)
            gap[k] = 0.0
        else:
            att.rotate_inv_into(sq, sw, ow[k])
            gap[k] = _choose_way(sq, sw, q, tw, a, b, vm, am, switch_s, sgap)
            _law(sw, su, tw, ta, sgap, a_next, b_next, vm, am, dt, sacc)
            att.rotate_inv_into(sq, sacc, oa[k])


class FeasibleRotation:
    """The stage for one sample period dt_s (stateless; the state is passed explicitly)."""

    def __init__(self, params: FeasibilityParams, dt_s: float) -> None:
        if not (dt_s > 0 and math.isfinite(dt_s)):
            raise ValueError("the rotation stage's dt must be positive")
        self.params, self.dt_s = params, dt_s
        self._prm = params.array()

    def run(self, state: RotationState, quat: np.ndarray, rate: np.ndarray, accel: np.ndarray, capability: RotationCapability) -> RotationResult:
        """The reference for the aircraft's samples quat (n, 4), body rates (n, 3) and body
        accelerations (n, 3) from `state`, under `capability` (n samples)."""
        n = len(quat)
        if len(capability) != n or rate.shape != (n, 3) or accel.shape != (n, 3) or quat.shape != (n, 4):
            raise ValueError("the rotation stage needs as many capability samples as attitude samples, (n, 4), (n, 3), (n, 3)")
        if not (np.all(np.isfinite(quat)) and np.all(np.isfinite(rate)) and np.all(np.isfinite(accel))):
            raise ValueError("the aircraft's attitude, rates or accelerations are not finite")
        st = state.values.copy()
        c = np.ascontiguousarray
        out = (np.empty((n, 4)), np.empty((n, 3)), np.empty((n, 3)), np.empty(n), np.empty(n, dtype=np.bool_), np.empty(n, dtype=np.bool_),
               np.empty((n, 3)), np.empty((n, 2)))  # fmt: skip
        _run(c(quat, dtype=np.float64), c(rate, dtype=np.float64), c(accel, dtype=np.float64), c(capability.actuator_map, dtype=np.float64),
             c(capability.actuator_offset, dtype=np.float64), c(capability.rate_limit, dtype=np.float64),
             c(capability.accel_limit, dtype=np.float64), self.dt_s, self._prm, st, *out)  # fmt: skip
        return RotationResult(*out, RotationState(st))

    def step(self, state: RotationState, quat: np.ndarray, rate: np.ndarray, accel: np.ndarray,
             capability: RotationCapability) -> tuple[RotationResult, RotationState]:  # fmt: skip
        """One sample (streaming): `run` on arrays of one."""
        res = self.run(state, quat[None, :], rate[None, :], accel[None, :], capability)
        return res, res.final_state
