"""Kinematics of the SMP, Eq. (1) of the paper, as compiled functions on plain arrays.

Frames and units are those of `params` (base frame Z up, SI) and `attitude` (quaternions, body
rates). Every function here is `numba.njit`-compiled and callable from Python alike: the
simulated plant, the controllers and the tests use the same implementation of each equation.

Conventions (docs/paper-notes.md, Geometry and kinematics):
- Wheel centre i sits at q_i [cos a_i, sin a_i] at height h; the cockpit centre P0 is the
  circumcentre of the three wheel centres (Eq. 1, printed X and Y) at the height where every small
  sphere touches the cockpit sphere: Z = h + sqrt((R + r_s)^2 - (X - q1)^2 - Y^2) (the printed
  Z has a sign typo).
- Eq. (1c): the base-frame angular velocity produced by wheel i is
  W_i q_dot_{i+3}, W_i = r_w / (sqrt(2) R) (a_i - (n_i . a_i) n_i), a_i = [cos a_i, sin a_i, 1] and
  n_i the unit vector from the cockpit centre to wheel i. The paper multiplies by [T] to get ZYX
  Euler rates; here the cockpit's body angular velocity is R^T (W q_dot_wheels + C q_dot_stages)
  with R its attitude, so nothing is singular at +/-90 deg pitch.
- Eq. (1b) N_T as printed is dimensionally wrong. We use the normalised no-slip coupling
  C = -(3 / |H|^2) [H x] M(q) (base-frame rad/s per stage m/s), H = sum_i R n_i, which is exact at
  symmetric stage positions (q1 = q2 = q3) and 5-11 % off elsewhere; `uncertainty.CouplingError`
  models that gap.
- The pose rate is the twist [P0_dot (base frame, m/s), omega (body frame, rad/s)]; J(q, R) maps
  the joint rates to it. The blocks M, W and C depend on the stages only, the attitude enters
  through R alone.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from smp_flightsim.geometry import attitude as att
from smp_flightsim.geometry.linalg3 import inv3_into, matmul3_into, solve3_into
from smp_flightsim.jit import inlined, inplace, kernel
from smp_flightsim.model.params import MechanicalParams

_SQRT2 = np.sqrt(2.0)


class Geometry(NamedTuple):
    """The geometric part of `MechanicalParams` in the plain form the compiled code takes."""

    sphere_radius: float  # R, m
    contact_distance: float  # R + r_s, m
    wheel_height: float  # h, m
    wheel_radius: float  # r_w, m
    cos_a: np.ndarray  # (3,) cos of the stage angles
    sin_a: np.ndarray  # (3,) sin of the stage angles


def geometry(params: MechanicalParams) -> Geometry:
    """Pack `params` for the compiled kinematics."""
    a = np.asarray(params.stage_angles_rad, dtype=np.float64)
    return Geometry(
        params.sphere_radius_m,
        params.contact_distance_m,
        params.wheel_height_m,
        params.wheel_radius_m,
        np.cos(a),
        np.sin(a),
    )


@inplace
def cockpit_position_into(g: Geometry, q: np.ndarray, out: np.ndarray) -> None:
    """P0(q), Eq. (1) with the corrected Z: the cockpit centre (m) for stage positions q[0:3],
    written to out (3,).

    Raises nothing; gives NaN in Z when the stages are too far apart for the sphere to touch
    all three wheels (only outside the stage limits).
    """
    q1, q2, q3 = q[0], q[1], q[2]
    s = q1 * q2 + q2 * q3 + q3 * q1
    px = (q2 + q3) * (q1 * q1 - q2 * q3) / (2.0 * s)
    py = np.sqrt(3.0) * (q2 - q3) * (q1 * q1 + q2 * q3 + 2.0 * q1 * (q2 + q3)) / (6.0 * s)
    rho2 = (px - q1) ** 2 + py * py
    out[0] = px
    out[1] = py
    out[2] = g.wheel_height + np.sqrt(g.contact_distance**2 - rho2)


@kernel
def cockpit_position(g: Geometry, q: np.ndarray) -> np.ndarray:
    """P0(q) as a new array (see `cockpit_position_into`)."""
    out = np.empty(3)
    cockpit_position_into(g, q, out)
    return out


@inplace
def position_jacobian_into(g: Geometry, q: np.ndarray, p0: np.ndarray, m: np.ndarray, work: np.ndarray) -> None:
    """M(q) = dP0/dq1..3, Eq. (1a), exact (implicit differentiation of the circumcentre), into m
    (3, 3); work is (3, 3, 3) scratch.

    The circumcentre c and squared circumradius s solve |c - q_i u_i|^2 = s (i = 1..3);
    differentiating gives A [dc/dq_j; ds/dq_j] = 2 delta_ij (c - q_i u_i) . u_i with rows
    A_i = [2 (c - q_i u_i)^T, -1], and dZ/dq_j = -(ds/dq_j) / (2 (Z - h)).
    """
    a, b, a_inv = work[0], work[1], work[2]
    for i in range(3):
        for j in range(3):  # a loop, not b[:, :] = 0.0 (a call of memset)
            b[i, j] = 0.0
    for i in range(3):
        dx = p0[0] - q[i] * g.cos_a[i]
        dy = p0[1] - q[i] * g.sin_a[i]
        a[i, 0] = 2.0 * dx
        a[i, 1] = 2.0 * dy
        a[i, 2] = -1.0
        b[i, i] = 2.0 * (dx * g.cos_a[i] + dy * g.sin_a[i])
    inv3_into(a, a_inv)
    matmul3_into(a_inv, b, m)  # rows: dcx/dq, dcy/dq, ds/dq
    dz = p0[2] - g.wheel_height
    for j in range(3):
        m[2, j] = -m[2, j] / (2.0 * dz)


@kernel
def position_jacobian(g: Geometry, q: np.ndarray, p0: np.ndarray) -> np.ndarray:
    """M(q) as a new array (see `position_jacobian_into`)."""
    m = np.empty((3, 3))
    position_jacobian_into(g, q, p0, m, np.empty((3, 3, 3)))
    return m


@inplace
def contact_directions_into(g: Geometry, q: np.ndarray, p0: np.ndarray, n: np.ndarray) -> None:
    """Rows n_i into n (3, 3): unit vectors from the cockpit centre towards small sphere i (base frame)."""
    for i in range(3):
        n[i, 0] = (q[i] * g.cos_a[i] - p0[0]) / g.contact_distance
        n[i, 1] = (q[i] * g.sin_a[i] - p0[1]) / g.contact_distance
        n[i, 2] = (g.wheel_height - p0[2]) / g.contact_distance


@kernel
def contact_directions(g: Geometry, q: np.ndarray, p0: np.ndarray) -> np.ndarray:
    """The rows n_i as a new array (see `contact_directions_into`)."""
    n = np.empty((3, 3))
    contact_directions_into(g, q, p0, n)
    return n


@inplace
def _wheel_matrix_into(g: Geometry, n: np.ndarray, w: np.ndarray) -> None:
    """Columns w_i of Eq. (1c) before [T] into w: space-frame angular velocity per unit wheel rate (rad/rad)."""
    k = g.wheel_radius / (_SQRT2 * g.sphere_radius)
    for i in range(3):
        a0, a1, a2 = g.cos_a[i], g.sin_a[i], 1.0
        proj = n[i, 0] * a0 + n[i, 1] * a1 + n[i, 2] * a2
        w[0, i] = k * (a0 - proj * n[i, 0])
        w[1, i] = k * (a1 - proj * n[i, 1])
        w[2, i] = k * (a2 - proj * n[i, 2])


@inplace
def _coupling_matrix_into(g: Geometry, n: np.ndarray, m: np.ndarray, c: np.ndarray) -> None:
    """Space-frame angular velocity per unit stage rate into c, -(3/|H|^2) [H x] M (Eq. 1b, normalised).

    H = sum_i R n_i (m). Units: rad/s per m/s.
    """
    hx = g.sphere_radius * (n[0, 0] + n[1, 0] + n[2, 0])
    hy = g.sphere_radius * (n[0, 1] + n[1, 1] + n[2, 1])
    hz = g.sphere_radius * (n[0, 2] + n[1, 2] + n[2, 2])
    k = -3.0 / (hx * hx + hy * hy + hz * hz)
    for j in range(3):
        c[0, j] = k * (hy * m[2, j] - hz * m[1, j])
        c[1, j] = k * (hz * m[0, j] - hx * m[2, j])
        c[2, j] = k * (hx * m[1, j] - hy * m[0, j])


class JacobianParts(NamedTuple):
    """The attitude-free blocks of J at one stage configuration (all (3, 3), base frame)."""

    m: np.ndarray  # M(q), Eq. (1a): P0_dot per stage rate
    wheel: np.ndarray  # W(q), Eq. (1c): base-frame angular velocity per wheel rate
    coupling: np.ndarray  # C(q), Eq. (1b) normalised: base-frame angular velocity per stage rate
    n: np.ndarray  # rows: unit vectors from the cockpit centre to the small spheres


@kernel
def new_jacobian_parts() -> JacobianParts:
    """Uninitialised storage for `jacobian_parts_into`."""
    e = np.empty((4, 3, 3))
    return JacobianParts(e[0], e[1], e[2], e[3])


@inlined
def jacobian_parts_into(g: Geometry, q: np.ndarray, parts: JacobianParts, p0: np.ndarray, work: np.ndarray) -> None:
    """The blocks of J for stage positions q[0:3] into parts; p0 (3,) receives P0(q), work is
    (3, 3, 3) scratch."""
    cockpit_position_into(g, q, p0)
    position_jacobian_into(g, q, p0, parts.m, work)
    contact_directions_into(g, q, p0, parts.n)
    _wheel_matrix_into(g, parts.n, parts.wheel)
    _coupling_matrix_into(g, parts.n, parts.m, parts.coupling)


@kernel
def jacobian_parts(g: Geometry, q: np.ndarray) -> JacobianParts:
    """The blocks of J as new arrays (see `jacobian_parts_into`)."""
    parts = new_jacobian_parts()
    jacobian_parts_into(g, q, parts, np.empty(3), np.empty((3, 3, 3)))
    return parts


@kernel
def jacobian(g: Geometry, q: np.ndarray, quat: np.ndarray) -> np.ndarray:
    """J(q, R), 6x6: [P0_dot; omega_body] = J q_dot (+ Delta_K), at attitude quat (w, x, y, z)."""
    parts = jacobian_parts(g, q)
    r = np.empty((3, 3))
    att.matrix_into(quat, r)
    j = np.zeros((6, 6))
    j[0:3, 0:3] = parts.m
    j[3:6, 0:3] = r.T @ parts.coupling
    j[3:6, 3:6] = r.T @ parts.wheel
    return j


@inlined
def joint_rates_into(parts: JacobianParts, quat: np.ndarray, v: np.ndarray, qd: np.ndarray) -> None:
    """qd (6,) = J^-1 v for the twist v at attitude quat: the stage rates from M, then the wheel
    rates that give the base-frame angular velocity R omega less the stages' coupling (qd must
    not be v)."""
    qs = qd[0:3]
    solve3_into(parts.m, v[0:3], qs)
    att.rotate_into(quat, v[3:6], qd[3:6])
    c = parts.coupling
    for i in range(3):
        qd[3 + i] -= c[i, 0] * qs[0] + c[i, 1] * qs[1] + c[i, 2] * qs[2]
    solve3_into(parts.wheel, qd[3:6], qd[3:6])


@kernel
def joint_rates(parts: JacobianParts, quat: np.ndarray, v: np.ndarray) -> np.ndarray:
    """q_dot = J^-1 v as a new array."""
    qd = np.empty(6)
    joint_rates_into(parts, quat, v, qd)
    return qd


@inlined
def pose_rates_into(parts: JacobianParts, quat: np.ndarray, qd: np.ndarray, out: np.ndarray) -> None:
    """out (6,) = J q_dot: the twist [P0_dot, omega_body] of the joint rates at attitude quat (out
    must not be qd)."""
    m, c, w = parts.m, parts.coupling, parts.wheel
    for i in range(3):
        out[i] = m[i, 0] * qd[0] + m[i, 1] * qd[1] + m[i, 2] * qd[2]
        out[3 + i] = c[i, 0] * qd[0] + c[i, 1] * qd[1] + c[i, 2] * qd[2] + w[i, 0] * qd[3] + w[i, 1] * qd[4] + w[i, 2] * qd[5]
    att.rotate_inv_into(quat, out[3:6], out[3:6])


@kernel
def pose_rates(parts: JacobianParts, quat: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """J q_dot as a new array."""
    out = np.empty(6)
    pose_rates_into(parts, quat, qd, out)
    return out


@kernel
def stage_positions(g: Geometry, p0: np.ndarray) -> np.ndarray:
    """Inverse kinematics: stage positions q1..q3 (m) that put the cockpit centre at p0.

    Each small sphere must lie at horizontal distance rho = sqrt((R + r_s)^2 - (Z - h)^2) from
    (X, Y); along rail i that is q = u_i.c + sqrt((u_i.c)^2 - |c|^2 + rho^2). NaN where no
    such q exists (the centre is too low or too far off-axis).
    """
    out = np.empty(3)
    dz = p0[2] - g.wheel_height
    rho2 = g.contact_distance**2 - dz * dz
    c2 = p0[0] * p0[0] + p0[1] * p0[1]
    for i in range(3):
        uc = g.cos_a[i] * p0[0] + g.sin_a[i] * p0[1]
        disc = uc * uc - c2 + rho2
        if dz <= 0.0 or disc < 0.0:
            out[i] = np.nan
        else:
            out[i] = uc + np.sqrt(disc)
    return out
