"""Attitude on SO(3): unit quaternions, rotation vectors and (for people) ZYX Euler angles, as
compiled kernels, and the one check of how near a run comes to the Euler angles' singularity
(`nearest_vertical`, `EULER_MARGIN_RAD`). The plant, the sensors, the controllers and the run-log writer use these; batch
work outside the loop uses scipy's `Rotation`, against which the tests check every kernel here.

Conventions (the one place they are stated):
- A quaternion is q = (w, x, y, z), Hamilton product, unit norm. It rotates body-frame vectors
  into the parent frame: v_parent = q (0, v_body) q*, and R(q) is the body -> parent matrix. This
  is scipy's `Rotation.from_quat(q, scalar_first=True)`. q and -q are the same rotation.
- Angular velocity omega is in the body frame: q_dot = 1/2 q (0, omega), R_dot = R hat(omega).
- The rotation vector phi = theta n (log map, theta in [0, pi]): exp(phi) = (cos theta/2, sin
  theta/2 n). Errors: R_e = R^T R_d (the desired attitude seen from the body), e_R = log(R_e),
  in the body frame (equally in the desired frame: n is R_e's axis); the geodesic angle |e_R|.
- ZYX Euler angles (roll phi, pitch theta, yaw psi), R = Rz(psi) Ry(theta) Rx(phi), are derived
  for people and for the paper's Euler-form controllers; they are singular at theta = +/-90 deg.
  E(phi, theta) maps their rates to the body rate: omega = E eta_dot.
"""

from __future__ import annotations

import math

import numpy as np

from smp_flightsim.jit import inplace, kernel

_SMALL = 1e-8  # below this angle (rad) exp and log use their series


@inplace
def _conj_mul(a: np.ndarray, b: np.ndarray) -> tuple[float, float, float, float]:
    """a* b as four numbers."""
    aw, ax, ay, az = a[0], -a[1], -a[2], -a[3]
    bw, bx, by, bz = b[0], b[1], b[2], b[3]
    return (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw)  # fmt: skip


