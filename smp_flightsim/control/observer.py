"""Finite-time disturbance observer for the kinematic uncertainty, Eq. (3).

A second-order sliding-mode (Levant) observer per axis. With the measured pose x and the
encoder-implied rate J(q) q_dot:

    z0_dot = -lambda0 L^(1/3) <z0 - x>^(2/3) + z1 + J(q) q_dot        (x_hat = z0)
    z1_dot = -lambda1 L^(1/2) <z1 - v0>^(1/2) + z2,  v0 = z0_dot - J q_dot   (Delta_K_hat = z1)
    z2_dot = -lambda2 L^c sgn(z2 - v1),              v1 = z1_dot        (Delta_K_hat_dot = z2)

**On SO(3)** (`observer_so3_update`, the default controllers): z0 is a pose [P0_hat, q_hat],
Delta_K_hat the slip twist (m/s base frame, rad/s body axes). The innovation is x - z0 for the
position and log(q_hat* q) (the measured attitude seen from the estimate, body axes) for the
attitude, which replaces z0 - x with its sign turned; z0's attitude is carried by the
body-frame rotation it implies, q_hat <- q_hat exp(.), so the observer is the same per-axis
Levant differentiator on the body-frame slip, with no Euler angle anywhere.

Variants of the paper's Euler form (`observer_update`; docs/paper-notes.md, The observer):
- **printed**: as in the paper, lambda = (3, 1, 1) and no L in the third row (c = 0). Without it
  the estimate cannot follow a changing slip, and lambda2 = 1 is on the stability boundary.
- **corrected** (default): L in the third row (c = 1, Levant's differentiator), lambda = (3, 1.5, 1.1),
  L = 1 (see `ObserverParams`).

Discretisation: one explicit step per control step. At 50 Hz plain Euler falls into period-2
cycles that report slip where there is none, so by default z0 is carried over the interval by
the encoder *increment* (the pose change implied by the encoder counts, J(q_mid) (q_k - q_k-1))
and then corrected against the sample (predict-correct) instead of using dt times the sampled
rate; the SO(3) observer always does so.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from smp_flightsim.geometry import attitude as att
from smp_flightsim.jit import kernel
from smp_flightsim.model.kinematics import Geometry, jacobian_parts, pose_rates


@dataclass(frozen=True)
class ObserverParams:
    """Gains of Eq. (3) and the discretisation choice. Defaults: the corrected observer with
    Levant's lambda = (3, 1.5, 1.1) and L = 1 rad/s^3 (m/s^3), which bounds the rig preset's slip
    acceleration; Table III's L = 10, once L is in the third row, makes z2 step by 0.22 rad/s^2 per
    50 Hz sample and amplifies the AHRS noise (measured on step-roll under the rig preset:
    0.67/1.56 deg roll RMSE/e_Max with L = 10, 0.14/0.54 with L = 1). `printed()` is Table III's."""

    lambda0: float = 3.0
    lambda1: float = 1.5
    lambda2: float = 1.1
    lipschitz: float = 1.0  # L_i for every axis
    third_row_l: bool = True  # False: the printed Eq. (3) (no L in the third row)
    increments: bool = True  # propagate z0 with encoder increments instead of dt * J q_dot

    def __post_init__(self) -> None:
        if min(self.lambda0, self.lambda1, self.lambda2, self.lipschitz) <= 0:
            raise ValueError("observer gains must be positive")

    @staticmethod
    def printed() -> ObserverParams:
        """Eq. (3) exactly as printed, with Table III's lambda = (3, 1, 1), stepped with plain Euler."""
        return ObserverParams(3.0, 1.0, 1.0, 10.0, third_row_l=False, increments=False)

    def as_array(self) -> np.ndarray:
        """[lambda0, lambda1, lambda2, L, third_row_l, increments] for the kernels."""
        return np.array([self.lambda0, self.lambda1, self.lambda2, self.lipschitz, float(self.third_row_l), float(self.increments)])


@kernel
def _spow(a: np.ndarray, p: float) -> np.ndarray:
    return np.sign(a) * np.abs(a) ** p


@kernel
def observer_update(
    z0: np.ndarray,
    z1: np.ndarray,
    z2: np.ndarray,
    x: np.ndarray,
    jqd: np.ndarray,
    dpose: np.ndarray,
    dt: float,
    lam: np.ndarray,
    lip: float,
    third_row_l: bool,
    increments: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eq. (3) in the paper's Euler pose over one interval dt ending at the sample x.

    `increments`: z0 is first carried to the sample time by the encoder-implied pose change
    dpose, then corrected against x (predict-correct, so z0 and x refer to the same instant).
    Otherwise plain explicit Euler with the sampled rate jqd, as one would code Eq. (3) naively.
    """
    z0 = z0 + dpose if increments else z0.copy()
    l3, l2 = lip ** (1.0 / 3.0), lip**0.5
    lc = lip if third_row_l else 1.0
    v0 = -lam[0] * l3 * _spow(z0 - x, 2.0 / 3.0) + z1
    v1 = -lam[1] * l2 * _spow(z1 - v0, 0.5) + z2
    z2d = -lam[2] * lc * np.sign(z2 - v1)
    z0 += dt * v0 if increments else dt * (v0 + jqd)
    return z0, z1 + dt * v1, z2 + dt * z2d


@kernel
def observer_so3_update(
    z0: np.ndarray, z1: np.ndarray, z2: np.ndarray, pose: np.ndarray, dpose: np.ndarray, dt: float, lam: np.ndarray, lip: float
) -> None:
    """Eq. (3) on SO(3) (module docstring) over one interval dt ending at the measured pose (7,),
    in place: z0 (7,) the pose estimate, z1 (6,) Delta_K_hat, z2 (6,) its rate; dpose (6,) the
    encoder increment [P0 change (m), body rotation vector (rad)] of the interval."""
    for i in range(3):
        z0[i] += dpose[i]
    att.step_into(z0[3:7], dpose[3:6], z0[3:7])
    innov = np.empty(6)
    for i in range(3):
        innov[i] = pose[i] - z0[i]
    d = np.empty(4)
    att.conj_mul_into(z0[3:7], pose[3:7], d)
    att.log_into(d, innov[3:6])
    l3, l2 = lip ** (1.0 / 3.0), lip**0.5
    v0 = lam[0] * l3 * _spow(innov, 2.0 / 3.0) + z1
    v1 = -lam[1] * l2 * _spow(z1 - v0, 0.5) + z2
    z2d = -lam[2] * lip * np.sign(z2 - v1)
    for i in range(3):
        z0[i] += dt * v0[i]
    att.step_into(z0[3:7], dt * v0[3:6], z0[3:7])
    z1 += dt * v1
    z2 += dt * z2d


@kernel
def encoder_twist(g: Geometry, q: np.ndarray, qd: np.ndarray, quat: np.ndarray) -> np.ndarray:
    """J q_dot at attitude quat: the encoder-implied twist [P0_dot, omega_body]."""
    return pose_rates(jacobian_parts(g, q), quat, qd)


@kernel
def encoder_motion(g: Geometry, q_prev: np.ndarray, q: np.ndarray, qd: np.ndarray, quat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(J q_dot, J(q_mid) (q - q_prev)) at attitude quat: the encoder-implied twist (`encoder_twist`)
    and the pose increment [P0 change, body rotation vector] of the last interval."""
    return encoder_twist(g, q, qd, quat), pose_rates(jacobian_parts(g, 0.5 * (q + q_prev)), quat, q - q_prev)
