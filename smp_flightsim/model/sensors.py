"""Sensors of the rig (paper Sec. IV): an AHRS at 100 Hz, 10000-count encoders, 30 Hz low-pass.

- Encoders (on every motor, Eq. 13): positions are quantised to 10000 counts per motor
  revolution (0.5 um of stage travel through the 5 mm lead, 1.05e-5 rad of wheel through the
  60:1 gearbox); rates are the backward difference at the plant rate. Both pass a first-order
  30 Hz low-pass, discretised exactly at the plant rate.
- AHRS (MW-AHRSv1): the attitude (a quaternion) and the body rates sampled at 100 Hz and held.
  The attitude error is a small body-frame rotation: a constant rotation-vector bias drawn once
  per run and white noise per sample, q_raw = q exp(bias + noise); the rates get a constant bias
  and white noise. Both pass the same 30 Hz first-order low-pass discretised at 100 Hz, the
  attitude's on SO(3): q_f <- q_f exp(a log(q_f* q_raw)). Noise and bias levels are assumptions
  (the paper gives none).
- What the controller sees: position P0(q_enc) and rate M(q_enc) q_dot_enc from the encoders,
  attitude and body rates from the AHRS.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from smp_flightsim.geometry import attitude as att
from smp_flightsim.jit import inlined, inplace, kernel
from smp_flightsim.model.kinematics import Geometry, cockpit_position, position_jacobian
from smp_flightsim.model.params import MechanicalParams


@dataclass(frozen=True)
class SensorParams:
    """Sensor settings. `lowpass_hz=None` disables the filters; `encoder_counts_per_rev=None`
    disables quantisation. The paper gives no noise figures: the AHRS angle noise (0.02 deg per
    sample) is bounded by Table IV, whose DOB-SMC step RMSE of 0.026 deg was measured with this
    AHRS; the rate noise and the biases are assumptions."""

    imu_rate_hz: float = 100.0
    imu_angle_noise_rad: float = math.radians(0.02)
    imu_rate_noise_rad_s: float = math.radians(0.1)
    imu_angle_bias_rad: float = math.radians(0.02)  # std of the per-run constant bias
    imu_rate_bias_rad_s: float = math.radians(0.05)
    encoder_counts_per_rev: int | None = 10000
    lowpass_hz: float | None = 30.0

    def __post_init__(self) -> None:
        if not self.imu_rate_hz > 0:
            raise ValueError("imu_rate_hz must be positive")
        for name in ("imu_angle_noise_rad", "imu_rate_noise_rad_s", "imu_angle_bias_rad", "imu_rate_bias_rad_s"):
            v = getattr(self, name)
            if not (v >= 0 and math.isfinite(v)):
                raise ValueError(f"{name} must be >= 0 and finite")
        if self.encoder_counts_per_rev is not None and self.encoder_counts_per_rev <= 0:
            raise ValueError("encoder_counts_per_rev must be positive or None")
        if self.lowpass_hz is not None and not self.lowpass_hz > 0:
            raise ValueError("lowpass_hz must be positive or None")

    @staticmethod
    def ideal() -> SensorParams:
        """Perfect sensors: no noise, bias, quantisation or filter (the IMU still samples at its rate)."""
        return SensorParams(100.0, 0.0, 0.0, 0.0, 0.0, None, None)

    def imu_noise_std(self) -> np.ndarray:
        """Per-sample white-noise std of [attitude rotation vector (3), p, q, r] (rad, rad/s)."""
        return np.array([self.imu_angle_noise_rad] * 3 + [self.imu_rate_noise_rad_s] * 3)

    def imu_bias_std(self) -> np.ndarray:
        """Std of the constant bias of [attitude rotation vector (3), p, q, r] (rad, rad/s)."""
        return np.array([self.imu_angle_bias_rad] * 3 + [self.imu_rate_bias_rad_s] * 3)


class SensorKernel(NamedTuple):
    """`SensorParams` resolved for one plant step h (plain form for the compiled plant)."""

    counts_per_unit: np.ndarray  # (6,) counts per m (stages) and per rad (wheels); 0 = no quantisation
    enc_alpha: float  # low-pass coefficient at the plant rate (1 = no filter)
    imu_alpha: float  # low-pass coefficient at the IMU rate
    imu_div: int  # plant steps per IMU sample
    imu_std: np.ndarray  # (6,) per-sample white-noise std of the AHRS, rad and rad/s


def lowpass_alpha(cutoff_hz: float | None, dt_s: float) -> float:
    """Coefficient a of y += a (u - y): the exact discretisation of 1 / (s / w + 1)."""
    return 1.0 if cutoff_hz is None else 1.0 - math.exp(-2.0 * math.pi * cutoff_hz * dt_s)


def sensor_kernel(sp: SensorParams, mech: MechanicalParams, plant_dt_s: float) -> SensorKernel:
    """Resolve `sp` for a plant step; the IMU period must be a whole number of plant steps."""
    div = round(1.0 / (sp.imu_rate_hz * plant_dt_s))
    if div < 1 or abs(div * sp.imu_rate_hz * plant_dt_s - 1.0) > 1e-9:
        raise ValueError(f"the IMU rate {sp.imu_rate_hz} Hz must divide the plant rate {1 / plant_dt_s:g} Hz")
    if sp.encoder_counts_per_rev is None:
        cpu = np.zeros(6)
    else:
        n = float(sp.encoder_counts_per_rev)
        motor_rad_per_unit = mech.motor_rate_factors()  # motor rad per m or per wheel rad
        cpu = n * motor_rad_per_unit / (2.0 * math.pi)
    return SensorKernel(cpu, lowpass_alpha(sp.lowpass_hz, plant_dt_s), lowpass_alpha(sp.lowpass_hz, 1.0 / sp.imu_rate_hz), div, sp.imu_noise_std())


@inlined
def quantise_into(sk: SensorKernel, q: np.ndarray, out: np.ndarray) -> None:
    """out (6,) = encoder reading of the joint positions q (6,)."""
    for i in range(6):
        if sk.counts_per_unit[i] > 0.0:
            out[i] = np.round(q[i] * sk.counts_per_unit[i]) / sk.counts_per_unit[i]
        else:
            out[i] = q[i]


@kernel
def quantise(sk: SensorKernel, q: np.ndarray) -> np.ndarray:
    """The encoder reading as a new array (see `quantise_into`)."""
    out = np.empty(6)
    quantise_into(sk, q, out)
    return out


@inplace
def ahrs_sample_into(
    sk: SensorKernel, quat: np.ndarray, omega: np.ndarray, bias: np.ndarray, noise: np.ndarray, imu: np.ndarray, work: np.ndarray
) -> None:
    """One AHRS sample of the true attitude quat and body rate omega into the filtered output imu
    (7,) = [quaternion, p, q, r] (see the module docstring); bias (6,) and the standard normal draws
    noise (6,) are [rotation vector, rates]; work is (11,) scratch."""
    v, raw, d = work[0:3], work[3:7], work[7:11]
    for i in range(3):
        v[i] = bias[i] + noise[i] * sk.imu_std[i]
    att.step_into(quat, v, raw)
    att.conj_mul_into(imu[0:4], raw, d)
    att.log_into(d, v)
    for i in range(3):
        v[i] *= sk.imu_alpha
    att.step_into(imu[0:4], v, imu[0:4])
    for i in range(3):
        imu[4 + i] += sk.imu_alpha * (omega[i] + bias[3 + i] + noise[3 + i] * sk.imu_std[3 + i] - imu[4 + i])


@kernel
def ahrs_start(quat: np.ndarray, omega: np.ndarray, bias: np.ndarray) -> np.ndarray:
    """The AHRS output (7,) at rest on its bias: q exp(bias_angle), omega + bias_rate."""
    imu = np.empty(7)
    att.step_into(quat, bias[0:3], imu[0:4])
    imu[4:7] = omega + bias[3:6]
    return imu


@kernel
def assemble_measurement(g: Geometry, q_enc: np.ndarray, qd_enc: np.ndarray, imu: np.ndarray, pose: np.ndarray, rate: np.ndarray) -> None:
    """Fill pose (7,) = [P0, quaternion] and rate (6,) = [P0_dot, body rate] with what the
    controller sees (see module docstring)."""
    p0 = cockpit_position(g, q_enc)
    m = position_jacobian(g, q_enc, p0)
    pose[0:3] = p0
    rate[0:3] = m @ qd_enc[0:3]
    pose[3:7] = imu[0:4]
    rate[3:6] = imu[4:7]
