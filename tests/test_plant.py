"""The simulated plant: limits, uncertainties, sensors."""

import math

import numpy as np
import pytest

from smp_flightsim.geometry.attitude import geodesic
from smp_flightsim.model.params import MechanicalParams
from smp_flightsim.model.plant import InitialState, LimitFlag, NormalRows, PlantParams, SimulatedPlant, neutral_pose
from smp_flightsim.model.sensors import SensorParams
from smp_flightsim.model.uncertainty import (
    CoulombFriction,
    DynamicStep,
    KinematicStep,
    Uncertainty,
    WheelSlip,
    preset,
)

MECH = MechanicalParams()
HOLD_Z = np.array([0, 0, MECH.mass_kg * MECH.gravity_m_s2, 0, 0, 0.0])


def test_limits_never_exceeded_under_saturating_command():
    plant = SimulatedPlant(PlantParams(sensors=SensorParams.ideal()), seed=1)
    u = HOLD_Z + np.array([4000.0, -2500.0, 3000.0, 900.0, -700.0, 1200.0])
    limits = MECH.joint_rate_limits()
    seen = 0
    for k in range(3000):
        if k == 1500:
            u = HOLD_Z - np.array([4000.0, -2500.0, 3000.0, 900.0, -700.0, 1200.0])
        seen |= plant.advance(u, 1)
        b = plant.buffers
        assert np.all(np.abs(b.qd) <= limits * (1 + 1e-12))
        assert np.all(b.q[:3] >= MECH.stage_min_m) and np.all(b.q[:3] <= MECH.stage_max_m)
        assert np.all(np.isfinite(b.x))
    counts = plant.limit_counts()
    assert seen & LimitFlag.WHEEL1_RATE and seen & (LimitFlag.STAGE1_END | LimitFlag.STAGE2_END | LimitFlag.STAGE3_END)
    assert sum(counts.values()) > 100


def test_stage_rate_limit_counted():
    plant = SimulatedPlant(PlantParams(sensors=SensorParams.ideal()), seed=1)
    flags = plant.advance(HOLD_Z + np.array([0, 0, 20000.0, 0, 0, 0]), 100)
    assert flags & (LimitFlag.STAGE1_RATE | LimitFlag.STAGE2_RATE | LimitFlag.STAGE3_RATE)
    assert plant.limit_counts()["STAGE1_RATE"] > 0


def _coast(unc: Uncertainty, seconds: float, rate=(0, 0, 0, 0.2, 0, 0), n_sub=20):
    plant = SimulatedPlant(PlantParams(uncertainty=unc, sensors=SensorParams.ideal()), seed=0)
    plant.reset(InitialState(rate=rate))
    rows = []
    for _ in range(int(seconds * 50)):
        plant.advance(HOLD_Z, n_sub)
        rows.append((plant.time_s, plant.buffers.xd.copy(), plant.buffers.dk.copy(), plant.buffers.v.copy()))
    return rows


def test_kinematic_step_is_scheduled():
    step = math.radians(10)
    rows = _coast(Uncertainty((KinematicStep(start_s=1.0, value=(0, 0, 0, step, step, step)),)), 2.0, rate=(0,) * 6)
    before = [r for r in rows if r[0] < 1.0]
    after = [r for r in rows if r[0] >= 1.0]
    assert all(np.allclose(r[2], 0) for r in before)
    assert all(np.allclose(r[2][3:], step) for r in after)
    t, xd, dk, v = after[-1]
    np.testing.assert_allclose(xd - v, dk, atol=1e-15)  # x_dot = v + Delta_K: the cockpit slips


def test_coulomb_friction_decelerates_roll():
    rows = _coast(Uncertainty((CoulombFriction(torque=(0, 0, 0, 3.0, 0, 0)),)), 1.0)
    decel = (rows[0][3][3] - rows[-1][3][3]) / (rows[-1][0] - rows[0][0])
    assert decel == pytest.approx(3.0 / MECH.inertia_axial_kg_m2, rel=1e-3)


def test_dynamic_step_pushes_against_u():
    rows = _coast(Uncertainty((DynamicStep(value=(0, 0, 0, 6.0, 0, 0)),)), 1.0, rate=(0,) * 6)
    assert rows[-1][3][3] == pytest.approx(-6.0 / MECH.inertia_axial_kg_m2 * rows[-1][0], rel=1e-6)


def test_wheel_slip_scales_rotation():
    rows = _coast(Uncertainty((WheelSlip(fraction=(0.1, 0.1, 0.1)),)), 0.2)
    xd, v = rows[-1][1], rows[-1][3]
    assert xd[3] == pytest.approx(0.9 * v[3], rel=1e-9)


def test_rig_preset_runs_and_every_component_acts():
    rows = _coast(preset("rig"), 2.0)
    assert np.max(np.abs([r[2][3] for r in rows])) > 1e-4


