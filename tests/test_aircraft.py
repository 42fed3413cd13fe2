"""aircraft/: the JSBSim adapter, maneuver files and the mode fit."""

import math
import os

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from aircraft.jsbsim_source import FlightError, _commands, check_finite, jsbsim_trajectory, known_aircraft
from aircraft.maneuver import ControlInput, ManeuverError, builtin_maneuvers, load_maneuver, resolve
from aircraft.modes import fit_mode
from aircraft.properties import CATALOG
from aircraft.trajectory import continuous, quaternions_from_matrices


@pytest.fixture(scope="module")
def phugoid():
    m = resolve("phugoid").with_overrides(duration_s=70.0)
    return m, jsbsim_trajectory(m)


@pytest.fixture(scope="module")
def dutch_roll():
    m = resolve("dutch-roll").with_overrides(duration_s=20.0)
    return m, jsbsim_trajectory(m)


def test_catalog_converts_imperial_to_si():
    assert CATALOG["north"].to_si == pytest.approx(0.3048)
    assert CATALOG["ic_calibrated_airspeed"].to_si == pytest.approx(0.514444)
    assert all(p.path.count("/") >= 1 for p in CATALOG.values())


def test_commands_equal_the_per_step_sum():
    inputs = [ControlInput("rudder", 0.0, 0.25, 0.1), ControlInput("rudder", 0.1, 1.0 / 3.0, -0.3), ControlInput("rudder", 0.5, 0.5, 1.0)]
    n, rate = 100, 120.0
    want = [(0.02 + sum(i.value for i in inputs if i.start_s <= k / rate < i.stop_s)) / 0.3048 for k in range(n)]
    assert _commands(0.02, inputs, 0.3048, n, rate) == want
    assert _commands(0.02, [], 1.0, 3, rate) == [0.02] * 3


def test_builtins_and_aircraft_list():
    assert set(builtin_maneuvers()) == {"phugoid", "dutch-roll", "loop", "split-s", "slow-roll", "fighter-roll", "hard-loop", "spin-entry", "turn"}
    assert {"c172x", "737", "f16"} <= set(known_aircraft())


def test_phugoid_period_matches_notes(phugoid):
    m, tr = phugoid
    fit = fit_mode(tr, m.mode_name, m.mode_signal, m.mode_fit_from_s)
    assert fit.period_s == pytest.approx(32.2, rel=0.15)
    assert 0.05 < fit.damping_ratio < 0.2


def test_dutch_roll_period_matches_notes(dutch_roll):
    m, tr = dutch_roll
    fit = fit_mode(tr, m.mode_name, m.mode_signal, m.mode_fit_from_s)
    assert fit.period_s == pytest.approx(2.83, rel=0.15)
    assert 0.08 < fit.damping_ratio < 0.25


def test_trajectory_is_si_and_consistent(phugoid):
    _, tr = phugoid
    assert tr.rate_hz == pytest.approx(120.0)
    assert np.all(np.diff(tr.time_s) > 0)
    f = tr.specific_force_body_m_s2
    assert -11.5 < np.mean(f[:, 2]) < -8.5  # about -g in m/s^2, not ft/s^2
    assert np.ptp(tr.airspeed_m_s) > 2.0  # the 10 ft/s perturbation oscillates
    _assert_attitude_and_rates_agree(tr)
    # the body rates' derivatives are JSBSim's own
    fd = np.gradient(tr.body_rates_rad_s[:, 1], tr.time_s)
    np.testing.assert_allclose(tr.body_accel_rad_s2[100:-100, 1], fd[100:-100], atol=2e-3)


def _assert_attitude_and_rates_agree(tr) -> None:
    """The attitude (JSBSim's direction-cosine matrix) turns by the body rates (JSBSim's p, q, r):
    log(q_k* q_k+1) / dt is their mean over the step; and it is sign-continuous."""
    q = tr.quaternion_wxyz
    assert np.all(np.einsum("ij,ij->i", q[1:], q[:-1]) > 0.99)
    r = Rotation.from_quat(q, scalar_first=True)
    step = (r[:-1].inv() * r[1:]).as_rotvec() / np.diff(tr.time_s)[:, None]
    mean = 0.5 * (tr.body_rates_rad_s[1:] + tr.body_rates_rad_s[:-1])
    np.testing.assert_allclose(step[10:], mean[10:], atol=2e-3 + 0.02 * np.max(np.abs(mean)))


