"""Parameters of the spherical motion platform, from the paper's Tables I-II (the controllers' gains,
Table III, are `control.gains`).

Frames (documented once, used everywhere):
- **Base frame** {B}: origin at the centre of the base plate, Z up, X along linear stage 1
  (stage angles alpha = 0, 120, 240 deg about Z). Cockpit position P0 = (X, Y, Z) is the
  sphere centre in {B}, in metres.
- **Cockpit body frame**: forward-left-up, origin at the sphere centre. **Attitude**: a unit
  quaternion (w, x, y, z) rotating body vectors into {B} (`attitude` states the conventions);
  angular velocity in the body frame.
- **Pose** [X, Y, Z, qw, qx, qy, qz] (m, unit quaternion) and **twist** [X_dot, Y_dot, Z_dot,
  p, q, r] (m/s in {B}, rad/s about the body axes). The paper's pose vector x = [X, Y, Z, phi,
  theta, psi] (ZYX Euler angles, R = Rz(psi) Ry(theta) Rx(phi)) is used only by its Euler-form
  controllers and at the edges (scenario files, log columns for people).
- **Joints** q = [q1, q2, q3, q4, q5, q6]: stage positions along their rails (m, distance of the
  wheel centre from the base's Z axis) and wheel angles (rad, wheel side of the gearbox).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

GRAVITY_M_S2 = 9.81


@dataclass(frozen=True)
class MechanicalParams:
    """Table I of the paper (mechanics and actuator limits), SI units.

    The unlabelled first row of Table I is the mass (150 kg); "gamma_1 = 5 mm" is the
    ball-screw lead. The wheel-rate limit of 600 deg/s is on the wheel side of the 60:1
    gearbox (docs/paper-notes.md, Table I's parameters: this reproduces Table II's angular rates and equals the motor speed of
    0.5 m/s through the 5 mm lead).
    """

    mass_kg: float = 150.0
    inertia_axial_kg_m2: float = 77.4  # I_a
    inertia_transverse_kg_m2: float = 77.4  # I_t
    wheel_radius_m: float = 0.0375  # r_w, the driving wheel of each spherical wheel
    ball_radius_m: float = 0.11  # r_s, the small sphere of each spherical wheel
    sphere_radius_m: float = 0.88  # R, the cockpit sphere (1.76 m diameter)
    wheel_height_m: float = 0.35  # h_1, height of the wheel centres above the base
    lead_m: float = 0.005  # gamma_1, ball-screw lead (m per motor revolution)
    gear_ratio: float = 60.0  # gamma_2, wheel gearbox
    stage_min_m: float = 0.285  # q forward limit
    stage_max_m: float = 0.745  # q reverse limit
    stage_rate_max_m_s: float = 0.5  # Table I, q_dot_sat for i = 1..3
    wheel_rate_max_rad_s: float = math.radians(600.0)  # Table I, q_dot_sat for i = 4..6
    # Table I lists no stage acceleration; 4.9 m/s^2 reproduces Table II's X and Y rows (docs/paper-notes.md, Table I's parameters).
    stage_accel_max_m_s2: float = 4.9
    stage_angles_rad: tuple[float, float, float] = (0.0, 2 * math.pi / 3, 4 * math.pi / 3)
    gravity_m_s2: float = GRAVITY_M_S2

    def __post_init__(self) -> None:
        positive = {
            "mass_kg": self.mass_kg,
            "inertia_axial_kg_m2": self.inertia_axial_kg_m2,
            "inertia_transverse_kg_m2": self.inertia_transverse_kg_m2,
            "wheel_radius_m": self.wheel_radius_m,
            "ball_radius_m": self.ball_radius_m,
            "sphere_radius_m": self.sphere_radius_m,
            "lead_m": self.lead_m,
            "gear_ratio": self.gear_ratio,
            "stage_rate_max_m_s": self.stage_rate_max_m_s,
            "wheel_rate_max_rad_s": self.wheel_rate_max_rad_s,
            "stage_accel_max_m_s2": self.stage_accel_max_m_s2,
        }
        for name, value in positive.items():
            if not (value > 0 and math.isfinite(value)):
                raise ValueError(f"{name} must be positive and finite, got {value!r}")
        if not 0 < self.stage_min_m < self.stage_max_m:
            raise ValueError("stage limits must satisfy 0 < stage_min_m < stage_max_m")
        if self.stage_max_m >= self.contact_distance_m:
            raise ValueError("stage_max_m must be below R + r_s or the sphere cannot rest on the wheels")

    @property
    def contact_distance_m(self) -> float:
        """Distance from the cockpit centre to each small-sphere centre, R + r_s."""
        return self.sphere_radius_m + self.ball_radius_m

    def joint_rate_limits(self) -> np.ndarray:
        """Joint-rate limits [m/s x3, rad/s x3] (Table I)."""
        s, w = self.stage_rate_max_m_s, self.wheel_rate_max_rad_s
        return np.array([s, s, s, w, w, w])

    def joint_accel_limits(self) -> np.ndarray:
        """Joint acceleration limits [m/s^2 x3, rad/s^2 x3]: the assumed stage acceleration, and the
        same motor acceleration through the gearbox at the wheels (102.6 rad/s^2), as the
        wheel-rate limit is the stages' motor speed."""
        f = self.motor_rate_factors()
        return self.stage_accel_max_m_s2 * f[0] / f

    def motor_rate_factors(self) -> np.ndarray:
        """Eq. (13) in consistent units: motor rad/s per joint unit/s.

        Stages: 2 pi / lead (rad/s of the ball-screw motor per m/s); wheels: gear ratio.
        (The printed Eq. (13) mixes rev/s and deg/s.)
        """
        s = 2 * math.pi / self.lead_m
        return np.array([s, s, s, self.gear_ratio, self.gear_ratio, self.gear_ratio])


@dataclass(frozen=True)
class MotionCapability:
    """Table II of the paper as published (not all of it is reachable, see `workspace`)."""

    max_orientation_deg: tuple[float, float, float] = (180.0, 90.0, 180.0)
    max_angular_rate_deg_s: tuple[float, float, float] = (32.3, 37.4, 57.6)
    max_position_m: tuple[float, float, float] = (0.37, 0.43, 0.15)
    max_velocity_m_s: tuple[float, float, float] = (0.5, 0.58, 0.57)
    max_acceleration_m_s2: tuple[float, float, float] = (4.9, 5.7, 2.5)
