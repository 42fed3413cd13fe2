"""A flight trajectory in SI units, as JSBSim (or a flight log) flew it.

Frames: NED (north-east-down) from the start point; body axes forward-right-down. The attitude
is a unit quaternion (w, x, y, z) rotating body vectors into NED, sign-continuous from sample to
sample, with the body angular velocity (p, q, r) and its derivative; nothing is singular. ZYX
Euler angles are derived from it for people and for mode fits (`euler_rad`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation


@dataclass(frozen=True)
class FlightTrajectory:
    time_s: np.ndarray  # (n,)
    position_ned_m: np.ndarray  # (n, 3) from the start point
    velocity_ned_m_s: np.ndarray  # (n, 3)
    quaternion_wxyz: np.ndarray  # (n, 4) body -> NED, sign-continuous
    body_rates_rad_s: np.ndarray  # (n, 3) p, q, r
    body_accel_rad_s2: np.ndarray  # (n, 3) p_dot, q_dot, r_dot
    specific_force_body_m_s2: np.ndarray  # (n, 3) at the pilot, gravity included (reads ~(0, 0, -g) in level flight); meta["specific_force_assumed"] when made up (a flight log without accelerations)
    gravity_m_s2: np.ndarray  # (n,) local gravity
    airspeed_m_s: np.ndarray  # (n,)
    alpha_rad: np.ndarray  # (n,)
    beta_rad: np.ndarray  # (n,)
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def rate_hz(self) -> float:
        return float(1.0 / np.median(np.diff(self.time_s)))

    @cached_property
    def euler_rad(self) -> np.ndarray:
        """(n, 3) ZYX Euler angles (roll, pitch, yaw), derived for people: roll and yaw unwrapped
        (they still jump where pitch passes +/-90 deg, where ZYX angles are singular)."""
        return euler_for_people(self.quaternion_wxyz)


def euler_for_people(quat: np.ndarray) -> np.ndarray:
    """(n, 3) roll, pitch, yaw (rad) of body -> NED quaternions (n, 4), roll and yaw unwrapped."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # scipy warns at gimbal lock and sets roll 0 there: still a valid split
        ypr = Rotation.from_quat(quat, scalar_first=True).as_euler("ZYX")
    return np.column_stack([np.unwrap(ypr[:, 2]), ypr[:, 1], np.unwrap(ypr[:, 0])])


def continuous(quat: np.ndarray) -> np.ndarray:
    """The quaternions (n, 4) with signs flipped where needed so that each is on the same side as
    the one before (q and -q are one rotation; interpolating needs neighbours on one side)."""
    q = np.array(quat, dtype=np.float64)
    flips = np.cumsum(np.r_[False, np.einsum("ij,ij->i", q[1:], q[:-1]) < 0.0]) % 2 == 1
    q[flips] *= -1.0
    return q


def quaternions_from_matrices(r: np.ndarray) -> np.ndarray:
    """(n, 4) unit quaternions (w, x, y, z) of rotation matrices (n, 3, 3), sign-continuous."""
    return continuous(Rotation.from_matrix(r).as_quat(scalar_first=True))
