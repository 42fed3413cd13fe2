"""The sensor-fusion estimator (control.estimator): its filter against scipy, its delays against the
simulated sensors, and its estimates against the simulation's truth, over seeds."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg

from smp_flightsim.closedloop.reference import sample
from smp_flightsim.control.dob_smc import DobSmc, DobSmcLevant
from smp_flightsim.control.estimator import (
    STATE_SIZE,
    EstimatorParams,
    covariance_step,
    estimator_init,
    estimator_update,
    measurement_matrix,
    process_noise,
    transition,
)
from smp_flightsim.control.interface import Measurement
from smp_flightsim.geometry import attitude as att
from smp_flightsim.model.kinematics import geometry
from smp_flightsim.model.plant import InitialState, PlantParams, SimulatedPlant, neutral_pose
from smp_flightsim.model.sensors import SensorParams
from smp_flightsim.model.uncertainty import KinematicStep, Uncertainty, preset, rotational_deg
from smp_flightsim.paper.scenario import builtin_scenarios

DT = 0.02


def test_process_noise_is_the_exact_integral_of_the_model():
    """Q of the closed forms equals Van Loan's matrix exponential of the continuous model."""
    prm = EstimatorParams(slip_density=2e-5, jerk_density=3e-2, bias_density=1e-9).as_array()
    a = np.zeros((4, 4))
    a[0, 1] = a[1, 2] = 1.0
    qc = np.diag([0.0, prm[2], prm[3], prm[4]])
    m = scipy.linalg.expm(np.block([[-a, qc], [np.zeros((4, 4)), a.T]]) * DT)
    f = m[4:, 4:].T
    assert np.allclose(f, transition(DT))
    assert np.allclose(f @ m[:4, 4:], process_noise(prm, DT), rtol=1e-9, atol=1e-18)


def test_gain_converges_to_the_riccati_steady_state():
    prm = EstimatorParams.from_models().as_array()
    p = np.diag([prm[0] ** 2, prm[5] ** 2, prm[6] ** 2, prm[7] ** 2])
    for _ in range(20000):
        k = covariance_step(prm, p, DT)
    f, h, q = transition(DT), measurement_matrix(prm[9] - prm[8]), process_noise(prm, DT)
    r = np.diag([prm[0] ** 2, prm[1] ** 2])
    prior = scipy.linalg.solve_discrete_are(f.T, h.T, q, r)
    k_ss = prior @ h.T @ np.linalg.inv(h @ prior @ h.T + r)
    assert np.allclose(k, k_ss, rtol=1e-3, atol=1e-9)


def _lag_s(err: np.ndarray, rate: np.ndarray) -> float:
    """The delay d of a signal whose error against the truth is -rate * d (least squares)."""
    return float(-np.dot(err, rate) / np.dot(rate, rate))


def test_delays_match_the_simulated_sensors():
    """Driven open loop by a roll and surge torque, noise-free sensors lag the truth by what
    `from_models` derives from their filters and the AHRS sample's age."""
    sp = SensorParams(imu_angle_noise_rad=0.0, imu_rate_noise_rad_s=0.0, imu_angle_bias_rad=0.0, imu_rate_bias_rad_s=0.0)
    plant = SimulatedPlant(PlantParams(uncertainty=preset("none"), sensors=sp))
    plant.reset(InitialState())
    b, pose, rate = plant.buffers, np.zeros(7), np.zeros(6)
    e_att, w, e_pos, v = [], [], [], []
    for k in range(400):
        u = np.zeros(6)
        u[2] = 150 * 9.81
        u[3] = 80.0 * math.sin(math.pi * k * DT)
        u[0] = 75.0 * math.sin(math.pi * k * DT)
        plant.measure(pose, rate)
        d, r = np.empty(4), np.empty(3)
        att.conj_mul_into(b.x[3:7], pose[3:7], d)
        att.log_into(d, r)
        e_att.append(r[0])
        w.append(b.xd[3])
        e_pos.append(pose[0] - b.x[0])
        v.append(b.xd[0])
        plant.advance(u, 20)
    est = EstimatorParams.from_models(sp)
    assert _lag_s(np.array(e_att), np.array(w)) == pytest.approx(est.ahrs_delay_s, abs=5e-4)
    assert _lag_s(np.array(e_pos), np.array(v)) == pytest.approx(est.encoder_delay_s, abs=5e-4)


