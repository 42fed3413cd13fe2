"""The washout stage: aircraft motion -> the platform reference (pose, twist, twist rate).

Frames. Input: the aircraft's attitude (body -> NED rotation) and specific force in its own
conventions (NED world, forward-right-down body). Output: the platform's base frame, X forward
(along the aircraft's initial heading), Y left, Z up, with the cockpit's body frame
forward-left-up; that is the aircraft frames turned by 180 deg about the forward axis, F =
diag(1, -1, -1). Translation is about the platform's neutral point.

Rotation passes one to one, unscaled (the SMP turns without limit), as a rotation: the platform's
attitude is R_d = F Rz(psi_0)^T R_ac F (R_ac body -> NED, psi_0 the initial heading, with
`heading_offset`), a unit quaternion; its body rate and acceleration are the aircraft's turned by
F: omega_d = (p, -q, -r), omega_d_dot = (p_dot, -q_dot, -r_dot). Nothing is unwrapped and nothing is
singular: a loop or a roll through 180 deg passes as the aircraft flies it. (In ZYX Euler angles
R_d is (roll, pitch, yaw) = (phi, -theta, -(psi - psi_0)): right wing down is positive roll, nose
up negative pitch, nose right negative yaw.)

Translation uses the aircraft's inertial acceleration a = R f + g (specific force at the pilot
rotated to NED plus gravity), not the specific force: the cockpit's attitude already follows the
aircraft's, so gravity is already presented in the right body direction; feeding the specific
force would add a 1 g step to the heave channel. a is turned into the base frame, scaled per
axis, softly limited (tanh) to the lower of the acceleration limit and the velocity limit over the
filter's l1 velocity gain (so that no input can drive the velocity past its limit:
`velocity_gain`), passed through the classical high-pass
(`filters.translation_filter`) and integrated to position, then softly limited to the position box
(`limits.soft_limit`), so the output never has velocity or acceleration steps. With the
first-order stage the platform returns to neutral under sustained acceleration at the filter's
own slow rate, which is below what the high-pass passes: no false cue.

`Washout.run` is the one implementation: `step` runs it on one sample (streaming), `run_batch` on a
whole recording. Only the linear filter's state recursion loops over the samples; the input
and output stages are elementwise over all of them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

import numpy as np

from aircraft.trajectory import quaternions_from_matrices
from cueing.filters import DiscreteFilter, translation_filter
from cueing.limits import TranslationLimits, soft_clip, soft_limit
from smp_flightsim.files import Table, load_toml
from smp_flightsim.jit import kernel

_FLIP = np.array([1.0, -1.0, -1.0])  # NED / FRD -> X forward, Y left, Z up


@dataclass(frozen=True)
class WashoutParams:
    """Tuning of the translational channel. Defaults: classical washout values (Reid & Nahon;
    docs/model.md, Washout values and the FAA delay limit): omega_n = 2.5 rad/s, zeta = 1, a first-order stage at 0.25 rad/s, scale 0.6."""

    scale: tuple[float, float, float] = (0.6, 0.6, 0.6)
    omega_n_rad_s: float = 2.5
    zeta: float = 1.0
    omega_b_rad_s: float | None = 0.25
    heading_offset: bool = True

    def __post_init__(self) -> None:
        if len(self.scale) != 3 or not all(0 <= s <= 10 and math.isfinite(s) for s in self.scale):
            raise ValueError("washout scale must be three numbers in [0, 10]")
        if not (0 < self.omega_n_rad_s < 100 and 0 < self.zeta < 10):
            raise ValueError("washout omega_n must lie in (0, 100) rad/s and zeta in (0, 10)")
        if self.omega_b_rad_s is not None and not 0 < self.omega_b_rad_s < 100:
            raise ValueError("washout omega_b must lie in (0, 100) rad/s or be none")

    def slowest_decay_rad_s(self) -> float:
        """The slowest decay rate of the filter's poles: w_b, or the second-order pair's slower real part."""
        z, wn = self.zeta, self.omega_n_rad_s
        pair = wn * (z - math.sqrt(z * z - 1.0)) if z > 1.0 else wn * z
        return min(pair, self.omega_b_rad_s or math.inf)

    def designed_response(self, axis: int, omega_rad_s: float | np.ndarray) -> complex | np.ndarray:
        """The designed transfer function on `axis` at s = j w, scale HP(s): the aircraft's inertial
        acceleration in, the platform's out, for inputs small enough that no limit acts."""
        s = 1j * np.asarray(omega_rad_s, dtype=np.float64)
        h = self.scale[axis] * s**2 / (s**2 + 2.0 * self.zeta * self.omega_n_rad_s * s + self.omega_n_rad_s**2)
        return h * (s / (s + self.omega_b_rad_s) if self.omega_b_rad_s is not None else 1.0)


