"""The rotation feasibility stage (cueing.rotation) with the SMP's capability (model.capability):
exact while the rig can follow, never beyond its limits when it cannot, time-optimal catch-up."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from aircraft.maneuver import resolve
from cueing.cue_gap import cue_gap_summary
from cueing.rotation import FeasibilityParams, FeasibleRotation, RotationCapability, RotationState, closing_time
from smp_flightsim.closedloop.flight import FlightSpec, feasible_reference, initial_state, prepare, simulate_flight
from smp_flightsim.closedloop.loop import SimConfig, simulate
from smp_flightsim.closedloop.platform import rotation_capability
from smp_flightsim.control.registry import make_controller
from smp_flightsim.model.params import MechanicalParams
from smp_flightsim.model.plant import PlantParams, neutral_pose
from smp_flightsim.model.uncertainty import Uncertainty, preset

DT = 0.02
MECH = MechanicalParams()
PARAMS = FeasibilityParams()


def _integrate(omega: np.ndarray, alpha: np.ndarray, q0: np.ndarray | None = None) -> np.ndarray:
    """Quaternions (n, 4) of body rates omega (n, 3) sampled every DT (sub-stepped with the exact
    exponential of the rate, its derivative alpha interpolating within a step)."""
    r = Rotation.identity() if q0 is None else Rotation.from_quat(q0, scalar_first=True)
    out = [r.as_quat(scalar_first=True)]
    sub = 20
    for k in range(len(omega) - 1):
        for j in range(sub):
            s = (j + 0.5) / sub
            w = omega[k] + s * (omega[k + 1] - omega[k])
            r = r * Rotation.from_rotvec(w * DT / sub)
        out.append(r.as_quat(scalar_first=True))
    return np.array(out)


def _random_motion(seed: int, scale: float, seconds: float = 20.0) -> tuple[np.ndarray, ...]:
    """A smooth random rotation: body rates a sum of sines on random axes whose largest rate is
    about `scale` times the rig's roll capability (about 32 deg/s); and a translation within a few
    cm (offsets from neutral, m, and their rates)."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(seconds / DT)) * DT
    w, wd = np.zeros((len(t), 3)), np.zeros((len(t), 3))
    for _ in range(4):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        f, ph = rng.uniform(0.05, 0.8), rng.uniform(0, 2 * math.pi)
        w += np.outer(np.sin(2 * math.pi * f * t + ph), axis)
        wd += np.outer(2 * math.pi * f * np.cos(2 * math.pi * f * t + ph), axis)
    k = scale * math.radians(32.0) / np.abs(w).max()
    w, wd = w * k, wd * k
    amp, f = rng.uniform(0.0, 0.05, 3), rng.uniform(0.05, 0.3, 3)
    pos = amp * np.sin(2 * math.pi * f * t[:, None])
    vel = amp * 2 * math.pi * f * np.cos(2 * math.pi * f * t[:, None])
    return t, _integrate(w, wd), w, wd, pos, vel


def _capability(pos: np.ndarray, vel: np.ndarray) -> RotationCapability:
    return rotation_capability(MECH, pos + neutral_pose(MECH)[0:3], vel)


def _actuator_rates(cap: RotationCapability, quat: np.ndarray, rate: np.ndarray) -> np.ndarray:
    omega_base = Rotation.from_quat(quat, scalar_first=True).apply(rate)
    return np.einsum("kij,kj->ki", cap.actuator_map, omega_base) - cap.actuator_offset


def _run(quat: np.ndarray, rate: np.ndarray, accel: np.ndarray, cap: RotationCapability, params: FeasibilityParams = PARAMS):
    return FeasibleRotation(params, DT).run(RotationState(), quat, rate, accel, cap)


def test_closing_time_matches_the_bang_cruise_bang_formulas():
    v, a = 0.5, 2.0
    assert closing_time(1.0, 0.0, 0.0, -v, v, a) == pytest.approx(1.0 / v + v / a)  # long: accelerate, cruise, brake
    assert closing_time(0.05, 0.0, 0.0, -v, v, a) == pytest.approx(2 * math.sqrt(0.05 / a))  # short: no cruise
    assert closing_time(1.0, v, 0.0, -v, v, a) == pytest.approx((1.0 - v * v / (2 * a)) / v + v / a)  # already cruising
    assert closing_time(-1.0, 0.0, 0.0, -v, v, a) == pytest.approx(closing_time(1.0, 0.0, 0.0, -v, v, a))
    assert closing_time(1.0, 0.0, 0.2, -v, v, a) > closing_time(1.0, 0.0, 0.0, -v, v, a)  # a target moving away takes longer
    assert closing_time(1.0, 0.0, v, -v, v, a) == math.inf  # as fast as the rig: never caught
    assert closing_time(0.0, 0.0, 0.0, -v, v, a) == 0.0


def test_a_motion_within_the_capability_passes_exactly():
    t, quat, w, wd, pos, vel = _random_motion(3, 0.4)
    cap = _capability(pos, vel)
    res = _run(quat, w, wd, cap)
    assert res.locked.all() and res.aircraft_feasible.all()
    assert np.array_equal(res.quat, quat) and np.array_equal(res.rate, w) and np.array_equal(res.accel, wd)
    assert res.gap_rad.max() == 0.0


