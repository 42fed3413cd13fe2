"""The simulated rig: dynamics, kinematics, uncertainties, actuator limits and sensors in one
compiled fixed-step integrator, with the attitude on SO(3).

Model (docs/model.md, Plant; consistent with the observer of Eq. 3 and the controllers of Eqs. 5-6):

    M v_dot  = u - f(twist) - gravity(x) - Delta_D     (Eq. 2 in body form, `dynamics`)
    q_dot    = sat(J(q, R)^-1 v)                       (Table I rate limits, stages stop at their ends)
    twist    = J(q, R) q_dot + Delta_K                 (Eq. 1 in body form, `kinematics`)
    P0_dot   = twist[0:3],   quat_dot = 1/2 quat (0, twist[3:6])

The state is the pose x = [P0 (m, base frame), quaternion (body -> base)], the drive-imposed twist
v = [P0_dot, omega_body] (what the encoders imply), the joints q and the random-slip state; the
true twist differs from v by the slip Delta_K. u = [F (N, base frame), tau (N m, body axes)]. The
mass properties and centre of mass in `f` and `gravity` are the true ones (with `InertiaMismatch`
and `EccentricMass`); Delta_D here is the explicit step and friction.

Integration: classical Runge-Kutta 4 at a fixed step h (default 1 ms), u held over the control
interval (zero-order hold); the quaternion is integrated as four numbers and renormalised at every
stage and step (it stays a unit quaternion to round-off; no Euler angles anywhere, so the rig
turns through any attitude). Rate saturation acts inside every stage, so positions never move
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

from smp_flightsim.geometry import attitude as att
from smp_flightsim.jit import inlined, inplace
from smp_flightsim.jit.entry import BoundKernel, compiled_entry
from smp_flightsim.model import uncertainty as unc_mod
from smp_flightsim.model.dynamics import Inertia, gravity_torque_into, gyroscopic_into, inertia
from smp_flightsim.model.kinematics import (
    Geometry,
    JacobianParts,
    cockpit_position,
    geometry,
    jacobian_parts,
    jacobian_parts_into,
    joint_rates,
    joint_rates_into,
    pose_rates_into,
    stage_positions,
)
from smp_flightsim.model.params import MechanicalParams
from smp_flightsim.model.sensors import (
    SensorKernel,
    SensorParams,
    ahrs_sample_into,
    ahrs_start,
    assemble_measurement,
    quantise,
    quantise_into,
    sensor_kernel,
)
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
    """Initial pose [X, Y, Z, qw, qx, qy, qz] (m; unit quaternion, body -> base) and twist
    [X_dot, Y_dot, Z_dot, p, q, r] (m/s, base frame; rad/s, body axes); the stages follow by inverse
    kinematics, the wheel angles start at 0. `pose=None` is the neutral pose (all stages at
    mid-travel, level)."""

    pose: tuple[float, ...] | None = None
    rate: tuple[float, ...] = (0.0,) * 6

    @staticmethod
    def from_euler(pose: tuple[float, ...], rate: tuple[float, ...] = (0.0,) * 6) -> InitialState:
        """From [X, Y, Z, roll, pitch, yaw] (m, rad; ZYX) and its rate [m/s, Euler rates rad/s]
        (the paper's pose vector, used at the edges: scenario files)."""
        quat, body = np.empty(4), np.empty(3)
        att.from_euler_into(pose[3], pose[4], pose[5], quat)
        att.body_from_euler_rates_into(pose[3], pose[4], np.asarray(rate[3:6], dtype=np.float64), body)
        return InitialState(tuple(float(v) for v in (*pose[0:3], *quat)), tuple(float(v) for v in (*rate[0:3], *body)))


def neutral_pose(mech: MechanicalParams) -> np.ndarray:
    """The pose (7,) with all three stages at mid-travel and the identity attitude."""
    qm = 0.5 * (mech.stage_min_m + mech.stage_max_m)
    p0 = cockpit_position(geometry(mech), np.array([qm, qm, qm]))
    return np.array([p0[0], p0[1], p0[2], 1.0, 0.0, 0.0, 0.0])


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
    x: np.ndarray  # (7,) true pose: P0, quaternion
    v: np.ndarray  # (6,) drive-imposed twist
    q: np.ndarray  # (6,) joints
    qd: np.ndarray  # (6,) joint rates (after saturation)
    xd: np.ndarray  # (6,) true twist
    dk: np.ndarray  # (6,) true Delta_K
    ou: np.ndarray  # (6,) random-slip state
    flag_count: np.ndarray  # (N_LIMIT_BITS,) int64, plant steps each limit acted
    enc_prev: np.ndarray  # (6,) last raw encoder reading
    enc_pos: np.ndarray  # (6,) filtered encoder position
    enc_vel: np.ndarray  # (6,) filtered encoder rate
    imu: np.ndarray  # (7,) filtered AHRS [quaternion, p, q, r]
    imu_bias: np.ndarray  # (6,) [attitude rotation vector, rates]
    u_ring: np.ndarray  # (delay rows, 6) the commands of the last plant steps (`ControlDelay`), by step modulo its rows
    u_primed: np.ndarray  # (1,) int64, 0 until the first command has filled u_ring


@inlined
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
    sx: np.ndarray  # (7,) pose at an RK4 stage
    sv: np.ndarray  # (6,) drive twist at an RK4 stage
    sq: np.ndarray  # (6,) joints at an RK4 stage
    kx: np.ndarray  # (4, 7) per RK4 stage: pose derivative
    kv: np.ndarray  # (4, 6) v_dot
    kq: np.ndarray  # (4, 6) q_dot (saturated)
    kdk: np.ndarray  # (4, 6) Delta_K
    ktw: np.ndarray  # (4, 6) true twist
    forces: np.ndarray  # (2, 6) gyroscopic and gravity terms, Delta_D
    ahrs: np.ndarray  # (11,) AHRS scratch
    enc: np.ndarray  # (6,) encoder reading
    tmp: np.ndarray  # (3,) scratch of the uncertainty terms
    parts_q: np.ndarray  # (3,) the stage positions `parts` was computed at (by `_parts_at`)


def new_work() -> PlantWork:
    """Uninitialised scratch for one plant."""
    e = np.empty
    parts = JacobianParts(*e((4, 3, 3)))
    return PlantWork(parts, e(3), e((3, 3, 3)), e(7), e(6), e(6), e((4, 7)), e((4, 6)), e((4, 6)), e((4, 6)), e((4, 6)), e((2, 6)), e(11), e(6), e(3), e(3))


@inlined
def _parts_at(g: Geometry, q: np.ndarray, parts: JacobianParts, p0: np.ndarray, jac: np.ndarray, parts_q: np.ndarray) -> None:
    """`jacobian_parts_into` at the stage positions q[0:3] unless parts already holds them, computed
    at parts_q equal to q[0:3] bit for bit (the stages often stand still between RK4 stages and
    steps: J's blocks depend on the stages alone); parts_q is updated."""
    for i in range(3):
        a, b = q[i], parts_q[i]
        if a != b or (a == 0.0 and math.copysign(1.0, a) != math.copysign(1.0, b)):  # NaN: recomputed
            jacobian_parts_into(g, q, parts, p0, jac)
            for j in range(3):
                parts_q[j] = q[j]
            return


@inlined
def _rhs(
    pk: PlantKernel, uk: UncertaintyKernel, parts: JacobianParts, forces: np.ndarray, tmp: np.ndarray, t: float, x: np.ndarray,
    v: np.ndarray, q: np.ndarray, u: np.ndarray, ou: np.ndarray, xd: np.ndarray, vd: np.ndarray, qd: np.ndarray, dk: np.ndarray,
    tw: np.ndarray, qd_known: bool,
) -> None:
    """xd (7,), vd, qd, dk, tw (6,) = the pose derivative, v_dot, q_dot (saturated), Delta_K and the
    true twist at time t (s) in state (x, v, q) under u; parts must hold J's blocks at this q;
    forces and tmp are scratch (`PlantWork`'s). Inlined (`jit.inlined`) at its one call site in the
    step's stage loop: a compiled call copies every array of its tuple arguments, and the step made
    four of these calls. qd_known: qd already holds the saturated J^-1 v at this state (bit for bit
    what joint_rates_into and _saturate would give), so they are skipped."""
    quat = x[3:7]
    if not qd_known:
        joint_rates_into(parts, quat, v, qd)
        _saturate(pk, q, qd)
    unc_mod.kinematic_into(uk, t, quat, qd, parts, ou, dk, tmp)
    pose_rates_into(parts, quat, qd, tw)
    for i in range(6):
        tw[i] += dk[i]
    xd[0], xd[1], xd[2] = tw[0], tw[1], tw[2]
    qw, qx, qy, qz = quat[0], quat[1], quat[2], quat[3]
    wx, wy, wz = tw[3], tw[4], tw[5]
    xd[3] = 0.5 * (-qx * wx - qy * wy - qz * wz)
    xd[4] = 0.5 * (qw * wx + qy * wz - qz * wy)
    xd[5] = 0.5 * (qw * wy - qx * wz + qz * wx)
    xd[6] = 0.5 * (qw * wz + qx * wy - qy * wx)
    b = unc_mod.true_inertia(uk, pk.nominal, t)
    gyro, dd = forces[0], forces[1]
    gyroscopic_into(b, tw[3:6], gyro[3:6])
    com = uk.vec[unc_mod.COM_OFFSET, 0:3] if unc_mod.com_offset_on(uk, t) else uk.vec[unc_mod.NO_COM_OFFSET, 0:3]
    gravity_torque_into(b, quat, com, gyro[0:3])
    unc_mod.dynamic_into(uk, t, tw, dd)
    mg = b.mass * b.gravity
    vd[0] = (u[0] - dd[0]) / b.mass
    vd[1] = (u[1] - dd[1]) / b.mass
    vd[2] = (u[2] - mg - dd[2]) / b.mass
    vd[3] = (u[3] - gyro[3] - gyro[0] - dd[3]) / b.axial
    vd[4] = (u[4] - gyro[4] - gyro[1] - dd[4]) / b.transverse
    vd[5] = (u[5] - gyro[5] - gyro[2] - dd[5]) / b.transverse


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
    The force that acts is u as commanded `ControlDelay` steps before (`PlantBuffers.u_ring`).

    noise (rows, 6) holds standard normal draws of the caller's seeded generator: the random slip
    uses rows ou_row .. ou_row + n_steps - 1 (ou_row < 0: the slip has no random part), the AHRS
    one row per sample from imu_row on.
    """
    mask_all = 0
    ou_a = np.exp(-h / uk.ou_tau_s)
    ou_b = np.sqrt(1.0 - ou_a * ou_a)
    ou_std = uk.vec[unc_mod.OU_STD]
    x, v, q = b.x, b.v, b.q
    hh, c = 0.5 * h, h / 6.0
    kx, kv, kq, kdk, ktw = w.kx, w.kv, w.kq, w.kdk, w.ktw
    sx, sv, sq, parts = w.sx, w.sv, w.sq, w.parts
    qd_valid = False  # b.qd holds the saturated J^-1 v of the current state (set at a step's end)
    jacobian_parts_into(pk.geo, q, w.parts, w.p0, w.jac)  # then kept at the state's q: each step ends with it
    for i in range(3):
        w.parts_q[i] = q[i]
    ring, n_ring = b.u_ring, b.u_ring.shape[0]
    if b.u_primed[0] == 0:
        for r in range(n_ring):
            for i in range(6):
                ring[r, i] = u[i]
        b.u_primed[0] = 1
    ua = ring[0]
    s, st = 0, 0
    while True:  # the steps' RK4 stages, then the derivative at the end state: one call site of the inlined _rhs
        final = s == n_steps
        if st == 0 and not final:
            t = b.step[0] * h
            slot = b.step[0] % n_ring
            for i in range(6):
                ring[slot, i] = u[i]
            ua = ring[(b.step[0] - unc_mod.delay_steps(uk, t, h) + n_ring) % n_ring]
            if qd_valid:  # b.qd is the saturated J^-1 v at this very state (the previous step's end)
                for i in range(6):
                    kq[0, i] = b.qd[i]
        if final:  # the end state's derivative (its true twist and Delta_K are the rows' b.xd and b.dk), J's blocks already there
            ts, xs, vs, qs, known = b.step[0] * h, x, v, q, False
        elif st == 0:
            ts, xs, vs, qs, known = t, x, v, q, qd_valid
        else:
            if st == 1 and b.step[0] % sk.imu_div == 0:  # the AHRS samples the state and its true twist
                ahrs_sample_into(sk, x[3:7], ktw[0, 3:6], b.imu_bias, noise[imu_row], b.imu, w.ahrs)
                imu_row += 1
            a = h if st == 3 else hh
            for i in range(7):
                sx[i] = x[i] + a * kx[st - 1, i]
            att.normalize(sx[3:7])  # its quaternion renormalised, J's blocks there
            for i in range(6):
                sv[i] = v[i] + a * kv[st - 1, i]
                sq[i] = q[i] + a * kq[st - 1, i]
            _parts_at(pk.geo, sq, parts, w.p0, w.jac, w.parts_q)
            ts, xs, vs, qs, known = t + a, sx, sv, sq, False
        _rhs(pk, uk, parts, w.forces, w.tmp, ts, xs, vs, qs, ua, b.ou, kx[st], kv[st], kq[st], kdk[st], ktw[st], known)
        if final:
            break
        st += 1
        if st < 4:
            continue
        st, s = 0, s + 1
        for i in range(7):
            x[i] += c * (kx[0, i] + 2.0 * kx[1, i] + 2.0 * kx[2, i] + kx[3, i])
        att.normalize(x[3:7])
        for i in range(6):
            v[i] += c * (kv[0, i] + 2.0 * kv[1, i] + 2.0 * kv[2, i] + kv[3, i])
            q[i] += c * (kq[0, i] + 2.0 * kq[1, i] + 2.0 * kq[2, i] + kq[3, i])
        mask = 0
        for i in range(3):
            if q[i] < pk.stage_min:
                q[i] = pk.stage_min
                mask |= 1 << (6 + i)
            elif q[i] > pk.stage_max:
                q[i] = pk.stage_max
                mask |= 1 << (6 + i)
        _parts_at(pk.geo, q, parts, w.p0, w.jac, w.parts_q)
        joint_rates_into(w.parts, x[3:7], v, b.qd)
        sat = _saturate(pk, q, b.qd)
        if sat != 0:
            pose_rates_into(w.parts, x[3:7], b.qd, v)
        qd_valid = sat == 0  # else v moved: J^-1 v is no longer b.qd bit for bit
        mask |= sat
        for i in range(N_LIMIT_BITS):
            if mask & (1 << i):
                b.flag_count[i] += 1
        mask_all |= mask
        if ou_row >= 0 and uk.win[unc_mod.W_OU, 0] <= t < uk.win[unc_mod.W_OU, 1]:
            for i in range(6):
                b.ou[i] = ou_a * b.ou[i] + ou_b * ou_std[i] * noise[ou_row + s - 1, i]
        enc = w.enc
        quantise_into(sk, q, enc)
        for i in range(6):
            b.enc_pos[i] += sk.enc_alpha * (enc[i] - b.enc_pos[i])
            b.enc_vel[i] += sk.enc_alpha * ((enc[i] - b.enc_prev[i]) / h - b.enc_vel[i])
            b.enc_prev[i] = enc[i]
        b.step[0] += 1
    for i in range(6):
        b.xd[i] = ktw[0, i]
        b.dk[i] = kdk[0, i]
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
        self._ou_on = bool(np.any(self._uk.vec[unc_mod.OU_STD] != 0.0))
        self._u = np.zeros(6)
        z = np.zeros
        self.buffers = PlantBuffers(
            np.zeros(1, dtype=np.int64), z(7), z(6), z(6), z(6), z(6), z(6), z(6),
            np.zeros(N_LIMIT_BITS, dtype=np.int64), z(6), z(6), z(6), z(7), z(6),
            z((unc_mod.delay_buffer_rows(params.uncertainty, self.dt_s), 6)), np.zeros(1, dtype=np.int64),
        )  # fmt: skip
        self.reset(InitialState())
        self._fixed = (self._pk, self._uk, self._sk, self.buffers, self._work, self._u)  # advance's leading arguments
        self._advance = compiled_entry(advance_reserved, *self._fixed, self.dt_s, 0, self._noise.rows, 0, False)
        b = self.buffers
        self._measure = BoundKernel(assemble_measurement, (self._geo, b.enc_pos, b.enc_vel, b.imu), (np.zeros(7), np.zeros(6)))

    def reset(self, initial: InitialState) -> None:
        """Place the rig at `initial`; ValueError if the pose is outside the workspace or the rate
        exceeds what the drives can deliver."""
        mech = self.params.mechanical
        pose = neutral_pose(mech) if initial.pose is None else np.asarray(initial.pose, dtype=np.float64)
        rate = np.asarray(initial.rate, dtype=np.float64)
        if pose.shape != (7,) or rate.shape != (6,) or not (np.all(np.isfinite(pose)) and np.all(np.isfinite(rate))):
            raise ValueError("the initial pose must be seven finite numbers (position, quaternion) and the rate six")
        norm = float(np.linalg.norm(pose[3:7]))
        if not abs(norm - 1.0) < 1e-6:
            raise ValueError(f"the initial attitude quaternion must have unit norm, got {norm:.6g}")
        pose[3:7] /= norm
        q = np.zeros(6)
        q[0:3] = stage_positions(self._geo, pose[0:3])
        if not np.all((q[0:3] >= mech.stage_min_m - 1e-12) & (q[0:3] <= mech.stage_max_m + 1e-12)):
            raise ValueError(f"initial position {pose[0:3].round(4).tolist()} m is outside the workspace (stages {q[0:3].round(4).tolist()} m)")
        qd = joint_rates(jacobian_parts(self._geo, q), pose[3:7], rate)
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
        b.u_primed[0] = 0
        enc = quantise(self._sk, q)
        b.enc_prev[:] = enc
        b.enc_pos[:] = enc
        b.enc_vel[:] = qd
        first = self._noise.take(1)
        b.imu_bias[:] = self._noise.rows[first] * self.params.sensors.imu_bias_std()
        b.imu[:] = ahrs_start(pose[3:7], rate[3:6], b.imu_bias)

    def advance(self, u: np.ndarray, n_steps: int) -> int:
        """Integrate n_steps plant steps with u = [F (N), tau (N m, body)] held; the limit bits."""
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
        """Fill pose (7,) and rate (6,) with the sensor-derived pose and twist the controller sees."""
        self._measure((pose, rate))

    def limit_counts(self) -> dict[str, int]:
        """Plant steps during which each limit acted, since reset."""
        return {f.name: int(self.buffers.flag_count[i]) for i, f in enumerate(LimitFlag)}  # type: ignore[misc]
