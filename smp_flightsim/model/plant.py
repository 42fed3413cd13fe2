"""The simulated rig: dynamics, kinematics, uncertainties, actuator limits and sensors in one
compiled fixed-step integrator.

Model (NOTES.md 1, consistent with the observer of Eq. 3 and the controllers of Eqs. 5-6):

    M_A(x) v_dot = u - f(x, x_dot) - gravity(x) - Delta_D
    q_dot        = sat(J(q)^-1 v)            (Table I rate limits, stages stop at their ends)
    x_dot        = J(q) q_dot + Delta_K

v is the cockpit velocity the drives impose (what the encoders imply), x_dot the true one; the
difference is slip. The mass properties and centre of mass in `f` and `gravity` are the true
ones (with `InertiaMismatch` and `EccentricMass`); Delta_D here is the explicit step and friction.

Integration: classical Runge-Kutta 4 at a fixed step h (default 1 ms), u held over the control
interval (zero-order hold). Rate saturation acts inside every stage, so positions never move
faster than the limits; after each step the stages are clamped to [q_min, q_max] and v is
projected onto the saturated joint rates (v = J sat(J^-1 v)), so v cannot wind up beyond what the
drives deliver. Every limit hit is flagged (`LimitFlag`) and counted per plant step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntFlag
from typing import NamedTuple

import numpy as np

from smp_flightsim.model import uncertainty as unc_mod
from smp_flightsim.model.dynamics import Inertia, coriolis_into, gravity_vector_into, inertia
from smp_flightsim.model.kinematics import (
    BoundKernel,
    Geometry,
    attitude_trig_into,
    JacobianParts,
    body_rates,
    body_rates_into,
    cockpit_position,
    compiled_entry,
    geometry,
    inplace,
    jacobian_parts,
    jacobian_parts_into,
    joint_rates,
    joint_rates_into,
    pose_rates_into,
    solve3_into,
    stage_positions,
)
from smp_flightsim.model.params import MechanicalParams
from smp_flightsim.model.sensors import SensorKernel, SensorParams, assemble_measurement, quantise, quantise_into, sensor_kernel
from smp_flightsim.model.uncertainty import Uncertainty, UncertaintyKernel


class LimitFlag(IntFlag):
    """Bits of the run log's `limit_flags`: which limit acted during the control interval."""

    STAGE1_RATE = 1 << 0
    STAGE2_RATE = 1 << 1
    STAGE3_RATE = 1 << 2
    WHEEL1_RATE = 1 << 3
    WHEEL2_RATE = 1 << 4
    WHEEL3_RATE = 1 << 5
    STAGE1_END = 1 << 6
    STAGE2_END = 1 << 7
    STAGE3_END = 1 << 8


N_LIMIT_BITS = len(LimitFlag)


def describe_flags(mask: int) -> list[str]:
    """Names of the bits set in a `limit_flags` value."""
    return [f.name for f in LimitFlag if mask & f]  # type: ignore[misc]


@dataclass(frozen=True)
class PlantParams:
    """Everything that defines the simulated rig."""

    mechanical: MechanicalParams = field(default_factory=MechanicalParams)
    uncertainty: Uncertainty = field(default_factory=Uncertainty)
    sensors: SensorParams = field(default_factory=SensorParams)
    plant_rate_hz: float = 1000.0

    def __post_init__(self) -> None:
        if not (self.plant_rate_hz > 0 and math.isfinite(self.plant_rate_hz)):
            raise ValueError("plant_rate_hz must be positive")


@dataclass(frozen=True)
class InitialState:
    """Initial pose x (m, rad) and rate x_dot (m/s, rad/s); the stages follow by inverse kinematics,
    the wheel angles start at 0. `pose=None` is the neutral pose (all stages at mid-travel)."""

    pose: tuple[float, ...] | None = None
    rate: tuple[float, ...] = (0.0,) * 6


def neutral_pose(mech: MechanicalParams) -> np.ndarray:
    """The pose with all three stages at mid-travel and zero attitude."""
    qm = 0.5 * (mech.stage_min_m + mech.stage_max_m)
    p0 = cockpit_position(geometry(mech), np.array([qm, qm, qm]))
    return np.array([p0[0], p0[1], p0[2], 0.0, 0.0, 0.0])