@pytest.mark.parametrize("seed", range(8))
def test_the_reference_never_asks_for_more_than_the_rig_can_do(seed):
    """Random rotations up to ten times the rig's rates, with translation: the reference's wheel
    rates and their changes stay within the share of the limits it may use (to what one step of
    stage motion changes the map), its rate is continuous and its attitude integrates its rate."""
    t, quat, w, wd, pos, vel = _random_motion(seed, [10.0, 6.0, 3.0, 1.5][seed % 4])
    cap = _capability(pos, vel)
    res = _run(quat, w, wd, cap)
    assert not res.aircraft_feasible.all()
    u = _actuator_rates(cap, res.quat, res.rate)
    vm, am = (1 - PARAMS.rate_margin) * cap.rate_limit, (1 - PARAMS.accel_margin) * cap.accel_limit
    assert np.all(np.abs(u) <= vm * 1.002)
    assert np.all(np.abs(np.diff(u, axis=0)) <= am * DT * 1.02 + 1e-9)
    omega_base = Rotation.from_quat(res.quat, scalar_first=True).apply(res.rate)
    most = np.einsum("kij,j->ki", np.abs(np.linalg.inv(cap.actuator_map[1:])), am * DT)  # what the wheel steps allow
    assert np.all(np.abs(np.diff(omega_base, axis=0)) <= 1.02 * most)  # continuous rate, bounded acceleration
    assert np.allclose(np.linalg.norm(res.quat, axis=1), 1.0, atol=1e-12)
    step = Rotation.from_quat(res.quat[1:], scalar_first=True) * Rotation.from_quat(res.quat[:-1], scalar_first=True).inv()
    unlocked = ~(res.locked[1:] & ~res.locked[:-1])  # a relock may snap by the lock tolerance
    predicted = 0.5 * DT * (omega_base[1:] + omega_base[:-1])
    assert np.abs(step.as_rotvec()[unlocked] - predicted[unlocked]).max() < 1e-5
    assert np.all(res.gap_rad[res.locked] == 0.0) and np.all(res.gap_rad <= math.pi + 1e-12)


def test_streaming_one_sample_at_a_time_equals_the_batch():
    t, quat, w, wd, pos, vel = _random_motion(5, 8.0, 6.0)
    cap = _capability(pos, vel)
    stage = FeasibleRotation(PARAMS, DT)
    batch = stage.run(RotationState(), quat, w, wd, cap)
    state, rows = RotationState(), []
    for k in range(len(t)):
        res, state = stage.step(state, quat[k], w[k], wd[k], cap.window(k, k + 1))
        rows.append((res.quat[0], res.rate[0], res.accel[0], res.gap_rad[0]))
    assert np.array_equal(np.array([r[0] for r in rows]), batch.quat)
    assert np.array_equal(np.array([r[1] for r in rows]), batch.rate)
    assert np.array_equal(np.array([r[2] for r in rows]), batch.accel)
    assert np.array_equal(np.array([r[3] for r in rows]), batch.gap_rad)


def _roll(peak_deg_s: float, hold_s: float, seconds: float = 14.0) -> tuple[np.ndarray, ...]:
    t = np.arange(int(seconds / DT)) * DT
    p = np.radians(np.interp(t, [0, 1, 1.5, 1.5 + hold_s, 2 + hold_s, seconds], [0, 0, peak_deg_s, peak_deg_s, 0, 0]))
    w = np.column_stack([p, 0 * p, 0 * p])
    wd = np.gradient(w, DT, axis=0)
    return t, _integrate(w, wd), w, wd


def test_a_roll_beyond_the_rig_is_caught_up_in_the_least_time_the_limits_allow():
    t, quat, w, wd = _roll(150.0, 3.0)
    zero = np.zeros((len(t), 3))
    cap = _capability(zero, zero)
    res = _run(quat, w, wd, cap)
    vm = (1 - PARAMS.rate_margin) * cap.rate_limit
    roll_max = vm[0] / np.abs(cap.actuator_map[0] @ [1.0, 0, 0]).max()
    cruise = res.rate[(t > 2.0) & (t < 3.5), 0]
    assert np.allclose(cruise, roll_max, rtol=1e-9)  # at the limit, the same sense as the aircraft
    gap = cue_gap_summary(t, res, quat, w, cap, PARAMS)
    assert gap.max_deg > 90 and gap.closed_in_s is not None and gap.limits_allow_s is not None
    assert gap.closed_in_s <= gap.limits_allow_s + 2 * DT
    # the aircraft stops at 4.5 s: the platform, cruising toward it, only has to brake
    k = int(round(gap.released_at_s / DT))
    along = Rotation.from_quat(quat[k], scalar_first=True) * Rotation.from_quat(res.quat[k], scalar_first=True).inv()
    theta = float(np.linalg.norm(along.as_rotvec()))
    am = (1 - PARAMS.accel_margin) * cap.accel_limit
    accel_max = am[0] / np.abs(cap.actuator_map[0] @ [1.0, 0, 0]).max()
    assert gap.closed_in_s == pytest.approx(closing_time(theta, res.rate[k, 0], 0.0, -roll_max, roll_max, accel_max), abs=2 * DT)
    assert np.all(res.locked[t > gap.released_at_s + gap.closed_in_s])