def _closed_loop(controller, scenario_name: str, seed: int, uncertainty: Uncertainty | None = None, sensors: SensorParams = SensorParams()):
    """Fly a built-in scenario with `controller` stepped from Python; per control step the errors
    against the truth of the AHRS and the estimate (attitude, rad), of the gyro and the estimate
    (body rate, rad/s), of the slip estimate (rad/s), and the gyro-bias estimate and truth."""
    s = builtin_scenarios()[scenario_name]
    params = PlantParams(uncertainty=uncertainty or s.uncertainty, sensors=sensors)
    plant = SimulatedPlant(params, seed)
    plant.reset(s.initial)
    n = int(s.duration_s / DT)
    ref = sample(s.reference, np.arange(n) * DT, neutral_pose(params.mechanical))
    b, pose, rate = plant.buffers, np.zeros(7), np.zeros(6)
    plant.measure(pose, rate)
    state = controller.initial_state(Measurement(0.0, pose.copy(), rate.copy(), b.enc_pos.copy(), b.enc_vel.copy(), 0), ref.at(0))
    # the estimator on the same samples, beside the controller's own, for its outputs
    design = controller.estimator if isinstance(controller, DobSmc) else DobSmc().estimator  # the default's filter
    est, geo, prm = np.zeros(STATE_SIZE), geometry(params.mechanical), design.as_array()
    estimator_init(prm, est, pose, b.enc_pos)
    e_pose, e_twist, e_slip, e_slip_rate = np.empty(7), np.empty(6), np.empty(6), np.empty(6)
    out = {k: [] for k in ("ahrs", "est", "gyro", "rate", "slip", "bias_hat")}
    flags = 0
    for k in range(n):
        plant.measure(pose, rate)
        cmd, state = controller.step(state, Measurement(k * DT, pose.copy(), rate.copy(), b.enc_pos.copy(), b.enc_vel.copy(), flags), ref.at(k), DT)
        estimator_update(geo, prm, est, pose, rate, b.enc_pos, b.enc_vel, DT, e_pose, e_twist, e_slip, e_slip_rate)
        d, r = np.empty(4), np.empty(3)
        att.conj_mul_into(b.x[3:7], pose[3:7], d)
        att.log_into(d, r)
        out["ahrs"].append(r.copy())
        att.conj_mul_into(b.x[3:7], e_pose[3:7], d)
        att.log_into(d, r)
        out["est"].append(r.copy())
        out["rate"].append(e_twist[3:6] - b.xd[3:6])
        out["bias_hat"].append(est[10:13].copy())
        out["gyro"].append(rate[3:6] - b.xd[3:6])
        out["slip"].append(cmd.dk_hat[3:6] - b.dk[3:6])
        flags = plant.advance(cmd.u, 20)
    res = {k: np.array(a) for k, a in out.items()}
    res["bias"] = b.imu_bias.copy()
    return res


def _rms(a: np.ndarray, start: int = 250) -> np.ndarray:
    return np.sqrt(np.mean(a[start:] ** 2, axis=0))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_estimate_beats_each_sensor_against_the_truth(seed):
    """On the sine under the rig preset, the estimate's attitude error is below the AHRS's and its
    rate error below the gyro's on every axis, and its slip error below the paper's observer's.
    What remains of the attitude error is mostly the AHRS's own bias, which no sensor sees."""
    kf = _closed_loop(DobSmc(), "sine-roll", seed)
    levant = _closed_loop(DobSmcLevant(), "sine-roll", seed)
    assert np.all(_rms(kf["est"]) < _rms(kf["ahrs"]))
    assert _rms(kf["est"])[0] < 0.5 * _rms(kf["ahrs"])[0]  # roll, the moving axis: the AHRS's 12 ms lag is gone
    assert np.all(_rms(kf["rate"]) < 0.8 * _rms(kf["gyro"]))
    assert np.all(_rms(kf["slip"]) < 0.8 * _rms(levant["slip"]))
    # the bias-free part of the attitude error is small: the error minus the AHRS bias (measured:
    # 0.0055 deg RMS on every axis, against the AHRS's 0.017 still and 0.08 on the moving roll axis)
    assert np.all(_rms(kf["est"] - kf["bias"][0:3]) < 0.5 * _rms(kf["ahrs"] - kf["bias"][0:3]))
    assert np.all(_rms(kf["est"] - kf["bias"][0:3]) < math.radians(0.01))


def test_slip_and_gyro_bias_are_told_apart():
    """Through a 60 deg roll step and the hold after it, with noise-free sensors but a gyro bias and
    a constant slip of (2, -3, 1) deg/s: the slip estimate finds the slip (the attitude drifts with
    it) and the bias estimate the gyro's bias (the gyro sees slip plus bias)."""
    sensors = SensorParams(imu_angle_noise_rad=0.0, imu_rate_noise_rad_s=0.0, imu_angle_bias_rad=0.0, imu_rate_bias_rad_s=math.radians(0.05))
    slip = KinematicStep(value=rotational_deg(2.0, -3.0, 1.0))
    res = _closed_loop(DobSmc(), "step-roll", 3, Uncertainty((slip,), "slip"), sensors)
    late = slice(2000, None)  # after 40 s
    assert np.max(np.abs(res["slip"][late])) < math.radians(0.02)  # under 1 % of the slip (measured: 0.0097 deg/s)
    assert np.all(np.abs(res["bias_hat"][late] - res["bias"][3:6]) < math.radians(1e-3))