def test_a_loop_through_the_vertical_keeps_its_attitude():
    """The f16 loop passes pitch +/-90 deg: the attitude stays a continuous rotation (JSBSim's own
    Euler angles force yaw to 0 there, but they are not used), consistent with the body rates."""
    tr = jsbsim_trajectory(resolve("loop"))
    pitch = np.degrees(tr.euler_rad[:, 1])
    assert pitch.max() > 85 and pitch.min() < -85
    up = Rotation.from_quat(tr.quaternion_wxyz, scalar_first=True).apply([0.0, 0.0, -1.0])  # the aircraft's body up, in NED
    assert up[:, 2].max() > 0.95  # upside down at the top of the loop (body up points down)
    _assert_attitude_and_rates_agree(tr)


def test_jsbsim_is_quiet_and_writes_nothing(tmp_path, capfd, monkeypatch):
    monkeypatch.chdir(tmp_path)
    jsbsim_trajectory(resolve("dutch-roll").with_overrides(duration_s=2.0))
    out, _ = capfd.readouterr()
    assert out == "" and os.listdir(tmp_path) == []


def test_unknown_aircraft_and_failed_trim():
    with pytest.raises(FlightError, match="unknown aircraft 'nope'"):
        jsbsim_trajectory(resolve("phugoid").with_overrides(aircraft="nope"))
    with pytest.raises(FlightError, match="does not trim"):
        jsbsim_trajectory(resolve("phugoid").with_overrides(altitude_ft=25000.0, duration_s=5.0))


def test_other_aircraft_fly():
    tr = jsbsim_trajectory(resolve("dutch-roll").with_overrides(aircraft="737", altitude_ft=20000.0, airspeed_kcas=280.0, duration_s=30.0))
    fit = fit_mode(tr, "dutch roll", "beta", 2.5)
    assert fit.period_s == pytest.approx(3.2, rel=0.15)


def test_divergence_is_reported():
    rec = np.zeros((10, 3))
    rec[6, 1] = math.nan
    with pytest.raises(FlightError, match="diverged"):
        check_finite(rec, np.ones((10, 4)), 120.0)


GOOD = """name = "m"
aircraft = "c172x"
duration_s = 10.0
[initial]
altitude_ft = 4000.0
[mode]
signal = "beta"
"""


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (GOOD.replace("duration_s = 10.0", 'duration_s = "ten"'), ":3: duration_s must be a number"),
        (GOOD.replace("altitude_ft = 4000.0", "altitude_ft = 4000.0\nspeed = 3"), ":6: [initial]: unknown key 'speed' (known: altitude_ft, airspeed_kcas"),
        (GOOD.replace('signal = "beta"', 'signal = "gamma"'), ":7: [mode]: signal must be one of airspeed, theta, phi, beta, r, got 'gamma'"),
        (GOOD + '[[inputs]]\ncontrol = "flaps"\nstart_s = 1\nstop_s = 2\nvalue = 0.1\n', ":9: [[inputs]] 1: control must be one of"),
        (GOOD.replace('aircraft = "c172x"\n', ""), "missing key 'aircraft'"),
        (GOOD.replace("[mode]", "[mode"), "line 6"),
    ],
)
def test_bad_maneuver_files_name_the_line(tmp_path, text, message):
    p = tmp_path / "m.toml"
    p.write_text(text)
    with pytest.raises(ManeuverError, match="m.toml") as info:
        load_maneuver(p)
    assert message in str(info.value)


def test_out_of_range_overrides():
    with pytest.raises(ManeuverError, match="--airspeed"):
        resolve("phugoid").with_overrides(airspeed_kcas=5000.0)


def test_mode_fit_on_a_too_short_flight_is_a_message(dutch_roll):
    m, tr = dutch_roll
    with pytest.raises(ValueError, match="fly longer"):
        fit_mode(tr, m.mode_name, m.mode_signal, 100.0)


def test_quaternions_from_matrices_are_continuous():
    r = Rotation.from_rotvec(np.outer(np.linspace(0, 6 * math.pi, 500), [0.3, -0.5, 0.8]))  # three turns: w changes sign
    q = quaternions_from_matrices(r.as_matrix())
    assert Rotation.from_quat(q, scalar_first=True).approx_equal(r, atol=1e-12).all()
    assert np.all(np.einsum("ij,ij->i", q[1:], q[:-1]) > 0) and np.allclose(np.linalg.norm(q, axis=1), 1.0)
    flipped = q * np.where(np.arange(500) % 3 == 1, -1.0, 1.0)[:, None]
    np.testing.assert_array_equal(continuous(flipped), q)