class PlantKernel(NamedTuple):
    geo: Geometry
    nominal: Inertia
    rate_limit: np.ndarray  # (6,)
    stage_min: float
    stage_max: float
    motor_factor: np.ndarray  # (6,) Eq. (13), motor rad/s per joint unit/s


class PlantBuffers(NamedTuple):
    """The plant's whole mutable state, in place (one allocation per run)."""

    step: np.ndarray  # (1,) int64, plant steps taken
    x: np.ndarray  # true pose
    v: np.ndarray  # drive-imposed velocity
    q: np.ndarray  # joints
    qd: np.ndarray  # joint rates (after saturation)
    xd: np.ndarray  # true pose rate
    dk: np.ndarray  # true Delta_K
    ou: np.ndarray  # random-slip state
    flag_count: np.ndarray  # (N_LIMIT_BITS,) int64, plant steps each limit acted
    enc_prev: np.ndarray  # last raw encoder reading
    enc_pos: np.ndarray  # filtered encoder position
    enc_vel: np.ndarray  # filtered encoder rate
    imu: np.ndarray  # filtered AHRS [phi, theta, psi, p, q, r]
    imu_bias: np.ndarray


@inplace
def _saturate(pk: PlantKernel, q: np.ndarray, qd: np.ndarray) -> int:
    """Clip qd in place to the rate limits and stop stages at their ends; the bits that acted."""
    mask = 0
    for i in range(6):
        lim = pk.rate_limit[i]
        if qd[i] > lim:
            qd[i] = lim
            mask |= 1 << i
        elif qd[i] < -lim:
            qd[i] = -lim
            mask |= 1 << i
    for i in range(3):
        if (q[i] <= pk.stage_min and qd[i] < 0.0) or (q[i] >= pk.stage_max and qd[i] > 0.0):
            qd[i] = 0.0
            mask |= 1 << (6 + i)
    return mask


class PlantWork(NamedTuple):
    """Scratch of the compiled step, allocated once per plant so that a step allocates nothing."""

    parts: JacobianParts
    p0: np.ndarray  # (3,) P0(q)
    jac: np.ndarray  # (3, 3, 3) position-Jacobian scratch
    rot: np.ndarray  # (3, 3) R(x)
    trig: np.ndarray  # (2, 3) sin, cos of the attitude of the state being evaluated
    inertia: np.ndarray  # (3, 3) rotational block of M_A
    stage: np.ndarray  # (3, 6) x, v, q at an RK4 stage
    k: np.ndarray  # (4, 4, 6) per RK4 stage: x_dot, v_dot, q_dot, Delta_K
    forces: np.ndarray  # (3, 6) f, gravity, Delta_D
    raw: np.ndarray  # (6,) AHRS sample
    enc: np.ndarray  # (6,) encoder reading


def new_work() -> PlantWork:
    """Uninitialised scratch for one plant."""
    e = np.empty
    parts = JacobianParts(*e((7, 3, 3)))
    return PlantWork(parts, e(3), e((3, 3, 3)), e((3, 3)), e((2, 3)), e((3, 3)), e((3, 6)), e((4, 4, 6)), e((3, 6)), e(6), e(6))


@inplace
def _derivative(
    pk: PlantKernel,
    uk: UncertaintyKernel,
    w: PlantWork,
    t: float,
    x: np.ndarray,
    v: np.ndarray,
    q: np.ndarray,
    u: np.ndarray,
    ou: np.ndarray,
    out: np.ndarray,
    parts_current: bool,
) -> None:
    """out (4, 6) = x_dot, v_dot, q_dot (saturated) and Delta_K at time t (s) in state (x, v, q)
    under u. `parts_current`: w.trig and w.parts already hold the attitude's sines and cosines and
    J at this q and attitude."""
    xd, vd, qd, dk = out[0], out[1], out[2], out[3]
    parts, sc = w.parts, w.trig
    if not parts_current:
        attitude_trig_into(x, sc)
        jacobian_parts_into(pk.geo, q, sc, parts, w.p0, w.jac)
    joint_rates_into(parts, v, qd)
    _saturate(pk, q, qd)
    unc_mod.kinematic_into(uk, t, sc, qd, parts, ou, dk, w.rot)
    pose_rates_into(parts, qd, xd)
    for i in range(6):
        xd[i] += dk[i]
    b = unc_mod.true_inertia(uk, pk.nominal, t)
    rhs, grav, dd = w.forces[0], w.forces[1], w.forces[2]
    st, ct = sc[0, 1], sc[1, 1]
    coriolis_into(b, st, ct, xd, rhs)
    gravity_vector_into(b, sc[0, 0], sc[1, 0], st, ct, uk.com_offset if unc_mod.com_offset_on(uk, t) else uk.no_com_offset, grav)
    unc_mod.dynamic_into(uk, t, xd, dd)
    for i in range(6):
        rhs[i] = u[i] - rhs[i] - grav[i] - dd[i]
    for i in range(3):
        vd[i] = rhs[i] / b.mass
    ir = w.inertia
    ir[:, :] = 0.0
    ir[0, 0] = b.axial
    ir[1, 1] = b.transverse
    ir[0, 2] = ir[2, 0] = -b.axial * st
    ir[2, 2] = b.axial * st * st + b.transverse * ct * ct
    solve3_into(ir, rhs[3:6], vd[3:6])