@inplace
def conj_mul_into(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """out = a* b (b seen from a's frame); out may be a or b."""
    out[0], out[1], out[2], out[3] = _conj_mul(a, b)


@inplace
def normalize(q: np.ndarray) -> None:
    """Scale q to unit norm in place."""
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    for i in range(4):
        q[i] /= n


@inplace
def _rotate(w: float, x: float, y: float, z: float, v: np.ndarray, out: np.ndarray) -> None:
    """out = R((w, x, y, z)) v, as v + 2 w (u x v) + 2 u x (u x v) with u = (x, y, z); out may be v."""
    v0, v1, v2 = v[0], v[1], v[2]
    tx = 2.0 * (y * v2 - z * v1)
    ty = 2.0 * (z * v0 - x * v2)
    tz = 2.0 * (x * v1 - y * v0)
    out[0] = v0 + w * tx + y * tz - z * ty
    out[1] = v1 + w * ty + z * tx - x * tz
    out[2] = v2 + w * tz + x * ty - y * tx


@inplace
def rotate_into(q: np.ndarray, v: np.ndarray, out: np.ndarray) -> None:
    """out = R(q) v (body -> parent); out may be v."""
    _rotate(q[0], q[1], q[2], q[3], v, out)


@inplace
def rotate_inv_into(q: np.ndarray, v: np.ndarray, out: np.ndarray) -> None:
    """out = R(q)^T v (parent -> body); out may be v."""
    _rotate(q[0], -q[1], -q[2], -q[3], v, out)


@inplace
def matrix_into(q: np.ndarray, r: np.ndarray) -> None:
    """r (3, 3) = R(q), body -> parent."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    r[0, 0] = 1.0 - 2.0 * (y * y + z * z)
    r[0, 1] = 2.0 * (x * y - w * z)
    r[0, 2] = 2.0 * (x * z + w * y)
    r[1, 0] = 2.0 * (x * y + w * z)
    r[1, 1] = 1.0 - 2.0 * (x * x + z * z)
    r[1, 2] = 2.0 * (y * z - w * x)
    r[2, 0] = 2.0 * (x * z - w * y)
    r[2, 1] = 2.0 * (y * z + w * x)
    r[2, 2] = 1.0 - 2.0 * (x * x + y * y)


@inplace
def _rotation_vector(w: float, x: float, y: float, z: float, out: np.ndarray) -> float:
    """out = the rotation vector of the unit quaternion (w, x, y, z) taken as it is (angle
    2 atan2(|v|, w), in [0, 2 pi)); returns the angle."""
    s = math.sqrt(x * x + y * y + z * z)
    if s < _SMALL:  # w > 0 here: |v| small and w near -1 is a rotation near 2 pi, which no caller asks for
        k = 2.0 / w * (1.0 - s * s / (3.0 * w * w))
        theta = k * s
    else:
        theta = 2.0 * math.atan2(s, w)
        k = theta / s
    out[0] = k * x
    out[1] = k * y
    out[2] = k * z
    return theta


@inplace
def log_into(q: np.ndarray, out: np.ndarray) -> float:
    """out = log(q), the rotation vector of q the short way round (angle in [0, pi]); returns
    the angle (rad). Where the angle is pi (w = 0) the axis sign is q's own."""
    if q[0] < 0.0:
        return _rotation_vector(-q[0], -q[1], -q[2], -q[3], out)
    return _rotation_vector(q[0], q[1], q[2], q[3], out)


@inplace
def step_into(q: np.ndarray, v: np.ndarray, out: np.ndarray) -> None:
    """out = q exp(v), normalised: q turned by the body-frame rotation vector v; out may be q."""
    d0 = 0.0
    theta = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    if theta < _SMALL:
        k = 0.5 - theta * theta / 48.0
        d0 = 1.0 - theta * theta / 8.0
    else:
        k = math.sin(0.5 * theta) / theta
        d0 = math.cos(0.5 * theta)
    d1, d2, d3 = k * v[0], k * v[1], k * v[2]
    w, x, y, z = q[0], q[1], q[2], q[3]
    out[0] = w * d0 - x * d1 - y * d2 - z * d3
    out[1] = w * d1 + x * d0 + y * d3 - z * d2
    out[2] = w * d2 - x * d3 + y * d0 + z * d1
    out[3] = w * d3 + x * d2 - y * d1 + z * d0
    normalize(out)


@inplace
def geodesic(a: np.ndarray, b: np.ndarray) -> float:
    """The angle of the rotation between a and b (rad, in [0, pi])."""
    w, x, y, z = _conj_mul(a, b)
    return 2.0 * math.atan2(math.sqrt(x * x + y * y + z * z), abs(w))


@inplace
def error_into(q: np.ndarray, q_d: np.ndarray, out: np.ndarray) -> float:
    """out = e_R = log(R(q)^T R(q_d)), the rotation from the body to the desired attitude in the
    body frame, the short way round; returns the geodesic angle (rad)."""
    e0, e1, e2, e3 = _conj_mul(q, q_d)
    if e0 < 0.0:
        return _rotation_vector(-e0, -e1, -e2, -e3, out)
    return _rotation_vector(e0, e1, e2, e3, out)


@inplace
def error_hysteresis_into(q: np.ndarray, q_d: np.ndarray, h: float, delta: float, out: np.ndarray) -> float:
    """e_R as `error_into`, but the quaternion sign follows the memory h in {+1, -1} with
    hysteresis delta (Mayhew, Sanfelice & Teel 2011): the error keeps its way round until the
    rotation is more than 2 acos(-delta) away (for delta = 0.3: 215 deg), so noise about 180 deg
    does not flip the direction the controller turns. Returns the new h."""
    e0, e1, e2, e3 = _conj_mul(q, q_d)
    if h * e0 <= -delta:
        h = 1.0 if e0 >= 0.0 else -1.0
    _rotation_vector(h * e0, h * e1, h * e2, h * e3, out)
    return h


@inplace
def from_euler_into(phi: float, theta: float, psi: float, out: np.ndarray) -> None:
    """out = q of ZYX Euler angles (rad): R = Rz(psi) Ry(theta) Rx(phi), w >= 0."""
    cr, sr = math.cos(0.5 * phi), math.sin(0.5 * phi)
    cp, sp = math.cos(0.5 * theta), math.sin(0.5 * theta)
    cy, sy = math.cos(0.5 * psi), math.sin(0.5 * psi)
    out[0] = cy * cp * cr + sy * sp * sr
    out[1] = cy * cp * sr - sy * sp * cr
    out[2] = cy * sp * cr + sy * cp * sr
    out[3] = sy * cp * cr - cy * sp * sr
    if out[0] < 0.0:
        for i in range(4):
            out[i] = -out[i]


@inplace
def _near(angle: float, ref: float) -> float:
    """angle + 2 pi k, the branch nearest ref."""
    return angle + 2.0 * math.pi * math.floor((ref - angle) / (2.0 * math.pi) + 0.5)


@inplace
def euler_into(q: np.ndarray, near: np.ndarray, out: np.ndarray) -> None:
    """out = ZYX Euler angles (roll, pitch, yaw; rad) of q, pitch in [-pi/2, pi/2], roll and yaw
    on the branches nearest near (3,) (the previous sample's angles, for continuity). Within
    1e-9 of +/-90 deg pitch only roll -/+ yaw is defined: yaw keeps near's value there."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    s = 2.0 * (w * y - x * z)
    c = math.sqrt((1.0 - 2.0 * (y * y + z * z)) ** 2 + (2.0 * (x * y + w * z)) ** 2)
    theta = math.atan2(s, c)
    if c > 1e-9:
        phi = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
        psi = math.atan2(2.0 * (x * y + w * z), 1.0 - 2.0 * (y * y + z * z))
    else:  # gimbal lock: R = Rz(psi) Ry(+/-90) Rx(phi) depends on phi -/+ psi only
        psi = near[2]
        comb = math.atan2(2.0 * (x * y - w * z), 1.0 - 2.0 * (x * x + z * z))  # atan2(r01, r11)
        phi = (comb + psi) if s > 0.0 else (-comb - psi)
    out[0] = _near(phi, near[0])
    out[1] = theta
    out[2] = _near(psi, near[2])


@inplace
def body_from_euler_rates_into(phi: float, theta: float, eta_dot: np.ndarray, out: np.ndarray) -> None:
    """out = E(phi, theta) eta_dot: the body angular velocity of ZYX Euler rates (rad/s)."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    phd, thd, psd = eta_dot[0], eta_dot[1], eta_dot[2]
    out[0] = phd - psd * st
    out[1] = thd * cf + psd * ct * sf
    out[2] = -thd * sf + psd * ct * cf


@inplace
def euler_rates_from_body_into(phi: float, theta: float, omega: np.ndarray, out: np.ndarray) -> None:
    """out = E(phi, theta)^-1 omega: ZYX Euler rates of a body angular velocity (singular at
    theta = +/-90 deg)."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, tt = math.cos(theta), math.tan(theta)
    p, q, r = omega[0], omega[1], omega[2]
    a = q * sf + r * cf
    out[0] = p + a * tt
    out[1] = q * cf - r * sf
    out[2] = a / ct


@inplace
def euler_rate_coupling_into(phi: float, theta: float, eta_dot: np.ndarray, out: np.ndarray) -> None:
    """out = E_dot eta_dot, so that omega_dot = E eta_ddot + E_dot eta_dot (rad/s^2)."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    phd, thd, psd = eta_dot[0], eta_dot[1], eta_dot[2]
    out[0] = -psd * ct * thd
    out[1] = -thd * sf * phd + psd * (cf * ct * phd - sf * st * thd)
    out[2] = -thd * cf * phd - psd * (sf * ct * phd + cf * st * thd)


@inplace
def generalised_to_body_torque_into(phi: float, theta: float, u_euler: np.ndarray, out: np.ndarray) -> None:
    """out = E^-T u: the body torque whose power on omega = E eta_dot equals that of the generalised
    torque u conjugate to the ZYX Euler angles (u = E^T tau)."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    u0, u1, u2 = u_euler[0], u_euler[1], u_euler[2]
    # E = [[1, 0, -st], [0, cf, ct sf], [0, -sf, ct cf]]; solve E^T tau = u
    out[0] = u0
    t1 = u1
    t2 = u2 + st * u0
    # [cf, -sf; sf, cf] [tau1; tau2] = [t1; t2 / ct], a rotation: its inverse is its transpose
    out[1] = cf * t1 + sf * t2 / ct
    out[2] = -sf * t1 + cf * t2 / ct


@kernel
def euler_series(quat: np.ndarray, start: np.ndarray) -> np.ndarray:
    """(n, 3) ZYX Euler angles (rad) of the quaternions (n, 4), roll and yaw continuous from sample
    to sample, beginning on the branches nearest start (3,) (see `euler_into`)."""
    n = quat.shape[0]
    out = np.empty((n, 3))
    near = start.copy()
    for k in range(n):
        euler_into(quat[k], near, out[k])
        near[:] = out[k]
    return out


EULER_MARGIN_RAD = math.radians(5.0)  # ZYX Euler angles are not flown this close to pitch +/-90 deg (flight's warning, a v1 rig's refusal)


def nearest_vertical(quat: np.ndarray) -> tuple[int, float]:
    """(index, |pitch| rad) of the attitude among quat (n, 4) whose ZYX pitch is nearest +/-90 deg."""
    pitch = np.abs(euler_series(np.ascontiguousarray(quat, dtype=np.float64), np.zeros(3))[:, 1])
    i = int(np.argmax(pitch))
    return i, float(pitch[i])


@kernel
def quaternions_from_euler(euler: np.ndarray) -> np.ndarray:
    """(n, 4) quaternions, each sign-continuous with the one before (the first with w >= 0), of
    ZYX Euler angles (n, 3) (rad)."""
    n = euler.shape[0]
    out = np.empty((n, 4))
    for k in range(n):
        from_euler_into(euler[k, 0], euler[k, 1], euler[k, 2], out[k])
        if k > 0 and out[k, 0] * out[k - 1, 0] + out[k, 1] * out[k - 1, 1] + out[k, 2] * out[k - 1, 2] + out[k, 3] * out[k - 1, 3] < 0.0:
            for i in range(4):
                out[k, i] = -out[k, i]
    return out


@kernel
def body_rates_series(euler: np.ndarray, eta_dot: np.ndarray, eta_ddot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(omega, omega_dot), each (n, 3): the body rates and their derivatives of ZYX Euler angles,
    rates and accelerations (n, 3) (rad, rad/s, rad/s^2): omega = E eta_dot, omega_dot = E eta_ddot
    + E_dot eta_dot."""
    n = euler.shape[0]
    w, wd, c = np.empty((n, 3)), np.empty((n, 3)), np.empty(3)
    for k in range(n):
        body_from_euler_rates_into(euler[k, 0], euler[k, 1], eta_dot[k], w[k])
        body_from_euler_rates_into(euler[k, 0], euler[k, 1], eta_ddot[k], wd[k])
        euler_rate_coupling_into(euler[k, 0], euler[k, 1], eta_dot[k], c)
        wd[k] += c
    return w, wd


@kernel
def error_series(quat: np.ndarray, quat_d: np.ndarray) -> np.ndarray:
    """(n, 4) [geodesic angle, e_R] (rad) of each attitude against its desired one (`error_into`)."""
    n = quat.shape[0]
    out = np.empty((n, 4))
    for k in range(n):
        out[k, 0] = error_into(quat[k], quat_d[k], out[k, 1:4])
    return out
