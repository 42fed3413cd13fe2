"""From the controller's force and torque u to the rig's velocity set-points.

The rig's drives follow velocity commands; the controllers output u = [F (N, base frame),
tau (N m, body axes)] for the plant of Eq. (2) in body form. The outer loop turns one into the
other with the nominal model the controllers use (Table I), the inverse of
`model.dynamics.inverse_dynamics`:
1. the commanded twist acceleration a = [(F - m g e_z) / m, I^-1 (tau - omega x I omega)] with
   omega the commanded body rate;
2. integrated over the control interval: v_cmd <- v_cmd + a dt (v_cmd = [P0_dot (base frame),
   omega (body axes)] is the drive-imposed twist, the simulated plant's v; it starts at the
   measured twist);
3. joint rates q_dot = J(q, R)^-1 v_cmd (Eq. 1 in body form, measured joints and attitude);
4. the safety layer limits q_dot (`safety`), and v_cmd becomes J(q, R) q_dot_safe so nothing
   winds up while a limit acts (as the simulated plant projects v);
5. motor set-points by Eq. (13) (`protocol.motor_rates`).
"""

from __future__ import annotations

import numpy as np

from smp_flightsim.model.dynamics import inertia, inverse_dynamics
from smp_flightsim.model.kinematics import JacobianParts, geometry, jacobian_parts, joint_rates, pose_rates
from smp_flightsim.model.params import MechanicalParams


class VelocityIntegrator:
    """Steps 1-3 and the projection of step 4 (see the module docstring)."""

    def __init__(self, mech: MechanicalParams, initial_rate: np.ndarray) -> None:
        self._geo = geometry(mech)
        self._inertia = b = inertia(mech)
        self._mass = np.array([b.mass, b.mass, b.mass, b.axial, b.transverse, b.transverse])
        self.v_cmd = np.array(initial_rate, dtype=np.float64)
        self._parts: JacobianParts | None = None
        self._quat = np.array([1.0, 0.0, 0.0, 0.0])

    def joint_rates(self, u: np.ndarray, pose: np.ndarray, q: np.ndarray, dt_s: float) -> np.ndarray:
        """Joint-rate set-points (m/s x3, rad/s x3) for u held over the next dt_s, at the measured
        pose (7,) and joints q (6,)."""
        bias = np.empty(6)
        inverse_dynamics(self._inertia, np.zeros(6), self.v_cmd[3:6].copy(), bias)  # u at zero acceleration: weight, gyroscopic torque
        self.v_cmd = self.v_cmd + (np.asarray(u, dtype=np.float64) - bias) / self._mass * dt_s
        self._parts = jacobian_parts(self._geo, np.ascontiguousarray(q, dtype=np.float64))
        self._quat = np.array(pose[3:7], dtype=np.float64)
        return joint_rates(self._parts, self._quat, self.v_cmd)

    def project(self, safe_rates: np.ndarray) -> None:
        """Make v_cmd the twist of the joint rates actually sent."""
        if self._parts is not None:
            self.v_cmd = pose_rates(self._parts, self._quat, np.ascontiguousarray(safe_rates, dtype=np.float64))
