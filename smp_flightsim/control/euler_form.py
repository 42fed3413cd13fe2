"""The edge between the SO(3) loop and the paper's Euler-form controllers (Eqs. 3, 5-6, 14-16).

The paper's controllers work on the pose vector x = [X, Y, Z, roll, pitch, yaw] (ZYX Euler
angles) and output a generalised force conjugate to it. To fly them on the SO(3) plant and rig,
each Euler-form kernel converts, every step:
- the measured attitude to Euler angles, roll and yaw continuous with the previous step's (kept
  in the controller's state), the AHRS body rates to Euler rates eta_dot = E^-1 omega;
- the encoder-implied twist and increment likewise (the paper's [T] of Eq. 1 is E^-1 R^T);
- the reference q_d, omega_d, omega_d_dot to eta_d, eta_d_dot = E^-1 omega_d and
  eta_d_ddot = E^-1 (omega_d_dot - E_dot eta_d_dot);
- its output u back to the body torque tau = E^-T u (same power on the same motion).
E is singular at pitch +/-90 deg, and there the Euler angles jump: these forms cannot fly through
the vertical (`flight` says so before it flies them there); they exist to reproduce the paper.
"""

from __future__ import annotations

import numpy as np

from smp_flightsim.geometry import attitude as att
from smp_flightsim.jit import kernel


@kernel
def euler_pose(pose: np.ndarray, near: np.ndarray, out: np.ndarray) -> None:
    """out (6,) = [P0, roll, pitch, yaw] of pose (7,), roll and yaw nearest near (3,), which then
    receives the new angles."""
    out[0:3] = pose[0:3]
    att.euler_into(pose[3:7], near, out[3:6])
    near[:] = out[3:6]


@kernel
def euler_rate(pose6: np.ndarray, twist: np.ndarray, out: np.ndarray) -> None:
    """out (6,) = [P0_dot, eta_dot] of the twist (6,) at the Euler pose pose6."""
    out[0:3] = twist[0:3]
    att.euler_rates_from_body_into(pose6[3], pose6[4], twist[3:6], out[3:6])


@kernel
def euler_reference(rpose: np.ndarray, rrate: np.ndarray, racc: np.ndarray, near: np.ndarray,
                    pose6: np.ndarray, rate6: np.ndarray, acc6: np.ndarray) -> None:  # fmt: skip
    """The reference as the paper's x_d, x_d_dot, x_d_ddot (module docstring)."""
    euler_pose(rpose, near, pose6)
    euler_rate(pose6, rrate, rate6)
    acc6[0:3] = racc[0:3]
    coupling = np.empty(3)
    att.euler_rate_coupling_into(pose6[3], pose6[4], rate6[3:6], coupling)
    att.euler_rates_from_body_into(pose6[3], pose6[4], racc[3:6] - coupling, acc6[3:6])


@kernel
def start_memories(mem: np.ndarray, rpose: np.ndarray) -> None:
    """The angle memories mem (6,) = [measurement's roll, pitch, yaw; reference's] before the first
    step: the measurement's on the branches nearest the reference's start (yaw 0 at pitch
    +/-90 deg), the reference's from zero."""
    mem[3:6] = 0.0
    att.euler_into(rpose[3:7], mem[3:6], mem[0:3])


@kernel
def euler_inputs(mem: np.ndarray, pose: np.ndarray, rpose: np.ndarray, rrate: np.ndarray,
                 racc: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """(x, x_d, x_d_dot, x_d_ddot): the measured pose and the reference in the paper's Euler pose,
    on the angle memories mem (6,) of `start_memories`, which then receive the new angles."""
    x, xr, xrd, xrdd = np.empty(6), np.empty(6), np.empty(6), np.empty(6)
    euler_pose(pose, mem[0:3], x)
    euler_reference(rpose, rrate, racc, mem[3:6], xr, xrd, xrdd)
    return x, xr, xrd, xrdd


@kernel
def body_command(pose6: np.ndarray, u_euler: np.ndarray, out: np.ndarray) -> None:
    """out (6,) = [F, tau = E^-T u] of the generalised force u_euler (6,) at the Euler pose pose6."""
    out[0:3] = u_euler[0:3]
    att.generalised_to_body_torque_into(pose6[3], pose6[4], u_euler[3:6], out[3:6])
