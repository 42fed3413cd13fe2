"""Validating a rig description against logs it was not identified from (`launch.py identify
--compare FILE.toml LOG...`; docs/rig.md, Validating a rig description): from each log's measured
motion, what the model predicts of the drive commands and of the measured rates one control step
ahead, as MATLAB's `compare` fit per cent per channel, beside the same for a baseline (by default
Table I without uncertainty: the nominal model the controllers are designed on).

Predictions (the model's parameters from its catalogue columns, absent ones nil):
- **Commands u1..u6**: Eq. (2) of `estimate` evaluated on the measured motion at each instant,
  the command the motion implies as the triangle kernel around t_k averages it, against the log's
  commands averaged the same way at the model's delay. The drive rate is the encoders' (made
  instantaneous with the model's inertia and delay, `estimate.sharpened`), the rate in the
  friction and gyroscopic terms that plus the model's slip.
- **Rates p, q, r**: the AHRS's rate at t_k+1 from its rate at t_k and one step of the model's
  rotational dynamics under the commands as they act (delayed), seen through the AHRS's lag.

Fit per cent: 100 (1 - |y - y_hat| / |y - mean(y)|), the norm over the log (Ljung; MATLAB's
`compare`). An axis moves when its RMS rate exceeds `MOVING_RATE_RAD_S` (rotation) or its RMS
velocity `MOVING_SPEED_M_S` (translation); a still axis's fit is reported but not judged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from smp_flightsim.identify import estimate as est
from smp_flightsim.identify.signals import VELOCITY_WHY, IdentifyError, Signals, read_signals
from smp_flightsim.model.params import MechanicalParams
from smp_flightsim.model.rig import Rig

CHANNELS = ("u1", "u2", "u3", "u4", "u5", "u6", "p", "q", "r")
MOVING_RATE_RAD_S = math.radians(0.5)
MOVING_SPEED_M_S = 0.005


@dataclass(frozen=True)
class Model:
    """What the predictions take of a rig (SI): Eq. (2)'s parameters, the delay, Eq. (1)'s slip terms."""

    name: str
    theta: np.ndarray  # [I_a, I_t, m r_x, m r_y, m r_z, F_roll, F_pitch, F_yaw], `estimate.Dynamics.theta`
    mass: float
    delay_s: float
    kinematic: np.ndarray  # [s1, s2, s3, flattening, coupling]

    @staticmethod
    def of(rig: Rig, mech: MechanicalParams = MechanicalParams()) -> Model:
        v = rig.values()

        def at(c: str) -> float:
            return float(v.get(c, 0.0))

        mass = mech.mass_kg + at("mass_kg")
        theta = np.array([mech.inertia_axial_kg_m2 + at("inertia_axial_kg_m2"), mech.inertia_transverse_kg_m2 + at("inertia_transverse_kg_m2"),
                          *(mass * 1e-3 * at(f"com_offset_mm_{a}") for a in "xyz"), *(at(f"friction_n_m_{a}") for a in ("roll", "pitch", "yaw"))])  # fmt: skip
        kinematic = np.array([at("wheel_slip_1"), at("wheel_slip_2"), at("wheel_slip_3"), at("sphere_flattening"), at("coupling_error")])
        return Model(rig.name, theta, mass, 1e-3 * at("control_delay_ms"), kinematic)

    def instantaneous(self, sig: Signals) -> Signals:
        """The log's signals with the drive rate at each instant under this model (`estimate.sharpened`)."""
        return est.sharpened([sig], float(self.theta[0]), float(self.theta[1]), self.delay_s)[0]


def fit_percent(y: np.ndarray, y_hat: np.ndarray) -> float:
    """MATLAB's fit: 100 (1 - |y - y_hat| / |y - mean(y)|) (minus infinity for a constant y)."""
    spread = float(np.linalg.norm(y - y.mean()))
    return 100.0 * (1.0 - float(np.linalg.norm(y - y_hat)) / spread) if spread > 0 else -math.inf


