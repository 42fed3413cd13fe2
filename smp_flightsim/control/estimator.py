"""Sensor fusion: a Kalman filter that fuses the AHRS attitude, the AHRS gyro and the encoders
into the cockpit's attitude, body rate and slip Delta_K at the control rate.

What the rig measures (`model.sensors`): the encoders give the joint positions q and rates
q_dot, hence the encoder-implied twist J(q) q_dot and, between two control instants, the pose
increment J(q_mid) (q_k - q_k-1) (Eq. 1); the AHRS gives the attitude (white noise sigma_a per
sample and a constant bias) and the body rate (white noise sigma_g, constant bias). The cockpit's
true body rate is omega = J q_dot + Delta_K (Eq. 1 with the kinematic uncertainty), so

    AHRS attitude:  log(R_hat^T R_ahrs) = delta_theta + bias_a + noise_a      (body axes)
    gyro - encoder: omega_gyro - J q_dot = Delta_K + b_g + noise_g

Model, per body axis (an error-state filter on SO(3): the attitude estimate is a rotation,
carried by the encoder increment and the estimated slip, R_hat <- R_hat exp(Delta_enc + dt s +
dt^2/2 s_dot); the filter's attitude state is the small body-frame correction delta_theta, reset
into R_hat after each update, so no Euler angle is involved):

    x = [delta_theta, s = Delta_K, s_dot, b_g]
    s is an integrated random walk (white jerk of density `jerk_density`, for slip that follows
    the wheels' motion) plus a random walk (density `slip_density`, the rig's random contact slip:
    2 sigma^2 / tau of its Ornstein-Uhlenbeck model); b_g a slow random walk (`bias_density`).
    Measurements: delta_theta (variance sigma_a^2) and s + b_g (variance sigma_g^2), each as
    predicted for the AHRS's delay (below), so H = [[1, -lag, 0, 0], [0, 1, -lag, 1]].

The three axes share one covariance and gain: the sensor noise is isotropic, and the coupling of
the axes through the rotating error frame (-omega x delta_theta) is of second order in the
correction (dropped). The covariance starts from the stated priors and is propagated with the
filter, so the gain is the time-varying Kalman gain from the first sample and converges to the
steady state (the discrete algebraic Riccati equation's, checked by a test). Before the first
sample the attitude correction's prior is wide (0.1 rad), so that the first AHRS sample, on which
the estimate starts, counts once. The noise densities come from `SensorParams` and the rig preset
(`EstimatorParams.from_models`).

What no sensor sees: the AHRS's constant attitude bias (the AHRS is the only absolute attitude
reference, so the estimate carries that bias and so does every controller's tracking), and slip
of the translation (the encoders are the only position reference): the translation is taken from
the encoders as measured, with no slip.

Delays: the encoders' readings are tau_e old (their low-pass filter), the AHRS's tau_a (the
age of its held 100 Hz sample and its low-pass filter); both follow from `SensorParams`. The
filter's estimate lives on the encoders' time: the AHRS attitude is compared with the estimate
turned back by omega_hat (tau_a - tau_e), the gyro with the rate that much earlier, and the output
is predicted forward by tau_e to the control instant (the pose by the estimated twist, the rate by
the encoder-derived angular acceleration); lag = tau_a - tau_e. At the default rates: 11.8 ms and 4.8 ms
(`from_models` for 50 Hz control on the 1 kHz plant; a test checks them against the simulated
sensors; a run at another control rate or with other sensors keeps the default controller's
values unless it is given its own `EstimatorParams.from_models`).

State layout (flat float64, 39): q_hat (4), s (3), s_dot (3), b_g (3), P (4 x 4, 16), q_prev (6),
the previous encoder body rate (3), started flag (1).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from smp_flightsim.control.gains import DOB_SMC_TUNED
from smp_flightsim.control.observer import encoder_motion
from smp_flightsim.geometry import attitude as att
from smp_flightsim.jit import kernel
from smp_flightsim.model.kinematics import Geometry
from smp_flightsim.model.sensors import SensorParams, lowpass_alpha
from smp_flightsim.model.uncertainty import RandomSlip, Uncertainty, preset

STATE_SIZE = 39
ATTITUDE_PRIOR_RAD = 0.1  # std of the attitude correction before the first sample


@dataclass(frozen=True)
class EstimatorParams:
    """The noise model the filter is designed from (SI: rad, rad/s and their densities).

    angle_noise_rad, rate_noise_rad_s: per-sample white noise of the AHRS attitude and gyro;
    slip_density (rad^2/s^3), jerk_density (rad^2/s^5), bias_density (rad^2/s^3): the process
    noise of the slip, its rate and the gyro bias; the initial standard deviations of the slip,
    its rate and the gyro bias (the attitude starts on the AHRS, with angle_noise_rad)."""

    angle_noise_rad: float = math.radians(0.02)
    rate_noise_rad_s: float = math.radians(0.1)
    slip_density: float = 2.0 * math.radians(0.3) ** 2 / 2.0
    jerk_density: float = DOB_SMC_TUNED.jerk_density
    bias_density: float = 1e-10
    slip_std0_rad_s: float = math.radians(0.5)
    slip_rate_std0_rad_s2: float = math.radians(1.0)
    bias_std0_rad_s: float = math.radians(0.05)
    encoder_delay_s: float = 0.0048
    ahrs_delay_s: float = 0.0118

    def __post_init__(self) -> None:
        for name, v in asdict(self).items():
            if not ((v >= 0 if name.endswith("delay_s") else v > 0) and math.isfinite(v)):
                raise ValueError(f"estimator {name} must be {'>= 0' if name.endswith('delay_s') else 'positive'} and finite, got {v!r}")

    @staticmethod
    def from_models(
        sensors: SensorParams = SensorParams(),
        uncertainty: Uncertainty | None = None,
        jerk_density: float = DOB_SMC_TUNED.jerk_density,
        control_rate_hz: float = 50.0,
        plant_rate_hz: float = 1000.0,
    ) -> EstimatorParams:
        """The filter for the documented sensors and the slip of an uncertainty model (default the
        rig preset): the AHRS noise and gyro-bias prior from `sensors`, the random slip's density
        2 sigma^2 / tau from its `RandomSlip` (at least (0.05 deg/s)^2/s), the
        delays from the sensors' filters and the AHRS sample's mean age at the control instants
        (its sample at a control instant is taken just after the controller reads); jerk_density
        is the design choice left (default `gains.DOB_SMC_TUNED`'s)."""
        unc = preset("rig") if uncertainty is None else uncertainty
        rs = unc.get(RandomSlip)
        sd = 2.0 * max(rs.std[3:6]) ** 2 / rs.correlation_time_s if rs else 0.0
        h, t_imu = 1.0 / plant_rate_hz, 1.0 / sensors.imu_rate_hz
        n_sub, div = round(plant_rate_hz / control_rate_hz), round(plant_rate_hz / sensors.imu_rate_hz)
        age = h * float(np.mean([((k * n_sub - 1) % div) + 1 for k in range(1, div + 1)]))

        def lag(a: float, period: float) -> float:  # low-frequency delay of y += a (u - y)
            return period * (1.0 - a) / a

        return EstimatorParams(
            angle_noise_rad=max(sensors.imu_angle_noise_rad, 1e-6),
            rate_noise_rad_s=max(sensors.imu_rate_noise_rad_s, 1e-5),
            slip_density=max(sd, math.radians(0.05) ** 2),
            jerk_density=jerk_density,
            bias_std0_rad_s=max(sensors.imu_rate_bias_rad_s, 1e-5),
            encoder_delay_s=lag(lowpass_alpha(sensors.lowpass_hz, h), h),
            ahrs_delay_s=age + lag(lowpass_alpha(sensors.lowpass_hz, t_imu), t_imu),
        )

    def as_array(self) -> np.ndarray:
        return np.array([self.angle_noise_rad, self.rate_noise_rad_s, self.slip_density, self.jerk_density, self.bias_density,
                         self.slip_std0_rad_s, self.slip_rate_std0_rad_s2, self.bias_std0_rad_s, self.encoder_delay_s, self.ahrs_delay_s])  # fmt: skip

    def describe(self) -> dict[str, Any]:
        return {"kind": "kalman (AHRS attitude + gyro + encoders)"} | asdict(self)


@kernel
def transition(dt: float) -> np.ndarray:
    """F (4x4) of the per-axis model over dt (module docstring)."""
    f = np.eye(4)
    f[0, 1] = dt
    f[0, 2] = 0.5 * dt * dt
    f[1, 2] = dt
    return f


@kernel
def process_noise(prm: np.ndarray, dt: float) -> np.ndarray:
    """Q (4x4) over dt: the exact integrals of the white jerk, slip and bias densities."""
    qs, qj, qb = prm[2], prm[3], prm[4]
    d2, d3, d4, d5 = dt * dt, dt**3, dt**4, dt**5
    q = np.zeros((4, 4))
    q[0, 0] = qj * d5 / 20.0 + qs * d3 / 3.0
    q[0, 1] = q[1, 0] = qj * d4 / 8.0 + qs * d2 / 2.0
    q[0, 2] = q[2, 0] = qj * d3 / 6.0
    q[1, 1] = qj * d3 / 3.0 + qs * dt
    q[1, 2] = q[2, 1] = qj * d2 / 2.0
    q[2, 2] = qj * dt
    q[3, 3] = qb * dt
    return q


@kernel
def measurement_matrix(lag: float) -> np.ndarray:
    """H (2x4): the AHRS sees delta_theta turned back by lag (s) of the slip, the gyro minus the
    encoders s + b_g lag earlier (its slip rate's share)."""
    h = np.zeros((2, 4))
    h[0, 0] = 1.0
    h[0, 1] = -lag
    h[1, 1] = 1.0
    h[1, 2] = -lag
    h[1, 3] = 1.0
    return h


@kernel
def covariance_step(prm: np.ndarray, p: np.ndarray, dt: float) -> np.ndarray:
    """One predict-update of the shared covariance p (4x4) in place; returns the gain K (4x2)."""
    f = transition(dt)
    h = measurement_matrix(prm[9] - prm[8])
    pp = f @ p @ f.T + process_noise(prm, dt)
    r = np.zeros((2, 2))
    r[0, 0] = prm[0] ** 2
    r[1, 1] = prm[1] ** 2
    s = h @ pp @ h.T + r
    k = pp @ h.T @ np.linalg.inv(s)
    a = np.eye(4) - k @ h
    p[:, :] = a @ pp @ a.T + k @ r @ k.T  # Joseph form
    return k


@kernel
def estimator_init(prm: np.ndarray, st: np.ndarray, pose: np.ndarray, q: np.ndarray) -> None:
    """The state before the first sample: the attitude on the AHRS, no slip, the priors' P."""
    st[:] = 0.0
    st[0:4] = pose[3:7]
    p = np.zeros((4, 4))
    p[0, 0] = ATTITUDE_PRIOR_RAD**2
    p[1, 1] = prm[5] ** 2
    p[2, 2] = prm[6] ** 2
    p[3, 3] = prm[7] ** 2
    st[13:29] = p.ravel()
    st[29:35] = q


@kernel
def estimator_update(geo: Geometry, prm: np.ndarray, st: np.ndarray, pose: np.ndarray, rate: np.ndarray, q: np.ndarray,
                     qd: np.ndarray, dt: float, est_pose: np.ndarray, est_twist: np.ndarray, est_slip: np.ndarray,
                     est_slip_rate: np.ndarray) -> None:  # fmt: skip
    """Fuse one control sample (pose (7,) = encoder P0 and AHRS quaternion, rate (6,) = encoder
    P0_dot and gyro, encoders q, q_dot) taken dt after the previous one; st advanced in place.
    Out, predicted to the control instant: est_pose (7,) [P0, q_hat], est_twist (6,) [P0_dot,
    J q_dot + s] (body rates), est_slip (6,) Delta_K_hat and est_slip_rate (6,) its rate (zero
    translation: unobservable)."""
    qh, s, sd, b = st[0:4], st[4:7], st[7:10], st[10:13]
    p = st[13:29].reshape((4, 4))
    q_prev, w_prev = st[29:35], st[35:38]
    tau_e, lag = prm[8], prm[9] - prm[8]  # the encoders' delay, the AHRS's behind them
    jqd, dpose = encoder_motion(geo, q_prev, q, qd, qh)
    acc = np.zeros(3)  # the body angular acceleration, from the encoder rates
    if st[38] < 0.5:  # the first sample starts the filter: no interval to predict over
        st[38] = 1.0
        kgain = covariance_step(prm, p, 0.0)
    else:
        inc = np.empty(3)
        for i in range(3):
            inc[i] = dpose[3 + i] + dt * s[i] + 0.5 * dt * dt * sd[i]
            s[i] += dt * sd[i]
            acc[i] = (jqd[3 + i] - w_prev[i]) / dt + sd[i]
        att.step_into(qh, inc, qh)
        kgain = covariance_step(prm, p, dt)
    w = np.empty(3)
    for i in range(3):
        w[i] = -lag * (jqd[3 + i] + s[i])
    q_ahrs = np.empty(4)
    att.step_into(qh, w, q_ahrs)  # where the estimate was when the AHRS sampled
    r_att = np.empty(3)
    d = np.empty(4)
    att.conj_mul_into(q_ahrs, pose[3:7], d)
    att.log_into(d, r_att)
    corr = np.empty(3)
    for i in range(3):
        r_g = rate[3 + i] - (jqd[3 + i] + s[i] + b[i] - lag * acc[i])
        corr[i] = kgain[0, 0] * r_att[i] + kgain[0, 1] * r_g
        s[i] += kgain[1, 0] * r_att[i] + kgain[1, 1] * r_g
        sd[i] += kgain[2, 0] * r_att[i] + kgain[2, 1] * r_g
        b[i] += kgain[3, 0] * r_att[i] + kgain[3, 1] * r_g
    att.step_into(qh, corr, qh)
    q_prev[:] = q
    w_prev[:] = jqd[3:6]
    for i in range(3):
        est_pose[i] = pose[i] + tau_e * rate[i]
        est_twist[i] = rate[i]
        est_slip[i] = 0.0
        est_slip_rate[i] = 0.0
        est_twist[3 + i] = jqd[3 + i] + s[i] + tau_e * acc[i]
        est_slip[3 + i] = s[i]
        est_slip_rate[3 + i] = sd[i]
        w[i] = tau_e * (jqd[3 + i] + s[i])
    att.step_into(qh, w, est_pose[3:7])