@inplace
def _stage(w: PlantWork, x: np.ndarray, v: np.ndarray, q: np.ndarray, k: np.ndarray, a: float) -> None:
    """The RK4 stage state (x, v, q) + a k into w.stage."""
    xs, vs, qs = w.stage[0], w.stage[1], w.stage[2]
    for i in range(6):
        xs[i] = x[i] + a * k[0, i]
        vs[i] = v[i] + a * k[1, i]
        qs[i] = q[i] + a * k[2, i]


@inplace
def advance(
    pk: PlantKernel,
    uk: UncertaintyKernel,
    sk: SensorKernel,
    b: PlantBuffers,
    w: PlantWork,
    u: np.ndarray,
    h: float,
    n_steps: int,
    noise: np.ndarray,
    ou_row: int,
    imu_row: int,
) -> int:
    """Integrate n_steps plant steps of h seconds with u held; returns the OR of the limit bits.

    noise (rows, 6) holds standard normal draws of the caller's seeded generator: the random slip
    uses rows ou_row .. ou_row + n_steps - 1 (ou_row < 0: the slip has no random part), the AHRS
    one row per sample from imu_row on.
    """
    mask_all = 0
    ou_a = np.exp(-h / uk.ou_tau_s)
    ou_b = np.sqrt(1.0 - ou_a * ou_a)
    x, v, q = b.x, b.v, b.q
    xs, vs, qs = w.stage[0], w.stage[1], w.stage[2]
    k1, k2, k3, k4 = w.k[0], w.k[1], w.k[2], w.k[3]
    hh, c = 0.5 * h, h / 6.0
    for s in range(n_steps):
        t = b.step[0] * h
        _derivative(pk, uk, w, t, x, v, q, u, b.ou, k1, s > 0)  # after a step, w.trig and w.parts are at its end
        if b.step[0] % sk.imu_div == 0:
            raw = w.raw
            raw[0], raw[1], raw[2] = x[3], x[4], x[5]
            body_rates_into(x[3], x[4], k1[0, 3:6], raw[3:6])
            for i in range(6):
                raw[i] += b.imu_bias[i] + noise[imu_row, i] * sk.imu_std[i]
                b.imu[i] += sk.imu_alpha * (raw[i] - b.imu[i])
            imu_row += 1
        _stage(w, x, v, q, k1, hh)
        _derivative(pk, uk, w, t + hh, xs, vs, qs, u, b.ou, k2, False)
        _stage(w, x, v, q, k2, hh)
        _derivative(pk, uk, w, t + hh, xs, vs, qs, u, b.ou, k3, False)
        _stage(w, x, v, q, k3, h)
        _derivative(pk, uk, w, t + h, xs, vs, qs, u, b.ou, k4, False)
        for j, y in ((0, x), (1, v), (2, q)):
            for i in range(6):
                y[i] += c * (k1[j, i] + 2.0 * k2[j, i] + 2.0 * k3[j, i] + k4[j, i])
        mask = 0
        for i in range(3):
            if q[i] < pk.stage_min:
                q[i] = pk.stage_min
                mask |= 1 << (6 + i)
            elif q[i] > pk.stage_max:
                q[i] = pk.stage_max
                mask |= 1 << (6 + i)
        attitude_trig_into(x, w.trig)
        jacobian_parts_into(pk.geo, q, w.trig, w.parts, w.p0, w.jac)
        joint_rates_into(w.parts, v, b.qd)
        sat = _saturate(pk, q, b.qd)
        if sat != 0:
            pose_rates_into(w.parts, b.qd, v)
        mask |= sat
        for i in range(N_LIMIT_BITS):
            if mask & (1 << i):
                b.flag_count[i] += 1
        mask_all |= mask
        if ou_row >= 0 and uk.ou_win[0] <= t < uk.ou_win[1]:
            for i in range(6):
                b.ou[i] = ou_a * b.ou[i] + ou_b * uk.ou_std[i] * noise[ou_row + s, i]
        enc = w.enc
        quantise_into(sk, q, enc)
        for i in range(6):
            b.enc_pos[i] += sk.enc_alpha * (enc[i] - b.enc_pos[i])
            b.enc_vel[i] += sk.enc_alpha * ((enc[i] - b.enc_prev[i]) / h - b.enc_vel[i])
            b.enc_prev[i] = enc[i]
        b.step[0] += 1
    _derivative(pk, uk, w, b.step[0] * h, x, v, q, u, b.ou, k1, n_steps > 0)
    for i in range(6):
        b.xd[i] = k1[0, i]
        b.dk[i] = k1[3, i]
    return mask_all


