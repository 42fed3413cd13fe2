"""From the controller's generalised force u to the rig's velocity set-points.

The rig's drives follow velocity commands; the controllers of Eqs. (5)-(6), (14)-(16) output a
generalised force u for the plant of Eq. (2), M_A(x) v_dot = u - f(x, v) - g(x). The outer loop
turns one into the other with the nominal model the controllers use:
1. the commanded acceleration a = M_A(x)^-1 (u - f(x, v_cmd) - g(x)) at the measured pose x;
2. integrated over the control interval: v_cmd <- v_cmd + a dt (v_cmd is the drive-imposed
   pose velocity, the plant's v; it starts at the measured rate);
3. joint rates q_dot = J(q, theta, psi)^-1 v_cmd (Eq. 1, measured joints and attitude);
4. the safety layer limits q_dot (`safety`), and v_cmd becomes J q_dot_safe so nothing winds up
   while a limit acts (as the simulated plant projects v);
5. motor set-points by Eq. (13) (`protocol.motor_rates`).
"""

from __future__ import annotations

import numpy as np

from smp_flightsim.control.model_terms import nominal_terms
from smp_flightsim.model.dynamics import inertia
from smp_flightsim.model.kinematics import JacobianParts, geometry, jacobian_parts, joint_rates, pose_rates
from smp_flightsim.model.params import MechanicalParams


class VelocityIntegrator:
    """Steps 1-3 and the projection of step 4 (see the module docstring)."""

    def __init__(self, mech: MechanicalParams, initial_rate: np.ndarray) -> None:
        self._geo = geometry(mech)
        self._inertia = inertia(mech)
        self.v_cmd = np.asarray(initial_rate, dtype=float).copy()
        self._parts: JacobianParts | None = None

    def joint_rates(self, u: np.ndarray, pose: np.ndarray, q: np.ndarray, dt_s: float) -> np.ndarray:
        """Joint-rate set-points (m/s x3, rad/s x3) for force u held over the next dt_s."""
        m_a, f, _, g = nominal_terms(self._inertia, pose, self.v_cmd)
        accel = np.linalg.solve(m_a, np.asarray(u, dtype=float) - f - g)
        self.v_cmd = self.v_cmd + accel * dt_s
        self._parts = jacobian_parts(self._geo, np.ascontiguousarray(q, dtype=float), float(pose[4]), float(pose[5]))
        return joint_rates(self._parts, self.v_cmd)

    def project(self, safe_rates: np.ndarray) -> None:
        """Make v_cmd the pose velocity of the joint rates actually sent."""
        if self._parts is not None:
            self.v_cmd = pose_rates(self._parts, np.ascontiguousarray(safe_rates, dtype=float))