@dataclass(frozen=True)
class CueSample:
    """One sample of aircraft motion (SI, aircraft conventions)."""

    body_to_ned: np.ndarray  # (3, 3)
    specific_force_body_m_s2: np.ndarray  # (3,)
    gravity_m_s2: float
    body_rates_rad_s: np.ndarray  # (3,) p, q, r
    body_accel_rad_s2: np.ndarray  # (3,) p_dot, q_dot, r_dot


@dataclass(frozen=True)
class CueSeries:
    """n samples of aircraft motion, the fields of `CueSample` stacked along a first axis."""

    body_to_ned: np.ndarray  # (n, 3, 3)
    specific_force_body_m_s2: np.ndarray  # (n, 3)
    gravity_m_s2: np.ndarray  # (n,)
    body_rates_rad_s: np.ndarray  # (n, 3)
    body_accel_rad_s2: np.ndarray  # (n, 3)

    @staticmethod
    def of(samples: Sequence[CueSample]) -> CueSeries:
        """The samples stacked."""
        return CueSeries(*(np.array([getattr(s, f.name) for s in samples], dtype=np.float64) for f in fields(CueSeries)))

    def __len__(self) -> int:
        return len(self.gravity_m_s2)


@dataclass(frozen=True)
class PlatformSample:
    """The platform reference in the base frame: pose [P0 offset from neutral (m), quaternion
    (w, x, y, z), body -> base], twist [P0_dot (m/s), omega (rad/s, body)] and its derivative."""

    pose: np.ndarray  # (7,)
    rate: np.ndarray  # (6,)
    accel: np.ndarray  # (6,)