@inplace
def advance_reserved(
    pk: PlantKernel, uk: UncertaintyKernel, sk: SensorKernel, b: PlantBuffers, w: PlantWork, u: np.ndarray, h: float,
    n_steps: int, noise: np.ndarray, first: int, ou_on: bool,
) -> int:
    """`advance` drawing its noise from the rows reserved from `first` for it (`rows_per_advance`):
    the random slip's n_steps rows first (when ou_on), then the AHRS rows."""
    n_ou = n_steps if ou_on else 0
    return advance(pk, uk, sk, b, w, u, h, n_steps, noise, first if ou_on else -1, first + n_ou)


class NormalRows:
    """Standard normal draws of one seeded generator in rows of 6, drawn in large blocks and
    handed out in the generator's order: the numbers are those of drawing each request on its own."""

    def __init__(self, seed: int, block_rows: int = 4096) -> None:
        self._rng = np.random.default_rng(seed)
        self._block = block_rows
        self.rows = np.empty((0, 6))
        self._next = 0

    def take(self, n: int) -> int:
        """Reserve the next n rows; the index of the first in `rows` (valid until the next take)."""
        if self._next + n > len(self.rows):
            rest = self.rows[self._next :]
            rows = np.empty((len(rest) + max(n, self._block), 6))
            rows[: len(rest)] = rest
            self._rng.standard_normal(out=rows[len(rest) :])
            self.rows, self._next = rows, 0
        first = self._next
        self._next += n
        return first