def test_duplicate_components_rejected():
    with pytest.raises(ValueError, match="more than one"):
        Uncertainty((WheelSlip(), WheelSlip()))


def test_uncertainty_description_round_trip():
    u = preset("rig") + KinematicStep(start_s=3.0, value=(0, 0, 0, 0.1, 0, 0))
    assert Uncertainty.from_description(u.describe()) == u


def test_unknown_preset_names_choices():
    with pytest.raises(ValueError, match="choose from"):
        preset("nope")


def test_initial_pose_outside_workspace_rejected():
    plant = SimulatedPlant(PlantParams(), seed=0)
    with pytest.raises(ValueError, match="outside the workspace"):
        plant.reset(InitialState(pose=(0.0, 0.43, neutral_pose(MECH)[2], 1, 0, 0, 0)))
    with pytest.raises(ValueError, match="unit norm"):
        plant.reset(InitialState(pose=(*neutral_pose(MECH)[0:3], 1, 0.2, 0, 0)))
    with pytest.raises(ValueError, match="seven finite numbers"):
        plant.reset(InitialState(pose=(*neutral_pose(MECH)[0:3], 0, 0, 0)))


def test_encoder_quantisation_and_ideal_measurement():
    sensors = SensorParams(imu_angle_noise_rad=0, imu_rate_noise_rad_s=0, imu_angle_bias_rad=0, imu_rate_bias_rad_s=0, lowpass_hz=None)
    plant = SimulatedPlant(PlantParams(sensors=sensors), seed=0)
    plant.reset(InitialState(rate=(0.05, 0.0, 0.0, 0.1, 0.0, 0.0)))
    plant.advance(HOLD_Z, 37)
    b = plant.buffers
    stage_count = MECH.lead_m / 10000
    wheel_count = 2 * math.pi / (10000 * MECH.gear_ratio)
    err = np.abs(b.enc_pos - b.q)
    assert np.all(err[:3] <= stage_count / 2 + 1e-15) and np.all(err[3:] <= wheel_count / 2 + 1e-15)
    assert np.any(err > 0)
    pose, rate = np.empty(7), np.empty(6)
    plant.measure(pose, rate)
    np.testing.assert_allclose(pose[:3], b.x[:3], atol=1e-5)
    assert geodesic(pose[3:7], b.x[3:7]) < 0.02 * 0.05  # the AHRS holds its last 100 Hz sample (0.1 rad/s for up to 10 ms)
    np.testing.assert_allclose(rate[3:6], b.xd[3:6], atol=1e-12)  # a constant body rate


def test_noise_is_seeded():
    def run(seed):
        p = SimulatedPlant(PlantParams(uncertainty=preset("rig")), seed=seed)
        for _ in range(20):
            p.advance(HOLD_Z, 20)
        pose, rate = np.empty(7), np.empty(6)
        p.measure(pose, rate)
        return pose, p.buffers.x.copy()

    a, b, c = run(5), run(5), run(6)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert not np.array_equal(a[0], c[0])


def test_imu_rate_must_divide_plant_rate():
    with pytest.raises(ValueError, match="IMU rate"):
        SimulatedPlant(PlantParams(sensors=SensorParams(imu_rate_hz=300.0)), seed=0)


def test_flattened_sphere_turns_faster_where_the_wheels_touch_the_flat_part():
    from smp_flightsim.model.kinematics import cockpit_position, contact_directions, geometry
    from smp_flightsim.model.uncertainty import EllipsoidalSphere

    f = 0.01
    rows = _coast(Uncertainty((EllipsoidalSphere(flattening=f),)), 0.1, rate=(0, 0, 0, 0.0, 0.0, 0.2))
    g = geometry(MECH)
    q = np.array([0.515] * 3)
    nz = contact_directions(g, q, cockpit_position(g, q))[0, 2]  # the contacts are below the equator
    expected = math.sqrt(1 - nz**2 + nz**2 / (1 - f) ** 2) - 1  # R / rho - 1 at zero attitude
    xd, v = rows[0][1], rows[0][3]
    assert (xd[5] - v[5]) / v[5] == pytest.approx(expected, rel=1e-3)


def test_coupling_error_adds_rotation_under_translation():
    from smp_flightsim.model.uncertainty import CouplingError

    rows = _coast(Uncertainty((CouplingError(fraction=0.1),)), 0.1, rate=(0.05, 0, 0, 0, 0, 0))
    dk = rows[0][2]
    assert dk[4] > 0.0 and abs(dk[3]) < 1e-12  # +X motion with too much coupling: extra pitch


