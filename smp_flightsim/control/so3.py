"""Tracking errors on SO(3), shared by the default controllers (their inverse dynamics is
`model.dynamics.inverse_dynamics`).

With the measured pose [P0, q] and twist [v, omega], the reference [P0_d, q_d] with its rate
[v_d, omega_d] and acceleration [a_d, omega_d_dot] (omega_d in the desired body frame; Lee, Leok
& McClamroch 2010, docs/model.md, Attitude on SO(3)):

    e        = [P0_d - P0,  e_R = log(R^T R_d)]            e_R with hysteresis (`attitude`)
    e_dot    = [v_d - v,    e_W = R^T R_d omega_d - omega]  (body frame)
    a_ff     = [a_d,        R^T R_d omega_d_dot - omega x R^T R_d omega_d]   d/dt of R^T R_d omega_d

On the sliding surface e_dot + c1 e = 0 the rotation-vector error decays as e_R_dot = -c1 e_R
exactly (the SO(3) Jacobian of log maps e_R to itself), and e_R takes the short way round; the
hysteresis memory h keeps its way through 180 deg until the error is 2 acos(-delta) away, so
noise at 180 deg cannot make the controller chatter between the two ways (no unwinding).
"""

from __future__ import annotations

import numpy as np

from smp_flightsim.geometry import attitude as att
from smp_flightsim.jit import kernel

HYSTERESIS = 0.3  # delta of `attitude.error_hysteresis_into`


@kernel
def tracking_errors(
    pose: np.ndarray, rate: np.ndarray, rpose: np.ndarray, rrate: np.ndarray, racc: np.ndarray, h: float, delta: float,
    e: np.ndarray, ed: np.ndarray, a_ff: np.ndarray,
) -> float:
    """e, e_dot and a_ff (each (6,), module docstring) for the measured twist `rate`; returns the
    hysteresis memory after this step."""
    h = att.error_hysteresis_into(pose[3:7], rpose[3:7], h, delta, e[3:6])
    rel = np.empty(4)
    att.conj_mul_into(pose[3:7], rpose[3:7], rel)  # R^T R_d
    wd = np.empty(3)
    att.rotate_into(rel, rrate[3:6], wd)
    att.rotate_into(rel, racc[3:6], a_ff[3:6])
    w = rate[3:6]
    a_ff[3] -= w[1] * wd[2] - w[2] * wd[1]
    a_ff[4] -= w[2] * wd[0] - w[0] * wd[2]
    a_ff[5] -= w[0] * wd[1] - w[1] * wd[0]
    for i in range(3):
        e[i] = rpose[i] - pose[i]
        ed[i] = rrate[i] - rate[i]
        ed[3 + i] = wd[i] - w[i]
        a_ff[i] = racc[i]
    return h


@kernel
def initial_memory(pose: np.ndarray, rpose: np.ndarray) -> float:
    """The hysteresis memory to start with: the short way to the first reference."""
    return 1.0 if np.dot(pose[3:7], rpose[3:7]) >= 0.0 else -1.0
