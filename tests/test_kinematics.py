"""Kinematics, Eq. (1): geometry, Jacobians, inverse kinematics and Table II's rates."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from smp_flightsim.geometry import attitude as att
from smp_flightsim.model import kinematics as k
from smp_flightsim.model.params import MechanicalParams

MECH = MechanicalParams()
G = k.geometry(MECH)
RNG = np.random.default_rng(7)
STAGES = RNG.uniform(MECH.stage_min_m, MECH.stage_max_m, size=(50, 3))


def wheel_centres(q: np.ndarray) -> np.ndarray:
    return np.array([[q[i] * G.cos_a[i], q[i] * G.sin_a[i], G.wheel_height] for i in range(3)])


@pytest.mark.parametrize("q", STAGES[:20])
def test_p0_is_circumcentre_and_wheels_equidistant(q):
    p0 = k.cockpit_position(G, q)
    c = wheel_centres(q)
    horizontal = np.linalg.norm(c[:, :2] - p0[:2], axis=1)
    assert np.ptp(horizontal) < 1e-12  # circumcentre of the wheel centres
    dist = np.linalg.norm(c - p0, axis=1)
    np.testing.assert_allclose(dist, MECH.contact_distance_m, rtol=0, atol=1e-12)


def test_printed_z_typo_would_lift_the_sphere_off_the_wheels():
    q = np.array([0.3, 0.6, 0.5])
    p0 = k.cockpit_position(G, q)
    z_printed = G.wheel_height + math.sqrt(G.contact_distance**2 - (p0[0] - q[0]) ** 2 + p0[1] ** 2)
    d = np.linalg.norm(wheel_centres(q) - np.array([p0[0], p0[1], z_printed]), axis=1)
    assert np.all(np.abs(d - MECH.contact_distance_m) > 1e-3)


@pytest.mark.parametrize("q", STAGES[20:35])
def test_position_jacobian_matches_finite_differences(q):
    m = k.position_jacobian(G, q, k.cockpit_position(G, q))
    eps = 1e-6
    fd = np.column_stack([(k.cockpit_position(G, q + eps * e) - k.cockpit_position(G, q - eps * e)) / (2 * eps) for e in np.eye(3)])
    np.testing.assert_allclose(m, fd, atol=1e-8)


@pytest.mark.parametrize("q", STAGES[35:])
def test_inverse_kinematics_round_trip(q):
    np.testing.assert_allclose(k.stage_positions(G, k.cockpit_position(G, q)), q, atol=1e-12)


def test_inverse_kinematics_unreachable_is_nan():
    assert np.all(np.isnan(k.stage_positions(G, np.array([0.0, 0.0, 0.2]))))


def _max_rate_deg_s(q_stage: float, axis: int) -> float:
    parts = k.jacobian_parts(G, np.array([q_stage] * 3 + [0.0] * 3))
    wr = np.linalg.solve(parts.wheel, np.eye(3)[axis])
    return math.degrees(MECH.wheel_rate_max_rad_s / np.abs(wr).max())


@pytest.mark.parametrize(("q_stage", "axis", "table_ii"), [(0.285, 0, 32.3), (0.285, 1, 37.4), (0.745, 2, 57.6)])
def test_table_ii_angular_rates(q_stage, axis, table_ii):
    assert _max_rate_deg_s(q_stage, axis) == pytest.approx(table_ii, abs=0.05)


def test_the_papers_euler_rate_matrix_is_e_inverse_r_transpose():
    """Eq. (1)'s [T] (base-frame angular velocity -> ZYX Euler rates) is E^-1 R^T: the body-form
    Jacobian turned into Euler rates is the paper's J, away from +/-90 deg pitch."""
    rng = np.random.default_rng(4)
    q = np.array([0.4, 0.6, 0.5, 0.1, 0.2, 0.3])
    qd = np.array([0.1, -0.2, 0.05, 1.0, -2.0, 0.5])
    parts = k.jacobian_parts(G, q)
    for _ in range(20):
        phi, theta, psi = rng.uniform(-3, 3), rng.uniform(-1.4, 1.4), rng.uniform(-3, 3)
        st, ct, sp, cp = math.sin(theta), math.cos(theta), math.sin(psi), math.cos(psi)
        t = np.array([[cp / ct, sp / ct, 0.0], [-sp, cp, 0.0], [st * cp / ct, st * sp / ct, 1.0]])  # the paper's [T]
        quat = Rotation.from_euler("ZYX", [psi, theta, phi]).as_quat(scalar_first=True)
        body = k.pose_rates(parts, quat, qd)[3:6]
        euler_rates = np.empty(3)
        att.euler_rates_from_body_into(phi, theta, body, euler_rates)
        np.testing.assert_allclose(euler_rates, t @ (parts.coupling @ qd[0:3] + parts.wheel @ qd[3:6]), atol=1e-12)


def test_coupling_at_symmetric_stages():
    """1 m/s of X at q = 0.515 rolls the cockpit at +1.33 rad/s about Y (docs/paper-notes.md, The coupling N_T); Z motion none."""
    q = np.array([0.515] * 3 + [0.0] * 3)
    parts = k.jacobian_parts(G, q)
    per_x = parts.coupling @ np.linalg.solve(parts.m, np.array([1.0, 0.0, 0.0]))
    assert per_x[1] == pytest.approx(1.3306, abs=1e-3)
    assert abs(per_x[0]) < 1e-12 and abs(per_x[2]) < 1e-12
    per_z = parts.coupling @ np.linalg.solve(parts.m, np.array([0.0, 0.0, 1.0]))
    np.testing.assert_allclose(per_z, 0.0, atol=1e-12)


@pytest.mark.parametrize("euler_zyx", [(1.0, 0.2, 0.3), (0.4, math.pi / 2, -2.0), (3.0, -math.pi / 2, 2.9), (-1.0, 0.3, math.pi)])
def test_jacobian_inverse_round_trip_at_any_attitude(euler_zyx):
    q = np.array([0.4, 0.6, 0.5, 0.1, 0.2, 0.3])
    quat = Rotation.from_euler("ZYX", euler_zyx).as_quat(scalar_first=True)  # including pitch +/-90 deg
    parts = k.jacobian_parts(G, q)
    qd = np.array([0.1, -0.2, 0.05, 1.0, -2.0, 0.5])
    v = k.pose_rates(parts, quat, qd)
    np.testing.assert_allclose(k.jacobian(G, q, quat) @ qd, v, atol=1e-14)
    np.testing.assert_allclose(k.joint_rates(parts, quat, v), qd, atol=1e-12)
    r = Rotation.from_quat(quat, scalar_first=True)
    np.testing.assert_allclose(r.apply(v[3:6]), parts.coupling @ qd[0:3] + parts.wheel @ qd[3:6], atol=1e-14)  # base-frame rate
