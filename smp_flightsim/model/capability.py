"""The SMP's angular capability along a translation reference: the map from the base-frame angular
velocity to the wheels' rates, and what the translation already takes from them (the rotation
stage's `cueing.rotation.RotationCapability`, with the limits: `closedloop.platform`).

With the stages at q (from the cockpit position by inverse kinematics) moving at q_dot_s =
M(q)^-1 P0_dot (Eq. 1a), the base-frame angular velocity is Omega = W(q) q_dot_w + C(q) q_dot_s
(Eq. 1b normalised, 1c; `kinematics`), so the wheel rates that give Omega are
q_dot_w = W^-1 Omega - W^-1 C q_dot_s: actuator map A = W^-1, offset b = W^-1 C q_dot_s (what the
translation already takes from the wheels). Limits: Table I's wheel rate and the wheels' share of
the motor acceleration (`MechanicalParams.joint_accel_limits`).
"""

from __future__ import annotations

import numpy as np

from smp_flightsim.geometry.linalg3 import inv3_into, solve3_into
from smp_flightsim.jit import kernel
from smp_flightsim.model.kinematics import Geometry, geometry, jacobian_parts_into, new_jacobian_parts, stage_positions
from smp_flightsim.model.params import MechanicalParams


@kernel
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


def wheel_rate_maps(mech: MechanicalParams, position_m: np.ndarray, velocity_m_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(A (n, 3, 3), b (n, 3)) along the cockpit positions (n, 3) (absolute, base frame, m) and
    velocities (n, 3) (m/s) of a translation reference. ValueError when a position is outside the
    workspace."""
    n = len(position_m)
    amap, boff = np.empty((n, 3, 3)), np.empty((n, 3))
    if not _maps(geometry(mech), np.ascontiguousarray(position_m, dtype=np.float64), np.ascontiguousarray(velocity_m_s, dtype=np.float64), amap, boff):
        raise ValueError("the translation reference leaves the workspace (no stage positions reach it)")
    return amap, boff