@kernel
def _filter_states(x0: np.ndarray, acc: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(n + 1, 3, order) the filter state of each axis before each of the n samples acc (n, 3):
    x_k+1 = A x_k + B u_k."""
    n, order = len(acc), len(b)
    x = np.empty((n + 1, 3, order))
    x[0] = x0
    for k in range(n):
        for i in range(3):
            for j in range(order):
                v = acc[k, i] * b[j]
                for m in range(order):
                    v += a[j, m] * x[k, i, m]
                x[k + 1, i, j] = v
    return x


def velocity_gain(f: DiscreteFilter, n_steps: int) -> float:
    """sum_k |g_k| of the filter's velocity response g to a unit input sample, over n_steps
    samples (s): the largest velocity (m/s) any input bounded by 1 m/s^2 can produce (the l1 norm
    bounds the output of a bounded input). Computed with the filter's own recursion."""
    impulse = np.zeros((n_steps, 3))
    impulse[0, 0] = 1.0
    x = _filter_states(np.zeros((3, f.order)), impulse, f.a, f.b)
    return float(np.sum(np.abs(x[:-1, 0] @ f.c[1] + impulse[:, 0] * f.d[1])))


@dataclass(frozen=True)
class WashoutState:
    filter_state: np.ndarray  # (3, order)
    yaw0_rad: float
    exceed_velocity: int = 0  # samples whose output velocity exceeded the limits
    exceed_acceleration: int = 0
    last_quat: np.ndarray | None = None  # the last output attitude (outputs stay sign-continuous)


@dataclass(frozen=True)
class WashoutResult:
    pose: np.ndarray  # (n, 7)
    rate: np.ndarray  # (n, 6)
    accel: np.ndarray  # (n, 6)
    final_state: WashoutState


def aircraft_to_platform_axes(v: np.ndarray) -> np.ndarray:
    """Vectors (..., 3) in the aircraft's forward-right-down body axes turned into the cockpit's
    forward-left-up ones (F, module docstring)."""
    return _FLIP * np.asarray(v, dtype=np.float64)


def heading_rad(body_to_ned: np.ndarray) -> float:
    """The heading (ZYX yaw, rad) of an aircraft attitude (3, 3); at +/-90 deg pitch, where yaw and
    roll are one angle, the heading the belly (nose up) or the back (nose down) faces."""
    r = body_to_ned
    if abs(r[2, 0]) < 1.0 - 1e-9:
        return math.atan2(r[1, 0], r[0, 0])
    ahead = r[:, 2] if r[2, 0] < 0 else -r[:, 2]
    return math.atan2(ahead[1], ahead[0])


def platform_quaternion(quat: np.ndarray, yaw0_rad: float) -> np.ndarray:
    """(n, 4) the platform's attitudes R_d = F Rz(psi_0)^T R_ac F of the aircraft's quaternions
    (n, 4) (w, x, y, z, body -> NED): with t = q_z(psi_0)* q_ac, conjugating by F (a half turn
    about x) keeps w and x and turns y and z over: q_d = (t_w, t_x, -t_y, -t_z). Sign-continuous
    when quat is."""
    c, s = math.cos(0.5 * yaw0_rad), math.sin(0.5 * yaw0_rad)  # q_z(psi_0)* = (c, 0, 0, -s)
    w, x, y, z = (np.asarray(quat, dtype=np.float64)[:, i] for i in range(4))
    return np.column_stack([c * w + s * z, c * x + s * y, -(c * y - s * x), -(c * z - s * w)])


def platform_attitude(body_to_ned: np.ndarray, yaw0_rad: float) -> np.ndarray:
    """(n, 4) the platform's attitude quaternions of the aircraft's (n, 3, 3) (`platform_quaternion`),
    sign-continuous (module docstring)."""
    return platform_quaternion(quaternions_from_matrices(body_to_ned), yaw0_rad)


@dataclass(frozen=True)
class Washout:
    """The washout for one sample period dt_s (stateless; state is passed explicitly)."""

    params: WashoutParams
    limits: TranslationLimits
    dt_s: float
    filt: DiscreteFilter = field(init=False)
    input_limit: np.ndarray = field(init=False)  # (3,) m/s^2, the soft clip of the filter's input

    def __post_init__(self) -> None:
        f = translation_filter(self.params.omega_n_rad_s, self.params.zeta, self.params.omega_b_rad_s, self.dt_s)
        object.__setattr__(self, "filt", f)
        slowest = self.params.slowest_decay_rad_s()
        gain = velocity_gain(f, int(math.ceil(40.0 / slowest / self.dt_s)))  # 40 time constants of the slowest pole
        limit = np.minimum(np.asarray(self.limits.acceleration_m_s2), np.asarray(self.limits.velocity_m_s) / gain)
        object.__setattr__(self, "input_limit", limit)

    def initial_state(self, first: CueSample) -> WashoutState:
        yaw0 = heading_rad(first.body_to_ned) if self.params.heading_offset else 0.0
        return WashoutState(np.zeros((3, self.filt.order)), yaw0)

    def _filter_input(self, s: CueSeries, yaw0: float) -> np.ndarray:
        """(n, 3) the inertial acceleration in the base frame, scaled and softly clipped."""
        gravity = np.zeros((len(s), 3))
        gravity[:, 2] = s.gravity_m_s2
        a_ned = (s.body_to_ned @ s.specific_force_body_m_s2[:, :, None])[:, :, 0] + gravity
        c, sn = math.cos(yaw0), math.sin(yaw0)
        a_heading = np.column_stack([c * a_ned[:, 0] + sn * a_ned[:, 1], -sn * a_ned[:, 0] + c * a_ned[:, 1], a_ned[:, 2]])
        return soft_clip(np.asarray(self.params.scale) * (_FLIP * a_heading), self.input_limit)

    def run(self, state: WashoutState, s: CueSeries) -> WashoutResult:
        """The platform reference for the samples s from `state`, and the state after them."""
        lim, f = self.limits, self.filt
        acc_in = self._filter_input(s, state.yaw0_rad)
        x = _filter_states(state.filter_state, acc_in, f.a, f.b)
        y = x[:-1] @ f.c.T + acc_in[:, :, None] * f.d  # (n, 3 axes, [pos, vel, acc])
        pos, vel, acc = soft_limit(y[:, :, 0], y[:, :, 1], y[:, :, 2], np.asarray(lim.position_m))
        quat = platform_attitude(s.body_to_ned, state.yaw0_rad)
        if state.last_quat is not None and float(quat[0] @ state.last_quat) < 0.0:
            quat = -quat
        pose = np.hstack([pos, quat])
        rate = np.hstack([vel, aircraft_to_platform_axes(s.body_rates_rad_s)])
        accel = np.hstack([acc, aircraft_to_platform_axes(s.body_accel_rad_s2)])
        ev = state.exceed_velocity + int(np.count_nonzero(np.any(np.abs(vel) > np.asarray(lim.velocity_m_s), axis=1)))
        ea = state.exceed_acceleration + int(np.count_nonzero(np.any(np.abs(acc) > np.asarray(lim.acceleration_m_s2), axis=1)))
        return WashoutResult(pose, rate, accel, WashoutState(x[-1], state.yaw0_rad, ev, ea, quat[-1].copy()))

    def step(self, state: WashoutState, s: CueSample) -> tuple[PlatformSample, WashoutState]:
        """One sample (streaming): the platform reference and the next state."""
        res = self.run(state, CueSeries.of([s]))
        return PlatformSample(res.pose[0], res.rate[0], res.accel[0]), res.final_state


def run_batch(washout: Washout, samples: CueSeries | Sequence[CueSample]) -> WashoutResult:
    """The washout over a whole recording, from its initial state."""
    series = samples if isinstance(samples, CueSeries) else CueSeries.of(samples)
    if not len(series):
        raise ValueError("no samples to wash out")
    first = CueSample(series.body_to_ned[0], series.specific_force_body_m_s2[0], float(series.gravity_m_s2[0]), series.body_rates_rad_s[0],
                      series.body_accel_rad_s2[0])  # fmt: skip
    return washout.run(washout.initial_state(first), series)


class WashoutFileError(ValueError):
    """A washout file that cannot be used; one line naming the file (and the line where known)."""


def washout_params_from_dict(d: Mapping[str, object] | Table, base: WashoutParams = WashoutParams()) -> WashoutParams:
    """Override `base` with the keys of a parsed file: scale = [x, y, z], omega_n_rad_s, zeta,
    omega_b_rad_s (0 or false: no first-order stage), heading_offset = true | false. The table's
    error naming an unknown key or a bad value (`WashoutParams` checks the ranges)."""
    t = Table.of(d).only("scale", "omega_n_rad_s", "zeta", "omega_b_rad_s", "heading_offset")
    changes: dict[str, object] = {}
    if "scale" in t:
        changes["scale"] = t.numbers("scale", 3)
    for key in ("omega_n_rad_s", "zeta"):
        if key in t:
            changes[key] = t.number(key)
    if "omega_b_rad_s" in t:
        changes["omega_b_rad_s"] = None if t.data["omega_b_rad_s"] in (0, False) else t.number("omega_b_rad_s")
    if "heading_offset" in t:
        changes["heading_offset"] = t.flag("heading_offset")
    return replace(base, **changes)  # type: ignore[arg-type]


def load_washout_params(path: str | Path, base: WashoutParams = WashoutParams()) -> WashoutParams:
    """A washout file (the keys of `washout_params_from_dict`) over `base`; `WashoutFileError`
    naming the file (and the line where known) on any problem."""
    return load_toml(Path(path), WashoutFileError, lambda t: washout_params_from_dict(t, base))
