"""cueing/: the washout filter, smooth limits and the washout stage."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cueing.filters import controllable_form, translation_filter, zero_order_hold
from cueing.limits import TranslationLimits, soft_limit
from cueing.washout import (
    CueSample,
    Washout,
    WashoutFileError,
    WashoutParams,
    heading_rad,
    load_washout_params,
    run_batch,
    velocity_gain,
    washout_params_from_dict,
)

DT = 0.02
LIMITS = TranslationLimits((0.1, 0.1, 0.04), (0.5, 0.58, 0.57), (4.9, 5.7, 2.5))
G = 9.80665


def level(t: float, accel_ned=(0.0, 0.0, 0.0), euler=(0.0, 0.0, 0.0), rates=(0.0, 0.0, 0.0)) -> CueSample:
    """A sample at ZYX attitude `euler` (roll, pitch, yaw) with body rates `rates` whose inertial
    acceleration is accel_ned: specific force f = R^T (a - g)."""
    r = Rotation.from_euler("ZYX", euler[::-1]).as_matrix()
    f = r.T @ (np.asarray(accel_ned) - np.array([0.0, 0.0, G]))
    return CueSample(r, f, G, np.asarray(rates, dtype=float), np.zeros(3))


def _euler(quat: np.ndarray) -> np.ndarray:
    return Rotation.from_quat(quat, scalar_first=True).as_euler("ZYX")[:, ::-1]


def test_filter_outputs_are_consistent_derivatives():
    f = translation_filter(2.5, 1.0, 0.25, DT)
    x = np.zeros(f.order)
    ys = []
    for k in range(1000):
        u = math.sin(0.7 * k * DT) + (2.0 if k >= 100 else 0.0)  # a sine and a step: a fast onset
        ys.append(f.c @ x + f.d * u)
        x = f.a @ x + f.b * u
    y = np.array(ys)
    np.testing.assert_allclose(np.gradient(y[:, 0], DT)[5:95], y[5:95, 1], atol=2e-4)  # (before the step)
    # the acceleration output is the velocity's change over the step its held input drives, exactly
    np.testing.assert_allclose(np.diff(y[:, 1]), y[:-1, 2] * DT, rtol=0, atol=1e-12)
    assert np.max(np.abs(y[:, 2])) > 1.0  # (the step moved it)


def test_sustained_acceleration_returns_to_neutral():
    w = Washout(WashoutParams(scale=(1, 1, 1)), LIMITS, DT)
    samples = [level(k * DT, accel_ned=(0.3 if k * DT > 1 else 0.0, 0, 0)) for k in range(int(60 / DT))]
    res = run_batch(w, samples)
    x = res.pose[:, 0]
    assert x.max() > 0.02  # the onset is cued
    assert abs(x[-1]) < 1e-3 and abs(res.rate[-1, 0]) < 1e-3  # and washed out
    assert np.max(np.abs(np.diff(res.rate[:, 0]))) < 0.01  # no velocity steps


def test_level_flight_gives_no_false_heave():
    w = Washout(WashoutParams(), LIMITS, DT)
    res = run_batch(w, [level(k * DT, euler=(0.1, 0.05, 1.0)) for k in range(200)])
    np.testing.assert_allclose(res.pose[:, 0:3], 0.0, atol=1e-9)


def test_rotation_passes_one_to_one_with_heading_offset():
    w = Washout(WashoutParams(), LIMITS, DT)
    samples = [level(k * DT, euler=(0.2, 0.1, 2.0 + 0.01 * k), rates=(0.1, 0.2, 0.5)) for k in range(50)]
    res = run_batch(w, samples)
    e = _euler(res.pose[:, 3:7])
    assert e[0, 2] == pytest.approx(0.0)
    np.testing.assert_allclose(e[:, 0], 0.2)
    np.testing.assert_allclose(e[:, 1], -0.1)  # nose up is negative pitch in the base frame (Z up)
    assert e[-1, 2] == pytest.approx(-0.49)
    np.testing.assert_allclose(res.rate[:, 3:6], np.tile([0.1, -0.2, -0.5], (50, 1)))  # body rates turned by F = diag(1, -1, -1)


def test_rotation_through_the_vertical_and_inverted_is_the_aircrafts():
    """A loop (pitch through +/-90 deg and over the top) and a roll through 180 deg: the platform's
    attitude is F R_ac F exactly at every sample, sign-continuous, with no flips anywhere."""
    w = Washout(WashoutParams(), LIMITS, DT)
    n = 1000
    loop = Rotation.from_euler("ZY", [0.7, 0.0]) * Rotation.from_rotvec(np.outer(np.linspace(0, 2 * math.pi, n), [0.0, 1.0, 0.0]))
    roll = Rotation.from_rotvec(np.outer(np.linspace(0, 2 * math.pi, n), [1.0, 0.0, 0.0]))
    for r in (loop, roll):
        samples = [CueSample(m, m.T @ np.array([0.0, 0.0, -G]), G, np.zeros(3), np.zeros(3)) for m in r.as_matrix()]
        res = run_batch(w, samples)
        flip = np.diag([1.0, -1.0, -1.0])
        turn = Rotation.from_euler("z", -heading_rad(r.as_matrix()[0])).as_matrix()
        want = Rotation.from_matrix(flip @ turn @ r.as_matrix() @ flip)
        assert Rotation.from_quat(res.pose[:, 3:7], scalar_first=True).approx_equal(want, atol=1e-12).all()
        assert np.all(np.einsum("ij,ij->i", res.pose[1:, 3:7], res.pose[:-1, 3:7]) > 0.999)  # neighbours a small rotation apart


@pytest.mark.parametrize(
    ("pitch", "expected"), [(0.3, 1.1), (math.pi / 2, 1.1 - 0.4), (-math.pi / 2, 1.1 + 0.4)]  # at +/-90 deg: where the belly / back faces
)
def test_heading(pitch, expected):
    assert heading_rad(Rotation.from_euler("ZYX", [1.1, pitch, 0.4]).as_matrix()) == pytest.approx(expected, abs=1e-9)


def test_the_velocity_limit_holds_for_the_worst_input():
    """The input clip is the velocity limit over the filter's l1 gain: a bang-bang input at the
    clip, switching where it drives the velocity hardest, stays within the velocity limit."""
    limits = TranslationLimits((10.0, 10.0, 10.0), (0.2, 0.3, 0.5), (4.9, 5.7, 2.5))
    w = Washout(WashoutParams(scale=(1, 1, 1)), limits, DT)
    gain = velocity_gain(w.filt, 8000)
    np.testing.assert_allclose(w.input_limit, np.minimum([4.9, 5.7, 2.5], np.array([0.2, 0.3, 0.5]) / gain))
    h = np.array([(w.filt.c[1] @ np.linalg.matrix_power(w.filt.a, k) @ w.filt.b) for k in range(3000)])
    worst = -np.sign(h[::-1])  # the input that maximises the velocity at the last sample
    samples = [level(k * DT, accel_ned=(100.0 * worst[k], -100.0 * worst[k], -100.0 * worst[k])) for k in range(3000)]
    res = run_batch(w, samples)
    assert np.all(np.abs(res.rate[:, 0:3]) <= np.array([0.2, 0.3, 0.5]) + 1e-9)
    assert np.max(np.abs(res.rate[:, 0])) > 0.19  # and the bound is nearly reached


def test_position_limit_is_smooth_and_respected():
    w = Washout(WashoutParams(scale=(1, 1, 1)), LIMITS, DT)
    samples = [level(k * DT, accel_ned=(0, 0, 3.0 * math.sin(1.0 * k * DT))) for k in range(1500)]
    res = run_batch(w, samples)
    assert np.max(np.abs(res.pose[:, 2])) < 0.04
    assert np.max(np.abs(res.pose[:, 2])) > 0.03  # the limiter is active
    np.testing.assert_allclose(np.gradient(res.pose[:, 2], DT)[5:-5], res.rate[5:-5, 2], atol=5e-3)


def test_soft_limit_derivatives():
    t = np.linspace(0, 5, 2001)
    x, xd, xdd = 0.2 * np.sin(t), 0.2 * np.cos(t), -0.2 * np.sin(t)
    y, yd, ydd = soft_limit(x, xd, xdd, np.array(0.1))
    np.testing.assert_allclose(np.gradient(y, t)[2:-2], yd[2:-2], atol=1e-4)
    np.testing.assert_allclose(np.gradient(yd, t)[2:-2], ydd[2:-2], atol=1e-3)


def test_streaming_equals_batch():
    w = Washout(WashoutParams(), LIMITS, DT)
    samples = [level(k * DT, accel_ned=(0.5 * math.sin(0.3 * k * DT), 0.2, 0.1), euler=(0.02 * k, 0.3 - 0.01 * k, 0.3)) for k in range(300)]
    batch = run_batch(w, samples)
    state = w.initial_state(samples[0])
    for k, s in enumerate(samples):
        out, state = w.step(state, s)
        assert np.allclose(out.pose, batch.pose[k], rtol=0, atol=1e-15) and np.array_equal(out.accel, batch.accel[k])


def test_params_from_file_dict():
    p = washout_params_from_dict({"scale": [0.5, 0.4, 0.3], "omega_b_rad_s": 0})
    assert p.scale == (0.5, 0.4, 0.3) and p.omega_b_rad_s is None
    with pytest.raises(ValueError, match="unknown key 'gain' \\(known: scale, omega_n_rad_s"):
        washout_params_from_dict({"gain": 1})
    with pytest.raises(ValueError):
        WashoutParams(omega_n_rad_s=-1.0)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("zeta = 0.7\nscale = [0.5, 0.5]\n", ":2: scale must be a list of 3 finite numbers, got [0.5, 0.5]"),
        ("heading_offset = 1\n", ":1: heading_offset must be true or false, got 1"),
        ("zeta = -1.0\n", ": washout omega_n must lie in (0, 100) rad/s and zeta in (0, 10)"),  # WashoutParams' own check
        ("zeta = = 1\n", "(at line 1, column 8)"),
    ],
)
def test_a_bad_washout_file_is_one_line_naming_it(tmp_path, text, message):
    path = tmp_path / "w.toml"
    path.write_text(text)
    with pytest.raises(WashoutFileError) as info:
        load_washout_params(path)
    assert str(info.value).startswith(str(path)) and message in str(info.value) and "\n" not in str(info.value)


def test_a_washout_file_overrides_its_base(tmp_path):
    path = tmp_path / "w.toml"
    path.write_text("omega_b_rad_s = false\nheading_offset = false\n")
    p = load_washout_params(path, WashoutParams(zeta=0.8))
    assert (p.zeta, p.omega_b_rad_s, p.heading_offset, p.scale) == (0.8, None, False, WashoutParams().scale)


@pytest.mark.parametrize("omega_n, zeta, omega_b, dt", [(2.5, 1.0, 0.5, 0.02), (1.0, 0.7, None, 0.02), (3.0, 0.5, 0.2, 0.001)])
def test_filter_design_is_scipy_signals(omega_n, zeta, omega_b, dt):
    from scipy import signal

    den = np.array([1.0, 2 * zeta * omega_n, omega_n**2])
    num = np.array([1.0])
    if omega_b is not None:
        den, num = np.polymul(den, [1.0, omega_b]), np.array([1.0, 0.0])
    a, b, c, _ = signal.tf2ss(num, den)
    mine = controllable_form(num, den)
    assert all(np.array_equal(x, y) for x, y in zip(mine, (a, b[:, 0], c[0])))
    ad, bd, *_ = signal.cont2discrete((a, b, c, np.zeros((1, 1))), dt, method="zoh")
    ad2, bd2 = zero_order_hold(*mine[:2], dt)
    assert np.array_equal(ad, ad2) and np.array_equal(bd[:, 0], bd2)
    f = translation_filter(omega_n, zeta, omega_b, dt)
    assert np.array_equal(f.a, ad2) and np.array_equal(f.b, bd2)


def test_the_platform_quaternion_is_the_frame_change_of_the_aircraft_attitude():
    """q_d = (t_w, t_x, -t_y, -t_z), t = q_z(psi_0)* q_ac, is R_d = F Rz(psi_0)^T R_ac F."""
    from scipy.spatial.transform import Rotation

    from cueing.washout import platform_attitude, platform_quaternion

    r = Rotation.random(200, random_state=3)
    flip = np.diag([1.0, -1.0, -1.0])
    for yaw0 in (0.0, 0.7, -2.9):
        c, s = np.cos(yaw0), np.sin(yaw0)
        turn = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
        expected = Rotation.from_matrix(flip @ turn @ r.as_matrix() @ flip)
        for got in (platform_attitude(r.as_matrix(), yaw0), platform_quaternion(r.as_quat(scalar_first=True), yaw0)):
            assert (expected.inv() * Rotation.from_quat(got, scalar_first=True)).magnitude().max() < 1e-12
