"""From run-log rows to the poses of the viewer's scene nodes: pure functions, no viser.

Everything is in the platform's base frame (Z up, metres) with the geometry of `MechanicalParams`
(nothing hard-coded here). Attitudes come straight from the log's quaternion columns (w, x, y, z,
body -> base, the order viser wants); the derived Euler columns play no part.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from smp_flightsim.model.params import MechanicalParams
from smp_flightsim.model.plant import LimitFlag
from smp_flightsim.runlog.columns import POSE_COLUMNS, QUAT, REF_POSE_COLUMNS, REF_QUAT

POSITION, REF_POSITION = POSE_COLUMNS[0:3], REF_POSE_COLUMNS[0:3]


def axis_angle_wxyz(axes: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """(n, 4) quaternions (w, x, y, z) of turns by angles (n,) (rad) about unit axes (n, 3)."""
    rotvec = np.asarray(axes, dtype=float) * np.asarray(angles, dtype=float)[:, None]
    return Rotation.from_rotvec(rotvec).as_quat(scalar_first=True)


@dataclass(frozen=True)
class Geometry:
    """Fixed scene geometry from the parameters."""

    stage_dirs: np.ndarray  # (3, 3) unit vectors along the rails
    rail_wxyz: np.ndarray  # (3, 4) each rail's (and carriage's) turn about Z onto its direction
    drive_axes: np.ndarray  # (3, 3) wheel drive axes, [cos a, sin a, 1] / sqrt(2) (Eq. 1c)
    wheel_height: float
    ball_radius: float
    sphere_radius: float
    stage_min: float
    stage_max: float


def geometry(mech: MechanicalParams = MechanicalParams()) -> Geometry:
    a = np.asarray(mech.stage_angles_rad, dtype=float)
    dirs = np.column_stack([np.cos(a), np.sin(a), np.zeros(3)])
    rails = axis_angle_wxyz(np.tile([0.0, 0.0, 1.0], (3, 1)), a)
    axes = np.column_stack([np.cos(a), np.sin(a), np.ones(3)]) / math.sqrt(2)
    return Geometry(
        dirs, rails, axes, mech.wheel_height_m, mech.ball_radius_m, mech.sphere_radius_m, mech.stage_min_m, mech.stage_max_m
    )


def ahead_points(positions: np.ndarray, wxyz: np.ndarray, g: Geometry) -> np.ndarray:
    """(n, 3) the point of the sphere ahead of the pilot (body +X, on the sphere) for cockpit
    centres (n, 3) and attitudes (n, 4), continuous wherever the attitude is."""
    return np.asarray(positions, dtype=float) + Rotation.from_quat(wxyz, scalar_first=True).apply([g.sphere_radius, 0.0, 0.0])


@dataclass(frozen=True)
class ScenePose:
    cockpit_position: np.ndarray  # (3,)
    cockpit_wxyz: np.ndarray  # (4,) the row's qw qx qy qz
    reference_position: np.ndarray
    reference_wxyz: np.ndarray  # the row's ref_qw ... ref_qz
    carriage_positions: np.ndarray  # (3, 3)
    wheel_positions: np.ndarray  # (3, 3)
    wheel_wxyz: np.ndarray  # (3, 4) spin about the drive axis by q4..q6
    stage_flagged: tuple[bool, bool, bool]  # a rate or end-stop limit acted on stage/wheel i
    nose: np.ndarray  # the point of the sphere ahead of the pilot (body +X), actual
    reference_nose: np.ndarray


def _cells(row: Mapping[str, float], names: tuple[str, ...]) -> np.ndarray:
    return np.array([row[c] for c in names], dtype=float)


def scene_pose(row: Mapping[str, float], g: Geometry) -> ScenePose:
    """The node poses for one log row (log units: m, rad for the wheels, quaternions)."""
    pos, ref_pos = _cells(row, POSITION), _cells(row, REF_POSITION)
    q, ref_q = _cells(row, QUAT), _cells(row, REF_QUAT)
    stages = _cells(row, ("q1_m", "q2_m", "q3_m"))
    wheels = g.stage_dirs * stages[:, None] + np.array([0.0, 0.0, g.wheel_height])
    carriages = wheels - np.array([0.0, 0.0, g.ball_radius + 0.04])
    spin = axis_angle_wxyz(g.drive_axes, _cells(row, ("q4_rad", "q5_rad", "q6_rad")))
    flags = int(row["limit_flags"])
    flagged = tuple(
        bool(flags & (int(LimitFlag(1 << i)) | int(LimitFlag(1 << (i + 3))) | int(LimitFlag(1 << (i + 6))))) for i in range(3)
    )
    nose, ref_nose = ahead_points(np.stack([pos, ref_pos]), np.stack([q, ref_q]), g)
    return ScenePose(pos, q, ref_pos, ref_q, carriages, wheels, spin, flagged, nose, ref_nose)  # type: ignore[arg-type]
