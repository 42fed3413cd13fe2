"""The reachable workspace, computed from the kinematics of Eq. (1) and the limits of Table I,
shown beside the paper's Table II (whose Y range is not reachable: docs/paper-notes.md, The workspace and Table II)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from scipy.optimize import minimize

from smp_flightsim.model.kinematics import cockpit_position, geometry, jacobian_parts, stage_positions
from smp_flightsim.model.params import MechanicalParams, MotionCapability


@dataclass(frozen=True)
class Workspace:
    """Position box of the cockpit centre reachable within the stage limits (base frame, m),
    and pure-axis rate limits. Angular rates are quoted where Table II's are reached: roll and
    pitch with all stages at q_min, yaw at q_max (zero attitude)."""

    x_range_m: tuple[float, float]
    y_range_m: tuple[float, float]
    z_range_m: tuple[float, float]
    neutral_m: tuple[float, float, float]
    velocity_m_s: tuple[float, float, float]  # pure-axis speed with all stages at q_max
    acceleration_m_s2: tuple[float, float, float]  # with MechanicalParams.stage_accel_max_m_s2
    angular_rate_rad_s: tuple[float, float, float]  # at Table II's stage positions (see below)
    best_angular_rate_rad_s: tuple[float, float, float]  # best over symmetric stage positions
    best_angular_rate_at_q_m: tuple[float, float, float]  # where that best is reached
    mechanical: MechanicalParams = field(default_factory=MechanicalParams)

    def contains(self, position_m: np.ndarray) -> bool:
        """True when the cockpit centre can be placed at position_m within the stage limits."""
        q = stage_positions(geometry(self.mechanical), np.asarray(position_m, dtype=np.float64))
        m = self.mechanical
        return bool(np.all(np.isfinite(q)) and np.all((q >= m.stage_min_m) & (q <= m.stage_max_m)))


def _extreme(mech: MechanicalParams, axis: int, sign: float) -> float:
    """max of sign * P0[axis] over the stage box (grid search, then a bounded local refinement)."""
    g = geometry(mech)
    lo, hi = mech.stage_min_m, mech.stage_max_m
    grid = np.linspace(lo, hi, 24)
    best, best_q = -math.inf, None
    for a in grid:
        for b in grid:
            for c in grid:
                v = sign * cockpit_position(g, np.array([a, b, c]))[axis]
                if v > best:
                    best, best_q = v, (a, b, c)
    res = minimize(lambda q: -sign * cockpit_position(g, q)[axis], np.array(best_q), bounds=[(lo, hi)] * 3, method="L-BFGS-B")
    return float(sign * max(best, -res.fun))


def _pure_axis_limit(mech: MechanicalParams, q_stage: float, axis: int, joint_limit: np.ndarray) -> float:
    """Largest |x_dot[axis]| (alone) at symmetric stages q_stage and zero attitude, given per-joint
    limits. Translation uses the stages alone (M(q), the coupled rotation is let happen, as in
    Table II); rotation uses the wheels (W of Eq. 1c: at zero attitude the body rate is the
    base-frame one)."""
    parts = jacobian_parts(geometry(mech), np.array([q_stage] * 3 + [0.0] * 3))
    block, limit = (parts.m, joint_limit[0:3]) if axis < 3 else (parts.wheel, joint_limit[3:6])
    qd = np.abs(np.linalg.solve(block, np.eye(3)[axis % 3]))
    return float(np.min(limit[qd > 1e-12] / qd[qd > 1e-12]))


def compute_workspace(mech: MechanicalParams = MechanicalParams()) -> Workspace:
    """Compute the `Workspace` of `mech`."""
    qm = 0.5 * (mech.stage_min_m + mech.stage_max_m)
    neutral = cockpit_position(geometry(mech), np.array([qm] * 3))
    rates = mech.joint_rate_limits()
    accel = np.array([mech.stage_accel_max_m_s2] * 3 + [math.inf] * 3)
    qs = np.linspace(mech.stage_min_m, mech.stage_max_m, 93)
    ang = np.array([[_pure_axis_limit(mech, q, 3 + a, rates) for a in range(3)] for q in qs])
    best = ang.argmax(axis=0)
    return Workspace(
        x_range_m=(_extreme(mech, 0, -1.0), _extreme(mech, 0, 1.0)),
        y_range_m=(_extreme(mech, 1, -1.0), _extreme(mech, 1, 1.0)),
        z_range_m=(_extreme(mech, 2, -1.0), _extreme(mech, 2, 1.0)),
        neutral_m=(float(neutral[0]), float(neutral[1]), float(neutral[2])),
        velocity_m_s=tuple(_pure_axis_limit(mech, mech.stage_max_m, a, rates) for a in range(3)),  # type: ignore[arg-type]
        acceleration_m_s2=tuple(_pure_axis_limit(mech, mech.stage_max_m, a, accel) for a in range(3)),  # type: ignore[arg-type]
        angular_rate_rad_s=(float(ang[0, 0]), float(ang[0, 1]), float(ang[-1, 2])),
        best_angular_rate_rad_s=tuple(float(ang[best[a], a]) for a in range(3)),  # type: ignore[arg-type]
        best_angular_rate_at_q_m=tuple(float(qs[best[a]]) for a in range(3)),  # type: ignore[arg-type]
        mechanical=mech,
    )


def comparison_table(ws: Workspace, table: MotionCapability = MotionCapability()) -> list[tuple[str, str, str]]:
    """Rows (quantity, computed, Table II) for printing."""
    deg = math.degrees
    zmid = 0.5 * (ws.z_range_m[0] + ws.z_range_m[1])
    rows = [
        ("X position (m)", f"{ws.x_range_m[0]:+.3f} .. {ws.x_range_m[1]:+.3f}", f"+/-{table.max_position_m[0]}"),
        ("Y position (m)", f"{ws.y_range_m[0]:+.3f} .. {ws.y_range_m[1]:+.3f}", f"+/-{table.max_position_m[1]}"),
        (
            "Z position (m)",
            f"{ws.z_range_m[0]:.3f} .. {ws.z_range_m[1]:.3f} (+/-{0.5 * (ws.z_range_m[1] - ws.z_range_m[0]):.3f} about {zmid:.3f})",
            f"+/-{table.max_position_m[2]}",
        ),
    ]
    for i, a in enumerate("XYZ"):
        rows.append((f"{a} velocity (m/s), stages at q_max", f"+/-{ws.velocity_m_s[i]:.3f}", f"+/-{table.max_velocity_m_s[i]}"))
    for i, a in enumerate("XYZ"):
        rows.append(
            (f"{a} acceleration (m/s^2), 4.9 m/s^2 stages", f"+/-{ws.acceleration_m_s2[i]:.2f}", f"+/-{table.max_acceleration_m_s2[i]}")
        )
    m = ws.mechanical
    at = (m.stage_min_m, m.stage_min_m, m.stage_max_m)
    for i, a in enumerate(("roll", "pitch", "yaw")):
        rows.append(
            (
                f"{a} rate (deg/s), stages at {at[i]} m",
                f"+/-{deg(ws.angular_rate_rad_s[i]):.1f} (best {deg(ws.best_angular_rate_rad_s[i]):.1f} at {ws.best_angular_rate_at_q_m[i]:.3f} m)",
                f"+/-{table.max_angular_rate_deg_s[i]}",
            )
        )
    rows.append(("roll / pitch / yaw range (deg)", "unlimited / +/-90 (Euler singularity) / unlimited", "+/-180 / +/-90 / +/-180"))
    return rows


@lru_cache(maxsize=8)
def inscribed_box(mech: MechanicalParams = MechanicalParams(), margin: float = 0.95) -> tuple[float, float, float]:
    """Half-extents (m) of a box centred on the neutral point that lies inside the reachable
    workspace: the per-axis reach from neutral, scaled down (bisection) until every point of a
    grid on the box surface is reachable, then by `margin`."""
    g = geometry(mech)
    ws = compute_workspace(mech)
    n = np.array(ws.neutral_m)
    reach = np.array(
        [
            min(n[0] - ws.x_range_m[0], ws.x_range_m[1] - n[0]),
            min(n[1] - ws.y_range_m[0], ws.y_range_m[1] - n[1]),
            min(n[2] - ws.z_range_m[0], ws.z_range_m[1] - n[2]),
        ]
    )
    u = np.linspace(-1.0, 1.0, 9)
    grid = np.array([(a, b, c) for a in u for b in u for c in u if max(abs(a), abs(b), abs(c)) == 1.0])

    def fits(s: float) -> bool:
        for p in grid:
            q = stage_positions(g, n + s * reach * p)
            if not (np.all(np.isfinite(q)) and np.all((q >= mech.stage_min_m) & (q <= mech.stage_max_m))):
                return False
        return True

    lo, hi = 0.0, 1.0
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if fits(mid) else (lo, mid)
    box = margin * lo * reach
    return (float(box[0]), float(box[1]), float(box[2]))