def test_noise_rows_are_the_generator_stream_in_order():
    rows, got = NormalRows(3, block_rows=7), []  # refills that straddle requests
    for n in (1, 20, 3, 5, 1, 23):
        first = rows.take(n)
        got.append(rows.rows[first : first + n].copy())
    rng = np.random.default_rng(3)
    want = [rng.standard_normal((n, 6)) for n in (1, 20, 3, 5, 1, 23)]
    assert all(np.array_equal(a, b) for a, b in zip(got, want, strict=True))


def _torque_pulse(unc: Uncertainty, n_sub: int, periods: int = 6) -> np.ndarray:
    """The true roll rate after each advance of n_sub plant steps: held for 20 steps, then a
    100 N m roll torque for 20 steps, then held again."""
    plant = SimulatedPlant(PlantParams(uncertainty=unc, sensors=SensorParams.ideal()), seed=0)
    rates = []
    for k in range(periods * 20 // n_sub):
        u = HOLD_Z + (np.array([0, 0, 0, 100.0, 0, 0]) if 20 <= k * n_sub < 40 else 0.0)
        plant.advance(u, n_sub)
        rates.append(plant.buffers.xd[3])
    return np.array(rates)


@pytest.mark.parametrize("delay_ms", [3, 20, 47])
def test_a_control_delay_shifts_the_response_by_whole_plant_steps(delay_ms):
    """The force commanded at step s acts from step s + d: the roll rate with the delay is the
    undelayed one d steps later, also for delays longer than a control period (20 steps)."""
    from smp_flightsim.model.uncertainty import ControlDelay

    plain = _torque_pulse(Uncertainty(), 1, 8)
    delayed = _torque_pulse(Uncertainty((ControlDelay(delay_s=delay_ms / 1000),)), 1, 8)
    d = delay_ms
    assert np.abs(plain).max() > 1e-3
    np.testing.assert_allclose(delayed[d:], plain[: len(plain) - d], rtol=0, atol=1e-12)
    assert np.all(np.abs(delayed[: 20 + d]) < 1e-12)  # nothing before the pulse comes through


def _states(plant: SimulatedPlant, commands: list[np.ndarray], n_sub: int) -> np.ndarray:
    """The whole state (pose, twist, joints) after each advance of n_sub steps under commands."""
    out = []
    for u in commands:
        plant.advance(u, n_sub)
        b = plant.buffers
        out.append(np.concatenate([b.x, b.v, b.q, b.xd]))
    return np.array(out)


def test_a_control_delay_in_whole_periods_is_the_command_sequence_shifted_and_reset_starts_it_again():
    """With a delay of two control periods (40 steps) and advances of 20 steps, the whole state is
    that of the undelayed plant given the first command twice more, then the sequence; reset
    primes the history again with the next first command (the platform does not drop)."""
    from smp_flightsim.model.uncertainty import ControlDelay

    rng = np.random.default_rng(4)
    cmds = [HOLD_Z + np.concatenate([rng.normal(0, 300, 3), rng.normal(0, 30, 3)]) for _ in range(12)]
    sens = SensorParams.ideal()
    delayed = SimulatedPlant(PlantParams(uncertainty=Uncertainty((ControlDelay(delay_s=0.040),)), sensors=sens), seed=0)
    plain = SimulatedPlant(PlantParams(sensors=sens), seed=0)
    np.testing.assert_array_equal(_states(delayed, cmds, 20), _states(plain, [cmds[0], cmds[0]] + cmds[:-2], 20))
    delayed.reset(InitialState())
    plain.reset(InitialState())
    again = [HOLD_Z] + cmds[:5]
    np.testing.assert_array_equal(_states(delayed, again, 20), _states(plain, [HOLD_Z, HOLD_Z] + again[:-2], 20))


def test_a_control_delay_acts_only_in_its_window():
    """Judged at the time the force acts: before start_s the plant is the undelayed one, bit for bit."""
    from smp_flightsim.model.uncertainty import ControlDelay

    rng = np.random.default_rng(5)
    cmds = [HOLD_Z + np.concatenate([rng.normal(0, 300, 3), rng.normal(0, 30, 3)]) for _ in range(10)]
    sens = SensorParams.ideal()
    late = _states(SimulatedPlant(PlantParams(uncertainty=Uncertainty((ControlDelay(start_s=0.1, delay_s=0.02),)), sensors=sens)), cmds, 20)
    plain = _states(SimulatedPlant(PlantParams(sensors=sens)), cmds, 20)
    np.testing.assert_array_equal(late[:5], plain[:5])  # t < 0.1 s
    assert not np.array_equal(late[5:], plain[5:])


def test_a_zero_control_delay_is_the_plant_without_one_bit_for_bit():
    from smp_flightsim.model.uncertainty import ControlDelay

    a = _torque_pulse(preset("rig"), 20)
    b = _torque_pulse(preset("rig") + ControlDelay(delay_s=0.0), 20)
    assert np.array_equal(a, b)
    with pytest.raises(ValueError, match="delay_s must lie in"):
        ControlDelay(delay_s=-0.001)
