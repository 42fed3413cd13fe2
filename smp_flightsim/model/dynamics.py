"""Dynamics of the cockpit sphere, Eq. (2), plus gravity, as compiled functions.

**Body form** (the plant and the SO(3) controllers): the cockpit is a rigid axisymmetric body
with inertia I = diag(I_a, I_t, I_t) in body axes (axial about body x), so the rotational rows of
Eq. (2) are Euler's equations

    I omega_dot + omega x (I omega) + tau_g + Delta_D = tau       (body frame, N m)
    m P0_ddot + m g e_z + Delta_D = F                              (base frame, N)

with tau_g = m g r_c x (R^T e_z) the torque a centre-of-mass offset r_c (body axes) needs
(Lee, Leok & McClamroch 2010; docs/model.md, Attitude on SO(3)). Nothing here is singular.

**Euler form** (Eq. 2 as printed, for the paper's Euler-form controllers): M_A(x) x_ddot +
f(x, x_dot) + g(x) + Delta_D = u with M_A and f exactly the Euler-Lagrange equations of the same
body in ZYX Euler angles (docs/paper-notes.md, Dynamics), so u[3:6] is a generalised torque conjugate to
(phi, theta, psi): u = E^T tau (`attitude.generalised_to_body_torque_into` inverts it). M_A is
singular at theta = +/-90 deg. The paper leaves gravity out; `gravity_vector` adds m g on the Z
row and the torque of an optional centre-of-mass offset.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from smp_flightsim.geometry import attitude as att
from smp_flightsim.jit import inlined, inplace, kernel
from smp_flightsim.model.params import MechanicalParams


class Inertia(NamedTuple):
    """Mass properties in the plain form the compiled code takes (SI)."""

    mass: float  # kg
    axial: float  # I_a, kg m^2
    transverse: float  # I_t, kg m^2
    gravity: float  # m/s^2


def inertia(params: MechanicalParams) -> Inertia:
    """Pack `params` for the compiled dynamics."""
    return Inertia(
        params.mass_kg,
        params.inertia_axial_kg_m2,
        params.inertia_transverse_kg_m2,
        params.gravity_m_s2,
    )


@kernel
def mass_matrix(b: Inertia, x: np.ndarray) -> np.ndarray:
    """M_A(x), Eq. (2)-(2a), 6x6."""
    st, ct = np.sin(x[4]), np.cos(x[4])
    m = np.zeros((6, 6))
    m[0, 0] = m[1, 1] = m[2, 2] = b.mass
    m[3, 3] = b.axial
    m[4, 4] = b.transverse
    m[3, 5] = m[5, 3] = -b.axial * st
    m[5, 5] = b.axial * st * st + b.transverse * ct * ct
    return m


@kernel
def mass_matrix_rate(b: Inertia, x: np.ndarray, xd: np.ndarray) -> np.ndarray:
    """d/dt M_A(x) along x_dot (used by Eqs. 6a and 16), 6x6."""
    st, ct, thd = np.sin(x[4]), np.cos(x[4]), xd[4]
    m = np.zeros((6, 6))
    m[3, 5] = m[5, 3] = -b.axial * ct * thd
    m[5, 5] = 2.0 * (b.axial - b.transverse) * st * ct * thd
    return m


@inplace
def coriolis_into(b: Inertia, st: float, ct: float, xd: np.ndarray, f: np.ndarray) -> None:
    """f (6,) = f(x, x_dot), Eq. (2b); st, ct are sin and cos of theta = x[4] (the plant's step
    computes each once for all its terms)."""
    phd, thd, psd = xd[3], xd[4], xd[5]
    f[0:3] = 0.0
    f[3] = -b.axial * ct * thd * psd
    f[4] = (b.transverse - b.axial) * st * ct * psd * psd + b.axial * ct * phd * psd
    f[5] = 2.0 * (b.axial - b.transverse) * st * ct * thd * psd - b.axial * ct * phd * thd


@kernel
def coriolis(b: Inertia, x: np.ndarray, xd: np.ndarray) -> np.ndarray:
    """f(x, x_dot) as a new array."""
    f = np.empty(6)
    coriolis_into(b, np.sin(x[4]), np.cos(x[4]), xd, f)
    return f


@inplace
def gravity_vector_into(b: Inertia, sp: float, cp: float, st: float, ct: float, com_offset_body: np.ndarray, g: np.ndarray) -> None:
    """g (6,) = gradient of the potential m g (Z + z-component of R(x) r_c), generalised forces (N, N m);
    sp, cp, st, ct are sin and cos of phi = x[3] and theta = x[4].

    r_c is the centre-of-mass offset from the sphere centre in body axes (m). With
    R = Rz Ry Rx, (R r_c)_z = -s_theta r_x + c_theta s_phi r_y + c_theta c_phi r_z.
    """
    mg = b.mass * b.gravity
    rx, ry, rz = com_offset_body[0], com_offset_body[1], com_offset_body[2]
    g[:] = 0.0
    g[2] = mg
    g[3] = mg * (ct * cp * ry - ct * sp * rz)
    g[4] = mg * (-ct * rx - st * sp * ry - st * cp * rz)


@kernel
def gravity_vector(b: Inertia, x: np.ndarray, com_offset_body: np.ndarray) -> np.ndarray:
    """The gravity vector as a new array (see `gravity_vector_into`)."""
    g = np.empty(6)
    gravity_vector_into(b, np.sin(x[3]), np.cos(x[3]), np.sin(x[4]), np.cos(x[4]), com_offset_body, g)
    return g


@kernel
def potential_energy(b: Inertia, x: np.ndarray, com_offset_body: np.ndarray) -> float:
    """m g (Z + (R r_c)_z) (J) at the Euler pose x, the potential whose gradient is `gravity_vector`
    (the tests check that it is)."""
    sp, cp = np.sin(x[3]), np.cos(x[3])
    st, ct = np.sin(x[4]), np.cos(x[4])
    r = com_offset_body
    return b.mass * b.gravity * (x[2] - st * r[0] + ct * sp * r[1] + ct * cp * r[2])


@inlined
def gyroscopic_into(b: Inertia, w: np.ndarray, out: np.ndarray) -> None:
    """out (3,) = omega x (I omega) for the body rate w (rad/s), I = diag(I_a, I_t, I_t)."""
    ia, it = b.axial, b.transverse
    hx, hy, hz = ia * w[0], it * w[1], it * w[2]
    out[0] = w[1] * hz - w[2] * hy
    out[1] = w[2] * hx - w[0] * hz
    out[2] = w[0] * hy - w[1] * hx


@inlined
def gravity_torque_into(b: Inertia, quat: np.ndarray, com_offset_body: np.ndarray, out: np.ndarray) -> None:
    """out (3,) = tau_g = m g r_c x (R^T e_z): the body torque that holds a centre-of-mass offset
    r_c (body axes, m) against gravity at attitude quat (the gradient of m g (R r_c)_z)."""
    w, x, y, z = quat[0], quat[1], quat[2], quat[3]
    u0, u1, u2 = 2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)  # R^T e_z: R's last row
    mg = b.mass * b.gravity
    rx, ry, rz = com_offset_body[0], com_offset_body[1], com_offset_body[2]
    out[0] = mg * (ry * u2 - rz * u1)
    out[1] = mg * (rz * u0 - rx * u2)
    out[2] = mg * (rx * u1 - ry * u0)


@kernel
def body_energy(b: Inertia, pose: np.ndarray, twist: np.ndarray, com_offset_body: np.ndarray) -> float:
    """Kinetic plus potential energy (J) of the pose [P0, quat] (7,) moving with the twist
    [P0_dot, omega_body] (6,): 1/2 m |P0_dot|^2 + 1/2 omega^T I omega + m g (Z + (R r_c)_z)."""
    v, w = twist[0:3], twist[3:6]
    kinetic = 0.5 * b.mass * (v @ v) + 0.5 * (b.axial * w[0] ** 2 + b.transverse * (w[1] ** 2 + w[2] ** 2))
    rc = np.empty(3)
    att.rotate_into(pose[3:7], com_offset_body, rc)
    return kinetic + b.mass * b.gravity * (pose[2] + rc[2])


@kernel
def inverse_dynamics(b: Inertia, acc: np.ndarray, omega: np.ndarray, out: np.ndarray) -> None:
    """out = [m acc[0:3] + m g e_z, I acc[3:6] + omega x I omega]: the force and body torque
    that give the twist acceleration acc on the nominal model (Eq. 2 in body form, weight held)."""
    gyroscopic_into(b, omega, out[3:6])
    out[0] = b.mass * acc[0]
    out[1] = b.mass * acc[1]
    out[2] = b.mass * (acc[2] + b.gravity)
    out[3] += b.axial * acc[3]
    out[4] += b.transverse * acc[4]
    out[5] += b.transverse * acc[5]
