"""The SMP's angular capability along a translation reference, in the form the rotation stage
takes (`cueing.rotation.RotationCapability`): the wheels' rates and their limits.

With the stages at q (from the cockpit position by inverse kinematics) moving at q_dot_s =
M(q)^-1 P0_dot (Eq. 1a), the base-frame angular velocity is Omega = W(q) q_dot_w + C(q) q_dot_s
(Eq. 1b normalised, 1c; `kinematics`), so the wheel rates that give Omega are
q_dot_w = W^-1 Omega - W^-1 C q_dot_s: actuator map A = W^-1, offset b = W^-1 C q_dot_s (what the
translation already takes from the wheels). Limits: Table I's wheel rate and the wheels' share of
the motor acceleration (`MechanicalParams.joint_accel_limits`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from cueing.rotation import RotationCapability
from smp_flightsim.model.kinematics import Geometry, geometry, jacobian_parts_into, new_jacobian_parts, stage_positions
from smp_flightsim.model.linalg3 import inv3_into, solve3_into
from smp_flightsim.model.params import MechanicalParams


@njit(cache=True)
def _maps(g: Geometry, position: np.ndarray, velocity: np.ndarray, amap: np.ndarray, boff: np.ndarray) -> bool:
    """A (n, 3, 3) and b (n, 3) for the cockpit positions (n, 3) (base frame, m) and velocities
    (n, 3) (m/s); False when a position has no stage solution."""
    parts = new_jacobian_parts()
    p0, work, q = np.empty(3), np.empty((3, 3, 3)), np.zeros(6)
    qs, c_qs = np.empty(3), np.empty(3)
    for k in range(len(position)):
        q[0:3] = stage_positions(g, position[k])
        if not np.all(np.isfinite(q[0:3])):
            return False
        jacobian_parts_into(g, q, parts, p0, work)
        inv3_into(parts.wheel, amap[k])
        solve3_into(parts.m, velocity[k], qs)
        for i in range(3):
            c_qs[i] = parts.coupling[i, 0] * qs[0] + parts.coupling[i, 1] * qs[1] + parts.coupling[i, 2] * qs[2]
        solve3_into(parts.wheel, c_qs, boff[k])
    return True


def rotation_capability(mech: MechanicalParams, position_m: np.ndarray, velocity_m_s: np.ndarray) -> RotationCapability:
    """The capability along the cockpit positions (n, 3) (absolute, base frame, m) and velocities
    (n, 3) (m/s) of a translation reference. ValueError when a position is outside the workspace."""
    n = len(position_m)
    amap, boff = np.empty((n, 3, 3)), np.empty((n, 3))
    if not _maps(geometry(mech), np.ascontiguousarray(position_m, dtype=np.float64), np.ascontiguousarray(velocity_m_s, dtype=np.float64), amap, boff):
        raise ValueError("the translation reference leaves the workspace (no stage positions reach it)")
    limits = mech.joint_rate_limits()[3:6]
    return RotationCapability(amap, boff, limits.copy(), mech.joint_accel_limits()[3:6].copy())