@pytest.mark.parametrize("peak_deg_s", [150.0, 28.0])
def test_the_platform_keeps_turning_the_aircraft_s_way_while_it_is_outrun(peak_deg_s):
    """Far beyond the rig (the aircraft laps the platform) or just beyond its 80 % share (about
    27 deg/s of roll): the platform never rolls against the aircraft, which meeting it head on the
    long way round would."""
    t, quat, w, wd = _roll(peak_deg_s, 6.0)
    zero = np.zeros((len(t), 3))
    res = _run(quat, w, wd, _capability(zero, zero))
    assert not res.aircraft_feasible.all()
    rolling = w[:, 0] > 0.0
    assert np.all(res.rate[rolling, 0] >= 0.0)
    assert res.locked[-1]


def _plant_flight(t, quat, w, wd, pos, vel, controller: str = "dob-smc", unc: Uncertainty = Uncertainty()):
    acc = np.gradient(vel, DT, axis=0)
    ref = feasible_reference(t, np.hstack([pos, quat]), np.hstack([vel, w]), np.hstack([acc, wd]))
    plant = PlantParams(uncertainty=unc)
    log = simulate(make_controller(controller), ref, plant, SimConfig(float(len(t) * DT)), initial_state(ref, plant))
    return ref, log


@pytest.mark.parametrize("seed", range(4))
def test_on_the_plant_without_uncertainty_no_limit_fires_for_random_motion_ten_times_the_rig(seed):
    t, quat, w, wd, pos, vel = _random_motion(10 + seed, 10.0, 15.0)
    ref, log = _plant_flight(t, quat, w, wd, pos, vel)
    assert ref.rotation.gap.max_deg > 10.0
    assert not any(log.meta["limit_counts"].values()), log.meta["limit_counts"]
    assert float(np.nanmax(log.data["att_err_deg"])) < 1.0


@pytest.mark.parametrize("kind", ["roll", "loop", "flat spin"])
def test_on_the_plant_without_uncertainty_no_limit_fires_for_rolls_loops_and_spins(kind):
    t = np.arange(int(16.0 / DT)) * DT
    ramp = np.interp(t, [0, 1, 1.4, 8, 8.4, 16], [0, 0, 1, 1, 0, 0])
    rates = {"roll": (300.0, 0, 0), "loop": (0, -200.0, 0), "flat spin": (40.0, -30.0, 250.0)}[kind]
    w = np.radians(np.outer(ramp, rates))
    wd = np.gradient(w, DT, axis=0)
    zero = np.zeros((len(t), 3))
    ref, log = _plant_flight(t, _integrate(w, wd), w, wd, zero, zero)
    assert ref.rotation.gap.max_deg > 90.0
    assert not any(log.meta["limit_counts"].values()), log.meta["limit_counts"]


@pytest.mark.parametrize("maneuver", ["fighter-roll", "hard-loop", "spin-entry"])
def test_builtin_maneuvers_beyond_the_rig_fly_within_its_limits(maneuver):
    """The default controller on the rig preset tracks the feasible reference within 1 deg, and on
    the plant without uncertainty no rate or end-stop limit fires."""
    spec = FlightSpec(resolve(maneuver))
    prepared = prepare(spec)
    ref = prepared.reference
    gap = ref.rotation.gap
    assert gap.max_deg > 5.0 and gap.above_1deg_s > 0.2
    peaks = np.degrees(np.abs(ref.cue[:, 4:7])).max(axis=0)
    assert peaks.max() > 60.0  # the aircraft really outruns the rig's 32-40 deg/s
    controller = make_controller("dob-smc")
    rig = simulate_flight(spec, controller, prepared=prepared).log
    assert float(rig.data["att_err_deg"].max()) <= 1.0
    ideal = simulate_flight(FlightSpec(spec.maneuver, uncertainty=preset("none")), controller, prepared=prepared).log
    assert not any(ideal.meta["limit_counts"].values()), ideal.meta["limit_counts"]
    if maneuver != "spin-entry":  # the spin does not recover within the flight
        assert gap.closed_in_s is not None and gap.closed_in_s <= 1.1 * gap.limits_allow_s + 2 * DT


@pytest.mark.parametrize("maneuver", ["dutch-roll", "phugoid"])
def test_flights_within_the_rig_keep_the_aircraft_s_attitude_exactly(maneuver):
    spec = FlightSpec(resolve(maneuver))
    _, _, _, res, ref, _ = prepare(spec)
    assert ref.rotation.result.locked.all() and ref.rotation.gap.max_deg == 0.0
    assert np.array_equal(ref.pose[:, 3:7], res.pose[:, 3:7])
    assert np.array_equal(ref.rate, res.rate) and np.array_equal(ref.accel, res.accel)
