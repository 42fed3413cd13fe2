"""The attitude kernels against scipy's Rotation on random rotations, and the Euler-edge helpers."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from smp_flightsim.geometry import attitude as att

RNG = np.random.default_rng(11)
QUATS = Rotation.random(200, random_state=12).as_quat(scalar_first=True)


def _rot(q: np.ndarray) -> Rotation:
    return Rotation.from_quat(q, scalar_first=True)


def test_product_rotation_and_matrix_agree_with_scipy():
    out, v_out, r = np.empty(4), np.empty(3), np.empty((3, 3))
    for a, b in zip(QUATS[:100], QUATS[100:]):
        att.conj_mul_into(a, b, out)
        assert _rot(out).approx_equal(_rot(a).inv() * _rot(b), atol=1e-12)
        v = RNG.normal(size=3)
        att.rotate_into(a, v, v_out)
        np.testing.assert_allclose(v_out, _rot(a).apply(v), atol=1e-12)
        att.rotate_inv_into(a, v, v_out)
        np.testing.assert_allclose(v_out, _rot(a).inv().apply(v), atol=1e-12)
        att.matrix_into(a, r)
        np.testing.assert_allclose(r, _rot(a).as_matrix(), atol=1e-12)


def test_exp_log_and_errors_agree_with_scipy():
    out, v = np.empty(4), np.empty(3)
    identity = np.array([1.0, 0.0, 0.0, 0.0])
    for q in QUATS:
        angle = att.log_into(q, v)
        np.testing.assert_allclose(v, _rot(q).as_rotvec(), atol=1e-12)
        assert angle == pytest.approx(_rot(q).magnitude(), abs=1e-12)
        att.step_into(identity, v, out)  # exp(v)
        assert _rot(out).approx_equal(_rot(q), atol=1e-12)
    for tiny in (0.0, 1e-10, 3e-9):  # the series below 1e-8 rad
        rv = np.array([tiny, -0.5 * tiny, 0.25 * tiny])
        att.step_into(identity, rv, out)
        att.log_into(out, v)
        np.testing.assert_allclose(v, rv, rtol=1e-9, atol=1e-20)
    for a, b in zip(QUATS[:100], QUATS[100:]):
        e = _rot(a).inv() * _rot(b)
        assert att.error_into(a, b, v) == pytest.approx(e.magnitude(), abs=1e-12)
        np.testing.assert_allclose(v, e.as_rotvec(), atol=1e-11)
        assert att.geodesic(a, b) == pytest.approx(e.magnitude(), abs=1e-12)
        assert att.geodesic(a, -b) == pytest.approx(e.magnitude(), abs=1e-12)  # q and -q are one rotation


def test_step_integrates_a_constant_body_rate():
    q = QUATS[0].copy()
    w = np.array([0.3, -0.2, 0.5])
    dt = 1e-3
    for _ in range(1000):
        att.step_into(q, w * dt, q)
    assert _rot(q).approx_equal(_rot(QUATS[0]) * Rotation.from_rotvec(w), atol=1e-12)


def test_hysteresis_keeps_its_way_round_past_180_deg():
    q = np.array([1.0, 0, 0, 0])
    e = np.empty(3)
    h = 1.0
    for deg in (170.0, 185.0, 200.0, 210.0):  # the desired attitude rolls on past 180 deg
        q_d = Rotation.from_euler("x", deg, degrees=True).as_quat(scalar_first=True)
        h = att.error_hysteresis_into(q, q_d, h, 0.3, e)
        assert e[0] == pytest.approx(math.radians(deg), abs=1e-9)  # still the positive way
    q_d = Rotation.from_euler("x", 240.0, degrees=True).as_quat(scalar_first=True)
    h = att.error_hysteresis_into(q, q_d, h, 0.3, e)
    assert e[0] == pytest.approx(math.radians(-120.0), abs=1e-9)  # beyond 2 acos(-0.3): the short way
    assert att.error_into(q, Rotation.from_euler("x", 185.0, degrees=True).as_quat(scalar_first=True), e) == pytest.approx(math.radians(175.0))


def test_euler_conversions_round_trip_and_stay_continuous():
    out, eu = np.empty(4), np.empty(3)
    for q in QUATS:
        ref = _rot(q).as_euler("ZYX")  # yaw, pitch, roll
        att.euler_into(q, np.zeros(3), eu)
        np.testing.assert_allclose(eu, ref[::-1], atol=1e-9)
        att.from_euler_into(eu[0], eu[1], eu[2], out)
        assert _rot(out).approx_equal(_rot(q), atol=1e-12)
    yaw = np.radians(np.arange(0.0, 1000.0, 7.0))  # several turns of yaw
    quats = att.quaternions_from_euler(np.column_stack([0.1 * np.ones_like(yaw), 0.2 * np.ones_like(yaw), yaw]))
    assert np.all(np.einsum("ij,ij->i", quats[1:], quats[:-1]) > 0)
    np.testing.assert_allclose(att.euler_series(quats, np.zeros(3))[:, 2], yaw, atol=1e-12)
    lock = Rotation.from_euler("ZYX", [0.7, math.pi / 2, 0.2]).as_quat(scalar_first=True)  # pitch exactly +90 deg
    att.euler_into(lock, np.array([0.0, 0.0, 0.7]), eu)
    att.from_euler_into(eu[0], eu[1], eu[2], out)
    assert _rot(out).approx_equal(_rot(lock), atol=1e-9) and eu[2] == pytest.approx(0.7)
    lock = Rotation.from_euler("ZYX", [0.7, -math.pi / 2, 0.2]).as_quat(scalar_first=True)
    att.euler_into(lock, np.array([0.0, 0.0, -0.4]), eu)
    att.from_euler_into(eu[0], eu[1], eu[2], out)
    assert _rot(out).approx_equal(_rot(lock), atol=1e-9) and eu[2] == pytest.approx(-0.4)


def test_euler_rate_maps_and_the_generalised_torque():
    w, back, cpl = np.empty(3), np.empty(3), np.empty(3)
    for _ in range(50):
        phi, theta = RNG.uniform(-3, 3), RNG.uniform(-1.4, 1.4)
        rates = RNG.normal(size=3)
        att.body_from_euler_rates_into(phi, theta, rates, w)
        att.euler_rates_from_body_into(phi, theta, w, back)
        np.testing.assert_allclose(back, rates, atol=1e-10)
        # omega_dot = E eta_ddot + E_dot eta_dot, by differencing omega along a path
        eta = np.array([phi, theta, 0.3])
        acc = RNG.normal(size=3)
        h = 1e-6
        plus, minus = np.empty(3), np.empty(3)
        att.body_from_euler_rates_into(*(eta + h * rates)[:2], rates + h * acc, plus)
        att.body_from_euler_rates_into(*(eta - h * rates)[:2], rates - h * acc, minus)
        att.euler_rate_coupling_into(phi, theta, rates, cpl)
        e_acc = np.empty(3)
        att.body_from_euler_rates_into(phi, theta, acc, e_acc)
        np.testing.assert_allclose((plus - minus) / (2 * h), e_acc + cpl, atol=1e-6)
        # the same power: tau . omega = u . eta_dot
        u, tau = RNG.normal(size=3), np.empty(3)
        att.generalised_to_body_torque_into(phi, theta, u, tau)
        assert tau @ w == pytest.approx(u @ rates, rel=1e-9, abs=1e-12)
