"""A flight trajectory in SI units, as JSBSim flew it.

Frames: NED (north-east-down) from the start point; body axes forward-right-down. The attitude
is given both as a unit quaternion (w, x, y, z; body to NED, no singularity) and as ZYX Euler
angles (roll, pitch, yaw; yaw unwrapped, continuous).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass(frozen=True)
class FlightTrajectory:
    time_s: np.ndarray  # (n,)
    position_ned_m: np.ndarray  # (n, 3) from the start point
    velocity_ned_m_s: np.ndarray  # (n, 3)
    quaternion_wxyz: np.ndarray  # (n, 4) body -> NED
    euler_rad: np.ndarray  # (n, 3) roll, pitch, yaw (unwrapped)
    euler_rates_rad_s: np.ndarray  # (n, 3)
    body_rates_rad_s: np.ndarray  # (n, 3) p, q, r
    body_accel_rad_s2: np.ndarray  # (n, 3) p_dot, q_dot, r_dot
    specific_force_body_m_s2: np.ndarray  # (n, 3) at the pilot, gravity included (reads ~(0, 0, -g) in level flight)
    gravity_m_s2: np.ndarray  # (n,) local gravity
    airspeed_m_s: np.ndarray  # (n,)
    alpha_rad: np.ndarray  # (n,)
    beta_rad: np.ndarray  # (n,)
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def rate_hz(self) -> float:
        return float(1.0 / np.median(np.diff(self.time_s)))

    def euler_accelerations(self) -> np.ndarray:
        """(n, 3) ZYX Euler accelerations from the body rates and their derivatives:
        eta_dot = W(phi, theta) omega, so eta_ddot = W omega_dot + (dW/dphi phi_dot + dW/dtheta theta_dot) omega."""
        phi, theta = self.euler_rad[:, 0], self.euler_rad[:, 1]
        phd, thd = self.euler_rates_rad_s[:, 0], self.euler_rates_rad_s[:, 1]
        p, q, r = self.body_rates_rad_s.T
        pd, qd, rd = self.body_accel_rad_s2.T
        sf, cf, tt, ct = np.sin(phi), np.cos(phi), np.tan(theta), np.cos(theta)
        sec2 = 1.0 / ct**2
        a = q * sf + r * cf  # W's shared term
        ad = qd * sf + rd * cf + phd * (q * cf - r * sf)
        out = np.empty((len(phi), 3))
        out[:, 0] = pd + ad * tt + a * sec2 * thd
        out[:, 1] = qd * cf - rd * sf - phd * (q * sf + r * cf)
        out[:, 2] = ad / ct + a * np.sin(theta) * sec2 * thd
        return out

    def body_to_ned(self) -> np.ndarray:
        """(n, 3, 3) rotation matrices from the quaternions."""
        return quaternion_to_matrix(self.quaternion_wxyz)


def euler_to_matrix(euler: np.ndarray) -> np.ndarray:
    """(n, 3, 3) body -> world rotations R = Rz(psi) Ry(theta) Rx(phi) of ZYX Euler angles (n, 3).
    (Vectorised twin of the plant's compiled `kinematics.rotation_matrix`; `aircraft` stays
    independent of the platform.)"""
    cf, sf = np.cos(euler[:, 0]), np.sin(euler[:, 0])
    ct, st = np.cos(euler[:, 1]), np.sin(euler[:, 1])
    cp, sp = np.cos(euler[:, 2]), np.sin(euler[:, 2])
    r = np.empty((len(euler), 3, 3))
    r[:, 0, 0], r[:, 0, 1], r[:, 0, 2] = cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf
    r[:, 1, 0], r[:, 1, 1], r[:, 1, 2] = sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf
    r[:, 2, 0], r[:, 2, 1], r[:, 2, 2] = -st, ct * sf, ct * cf
    return r


def body_rates_to_euler_rates(euler: np.ndarray, pqr: np.ndarray) -> np.ndarray:
    """ZYX Euler rates (n, 3) from body rates (n, 3)."""
    cf, sf, tt, ct = np.cos(euler[:, 0]), np.sin(euler[:, 0]), np.tan(euler[:, 1]), np.cos(euler[:, 1])
    p, q, r = pqr.T
    a = q * sf + r * cf
    return np.column_stack([p + a * tt, q * cf - r * sf, a / ct])


def euler_rates_to_body_rates(euler: np.ndarray, rates: np.ndarray) -> np.ndarray:
    """Body rates (n, 3) from ZYX Euler rates (n, 3)."""
    cf, sf, ct, st = np.cos(euler[:, 0]), np.sin(euler[:, 0]), np.cos(euler[:, 1]), np.sin(euler[:, 1])
    phd, thd, psd = rates.T
    return np.column_stack([phd - psd * st, thd * cf + psd * ct * sf, -thd * sf + psd * ct * cf])


def quaternion_to_matrix(q: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotation matrices of unit quaternions (n, 4) given as (w, x, y, z)."""
    w, x, y, z = q.T
    r = np.empty((len(w), 3, 3))
    r[:, 0, 0] = 1 - 2 * (y * y + z * z)
    r[:, 0, 1] = 2 * (x * y - w * z)
    r[:, 0, 2] = 2 * (x * z + w * y)
    r[:, 1, 0] = 2 * (x * y + w * z)
    r[:, 1, 1] = 1 - 2 * (x * x + z * z)
    r[:, 1, 2] = 2 * (y * z - w * x)
    r[:, 2, 0] = 2 * (x * z - w * y)
    r[:, 2, 1] = 2 * (y * z + w * x)
    r[:, 2, 2] = 1 - 2 * (x * x + y * y)
    return r


def quaternions_from_matrices(r: np.ndarray) -> np.ndarray:
    """(n, 4) unit quaternions (w, x, y, z), w >= 0, of rotation matrices (n, 3, 3) (Shepperd's
    method: per matrix, the branch of the largest of trace and diagonal keeps it well conditioned)."""
    tr = r[:, 0, 0] + r[:, 1, 1] + r[:, 2, 2]
    choice = np.argmax(np.column_stack([tr, r[:, 0, 0], r[:, 1, 1], r[:, 2, 2]]), axis=1)
    q = np.empty((len(r), 4))
    for c in range(4):
        sel = choice == c
        m = r[sel]
        if c == 0:
            s = 2.0 * np.sqrt(1.0 + tr[sel])
            q[sel] = np.column_stack([0.25 * s, (m[:, 2, 1] - m[:, 1, 2]) / s, (m[:, 0, 2] - m[:, 2, 0]) / s, (m[:, 1, 0] - m[:, 0, 1]) / s])
        else:
            i = c - 1
            j, k = (i + 1) % 3, (i + 2) % 3
            s = 2.0 * np.sqrt(1.0 + m[:, i, i] - m[:, j, j] - m[:, k, k])
            out = np.empty((len(m), 4))
            out[:, 0] = (m[:, k, j] - m[:, j, k]) / s
            out[:, 1 + i] = 0.25 * s
            out[:, 1 + j] = (m[:, j, i] + m[:, i, j]) / s
            out[:, 1 + k] = (m[:, k, i] + m[:, i, k]) / s
            q[sel] = out
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q[q[:, 0] < 0] *= -1.0
    return q