def predictions(sig: Signals, model: Model, ahrs_delay_s: float, g: float) -> tuple[np.ndarray, np.ndarray]:
    """(measured, predicted), each (m, 9) over the channels u1..u6, p, q, r (rows: the instants
    both cover), from a log's signals with the drive rate made instantaneous by this model
    (`Model.instantaneous`)."""
    true_rate = est.slipped_rate(sig, model.kinematic)
    x_rot, x_lin = est.dyn_rows(sig, true_rate, np.zeros(3), g)
    m = len(sig.t) - 2
    u_hat = np.column_stack([(model.mass * x_lin).reshape(m, 3), (x_rot @ model.theta).reshape(m, 3)])
    u_meas = est.delayed_kernel_mean(sig, model.delay_s)[sig.inner]
    # one step of the rotational dynamics from the AHRS's rate at t_k to t_k+1, the commands delayed
    at = est.held_integrals(sig, model.delay_s)
    t, dt = sig.t - ahrs_delay_s, sig.dt
    u_mean = (at(t[1:])[1] - at(t[:-1])[1]) / dt  # (n-1, 6): u(t - d) averaged over each step
    w = est.shift(true_rate, sig.t, ahrs_delay_s)
    wm = 0.5 * (w[1:] + w[:-1])
    b = est.shift(sig.gravity_dir, sig.t, ahrs_delay_s)
    bm = 0.5 * (b[1:] + b[:-1]) * g
    ia, it = model.theta[0], model.theta[1]
    r = model.theta[2:5]
    tau = u_mean[:, 3:6] - np.cross(r, bm) - model.theta[5:8] * np.tanh(wm / est.FRICTION_SMOOTHING)
    gyro_terms = np.column_stack([np.zeros(len(wm)), (ia - it) * wm[:, 0] * wm[:, 2], -(ia - it) * wm[:, 0] * wm[:, 1]])
    accel = (tau - gyro_terms) / np.array([ia, it, it])
    rate_hat = sig.gyro[:-1] + accel * dt  # at t_1 .. t_n-1
    # the rows both cover: instants 1 .. n-2
    return np.column_stack([u_meas, sig.gyro[1:-1]]), np.column_stack([u_hat, rate_hat[:-1]])


@dataclass(frozen=True)
class LogFit:
    path: Path
    moving: dict[str, bool]  # per channel
    fits: dict[str, dict[str, float]]  # model name -> channel -> fit per cent


def compare(models: list[Model], paths: list[Path], mech: MechanicalParams = MechanicalParams()) -> list[LogFit]:
    """Every model's fit per cent per channel on every log (`IdentifyError` for a log that cannot be read)."""
    out = []
    for path in paths:
        sig = read_signals(path, mech)
        if not sig.forces:
            raise IdentifyError(f"{path}: cannot compare: {VELOCITY_WHY}")
        # the AHRS's lag, which belongs to the sensor, not the models: stage 1 on this log
        lag = est.kinematics([sig]).ahrs_delay_s
        inner = sig.inner
        rate_rms = np.sqrt(np.mean(sig.omega_v[inner] ** 2, axis=0))
        speed = np.sqrt(np.mean(_cockpit_velocity(sig)[inner] ** 2, axis=0))
        moving = {c: bool(s >= MOVING_SPEED_M_S) for c, s in zip(CHANNELS[0:3], speed)}
        moving |= {c: bool(r >= MOVING_RATE_RAD_S) for c, r in zip(CHANNELS[3:6], rate_rms)}
        moving |= {c: bool(r >= MOVING_RATE_RAD_S) for c, r in zip(CHANNELS[6:9], rate_rms)}
        fits = {}
        for model in models:
            y, y_hat = predictions(model.instantaneous(sig), model, lag, mech.gravity_m_s2)
            fits[model.name] = {c: fit_percent(y[:, j], y_hat[:, j]) for j, c in enumerate(CHANNELS)}
        out.append(LogFit(path, moving, fits))
    return out


def _cockpit_velocity(sig: Signals) -> np.ndarray:
    """(n, 3) the cockpit's velocity about its mean, the running sum of its kernel accelerations."""
    v = np.zeros((len(sig.t), 3))
    v[1:] = np.cumsum(sig.accel_lin * sig.dt, axis=0)[:-1]
    return v - v.mean(axis=0)