class SimulatedPlant:
    """The simulated rig behind a small stepping API. Deterministic for a given seed.

    `reset` places it at an initial state; `advance(u, n_steps)` integrates with u held;
    `measure` fills what the sensors report. Arrays returned are views of the live state:
    copy them to keep them.
    """

    def __init__(self, params: PlantParams, seed: int = 0) -> None:
        mech = params.mechanical
        self.params = params
        self.dt_s = 1.0 / params.plant_rate_hz
        self._geo = geometry(mech)
        self._pk = PlantKernel(
            self._geo,
            inertia(mech),
            mech.joint_rate_limits(),
            mech.stage_min_m,
            mech.stage_max_m,
            mech.motor_rate_factors(),
        )
        self._uk = unc_mod.kernel(params.uncertainty)
        self._sk = sensor_kernel(params.sensors, mech, self.dt_s)
        self._work = new_work()
        self._noise = NormalRows(seed)
        self._ou_on = bool(np.any(self._uk.ou_std != 0.0))
        self._u = np.zeros(6)
        z = np.zeros
        self.buffers = PlantBuffers(
            np.zeros(1, dtype=np.int64), z(6), z(6), z(6), z(6), z(6), z(6), z(6),
            np.zeros(N_LIMIT_BITS, dtype=np.int64), z(6), z(6), z(6), z(6), z(6),
        )  # fmt: skip
        self.reset(InitialState())
        self._fixed = (self._pk, self._uk, self._sk, self.buffers, self._work, self._u)  # advance's leading arguments
        self._advance = compiled_entry(advance_reserved, *self._fixed, self.dt_s, 0, self._noise.rows, 0, False)
        b = self.buffers
        self._measure = BoundKernel(assemble_measurement, (self._geo, b.enc_pos, b.enc_vel, b.imu), (np.zeros(6), np.zeros(6)))

    def reset(self, initial: InitialState) -> None:
        """Place the rig at `initial`; ValueError if the pose is outside the workspace or the rate
        exceeds what the drives can deliver."""
        mech = self.params.mechanical
        pose = neutral_pose(mech) if initial.pose is None else np.asarray(initial.pose, dtype=np.float64)
        rate = np.asarray(initial.rate, dtype=np.float64)
        if pose.shape != (6,) or rate.shape != (6,) or not (np.all(np.isfinite(pose)) and np.all(np.isfinite(rate))):
            raise ValueError("initial pose and rate must be six finite numbers each")
        q = np.zeros(6)
        q[0:3] = stage_positions(self._geo, pose[0:3])
        if not np.all((q[0:3] >= mech.stage_min_m - 1e-12) & (q[0:3] <= mech.stage_max_m + 1e-12)):
            raise ValueError(f"initial position {pose[0:3].round(4).tolist()} m is outside the workspace (stages {q[0:3].round(4).tolist()} m)")
        parts = jacobian_parts(self._geo, q, pose[4], pose[5])
        qd = joint_rates(parts, rate)
        if np.any(np.abs(qd) > mech.joint_rate_limits() * (1 + 1e-9)):
            raise ValueError("initial rate exceeds the joint-rate limits of Table I")
        b = self.buffers
        b.step[0] = 0
        b.x[:] = pose
        b.v[:] = rate
        b.q[:] = q
        b.qd[:] = qd
        b.xd[:] = rate
        for arr in (b.dk, b.ou):
            arr[:] = 0.0
        b.flag_count[:] = 0
        enc = quantise(self._sk, q)
        b.enc_prev[:] = enc
        b.enc_pos[:] = enc
        b.enc_vel[:] = qd
        first = self._noise.take(1)
        b.imu_bias[:] = self._noise.rows[first] * self.params.sensors.imu_bias_std()
        b.imu[0:3] = pose[3:6]
        b.imu[3:6] = body_rates(pose[3], pose[4], rate[3:6])
        b.imu[:] += b.imu_bias

    def advance(self, u: np.ndarray, n_steps: int) -> int:
        """Integrate n_steps plant steps with the generalised force u (6,) held; the limit bits."""
        first = self._noise.take(self.rows_per_advance(n_steps))
        self._u[:] = u
        return self._advance(*self._fixed, self.dt_s, n_steps, self._noise.rows, first, self._ou_on)

    def rows_per_advance(self, n_steps: int) -> int:
        """Noise rows one `advance` of n_steps takes: the random slip's, then the AHRS's (at most)."""
        return (n_steps if self._ou_on else 0) + n_steps // self._sk.imu_div + 1

    def reserve(self, n_advances: int, n_steps: int) -> tuple[np.ndarray, int]:
        """For a compiled loop that calls `advance_reserved` itself: the noise of n_advances
        advances of n_steps each, taken as `advance` would take them one after the other; (rows,
        first), advance j drawing from first + j rows_per_advance(n_steps)."""
        first = self._noise.take(n_advances * self.rows_per_advance(n_steps))
        return self._noise.rows, first

    @property
    def kernel_args(self) -> tuple[PlantKernel, UncertaintyKernel, SensorKernel, PlantBuffers, PlantWork, np.ndarray, bool]:
        """The compiled step's fixed arguments: kernels, state, scratch, the held force's buffer, and
        whether the slip is random."""
        return (*self._fixed, self._ou_on)

    @property
    def time_s(self) -> float:
        return float(self.buffers.step[0]) * self.dt_s

    def measure(self, pose: np.ndarray, rate: np.ndarray) -> None:
        """Fill pose and rate (6,) with the sensor-derived pose and rate the controller sees."""
        self._measure((pose, rate))

    def limit_counts(self) -> dict[str, int]:
        """Plant steps during which each limit acted, since reset."""
        return {f.name: int(self.buffers.flag_count[i]) for i, f in enumerate(LimitFlag)}  # type: ignore[misc]
