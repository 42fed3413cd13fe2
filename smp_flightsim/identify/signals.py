"""What identification reads from a run log: only what the rig reports (docs/rig.md, Identifying a
rig), checked, as the arrays the estimators take.

Read: the joints (stage positions and wheel angles: the encoders), the AHRS's attitude and body
rates (`meas_q*`, `meas_p/q/r`), the drive commands u1..u6 and the limit flags. Never read: the
simulation's truth (`x_m`, `qw`, `p_deg_s`, `dk*`), which a rig's log does not have.

Derived, per control instant t_k (period T):
- the drive twist, what the encoders imply: the translation P0(q) differenced, and the body rate
  omega_v = R^T (W(q) q_dot_wheels + C(q) q_dot_stages) (Eq. 1 in body form), with q_dot the
  central difference of the joints and R the AHRS attitude;
- its change over the triangle kernel around t_k: a_k = (vbar_{k+1/2} - vbar_{k-1/2}) / T of the
  interval means (exact for the translation, whose interval mean is the position difference);
- b_k = R^T e_z, gravity's direction in the body, for the centre-of-mass torque.
A log that cannot identify is refused in one line (`IdentifyError`): not complete, no commands, a
limit acting, too short, or not exciting the axes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from aircraft.trajectory import continuous
from smp_flightsim.geometry import attitude as att
from smp_flightsim.model.kinematics import cockpit_position, geometry, jacobian_parts
from smp_flightsim.model.params import MechanicalParams
from smp_flightsim.model.plant import describe_flags
from smp_flightsim.runlog import RunLogError, read_run_log
from smp_flightsim.runlog.columns import MEAS_QUAT

JOINTS = ("q1_m", "q2_m", "q3_m", "q4_rad", "q5_rad", "q6_rad")
MEAS_RATE = ("meas_p_deg_s", "meas_q_deg_s", "meas_r_deg_s")
COMMANDS = tuple(f"u{i}" for i in range(1, 7))
MIN_DURATION_S = 20.0
# why Eq. (2) does not hold for a rig log's commands
VELOCITY_WHY = ("the rig's drives are velocity-controlled: its logged commands u became velocity set-points through Table I's model "
                "(docs/hardware-protocol.md), so the mass properties, friction and centre of mass act inside the drives' servo loops, "
                "not on u; identify them from the drives' own current logs")  # fmt: skip
AHRS_WHY = ("the log does not describe the AHRS (the sidecar's sensors: its rate and low-pass filter; a rig's log has none), and "
            "the noise per reading is the noise before that filter")  # fmt: skip
# RMS per axis: below them the inertia and the friction's sign hide under the slip and the noise
MIN_RATE_RAD_S = math.radians(1.5)
MIN_ANGULAR_ACCEL_RAD_S2 = math.radians(6.0)


class IdentifyError(ValueError):
    """A log (or set of logs) that cannot identify the rig: one line naming what is missing."""


@dataclass(frozen=True)
class Signals:
    """One log's signals on its control grid t (n,), SI; rows 1..n-2 carry the derived ones."""

    path: Path
    t: np.ndarray  # (n,)
    dt: float  # control period T
    plant_dt: float  # the plant step the delay is resolved on (1 / plant_rate_hz, else T / 20)
    u: np.ndarray  # (n, 6) commands held over [t_k, t_k+1)
    quat: np.ndarray  # (n, 4) AHRS attitude
    gyro: np.ndarray  # (n, 3) AHRS body rate, rad/s
    wheel_rate: np.ndarray  # (n, 3) central differences of the wheel angles, rad/s
    wheel_cols: np.ndarray  # (n, 3, 3) R^T W[:, i]: the body rate per unit rate of wheel i
    coupling: np.ndarray  # (n, 3) R^T C q_dot_stages, rad/s
    contact_z: np.ndarray  # (n, 3) body z of the unit vector to each wheel's contact, (R^T n_i)_z
    omega_v: np.ndarray  # (n, 3) drive body rate, rad/s
    accel_rot: np.ndarray  # (n, 3) triangle-kernel change of the interval-mean drive body rate, rad/s^2
    accel_lin: np.ndarray  # (n, 3) the same of the cockpit velocity, m/s^2
    gravity_dir: np.ndarray  # (n, 3) R^T e_z
    imu_rate_hz: float
    lowpass_hz: float | None
    sidecar: dict
    forces: bool = True  # u acts as forces and torques (the simulated plant); False: velocity-controlled drives (a rig's log)
    ahrs_known: bool = True  # the sidecar describes the AHRS (its rate and low-pass), which the noise before its filter needs

    @property
    def inner(self) -> slice:
        return slice(1, len(self.t) - 1)


def _refuse(path: Path, why: str) -> IdentifyError:
    return IdentifyError(f"{path}: cannot identify: {why}")


def read_signals(path: Path, mech: MechanicalParams = MechanicalParams()) -> Signals:
    """The signals of one run log; IdentifyError (one line) for a log that cannot identify."""
    try:
        log = read_run_log(path)
    except RunLogError as exc:
        raise IdentifyError(str(exc)) from None
    meta = log.meta
    if meta.get("status") != "complete":
        reason = f" ({meta['reason']})" if meta.get("reason") else ""
        raise _refuse(path, f"the run is {meta.get('status')}{reason}, not complete: a truncated or aborted log")
    if log.warnings:
        raise _refuse(path, f"the log is damaged: {log.warnings[0]}")
    u = log.array(COMMANDS)
    if not np.all(np.isfinite(u)) or not np.any(u != 0.0):
        raise _refuse(path, "the log has no drive commands (u1..u6): identify needs what was commanded")
    q = log.array(JOINTS)
    quat = log.array(MEAS_QUAT)
    gyro = np.radians(log.array(MEAS_RATE))
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(quat)) and np.all(np.isfinite(gyro))):
        raise _refuse(path, "the joints or the AHRS columns have empty cells")
    flags = log.data["limit_flags"].astype(np.int64)
    if np.any(flags):
        acted = sorted({n for f in np.unique(flags[flags != 0]) for n in describe_flags(int(f))})
        raise _refuse(path, f"a limit acted in {int(np.count_nonzero(flags))} control steps ({', '.join(acted)}): "
                            "the drives did not do what was commanded; fly the excitation within the limits")  # fmt: skip
    t = log.data["time_s"]
    rate = float(meta.get("control_rate_hz") or 0.0)
    dt = 1.0 / rate if rate > 0 else float(np.median(np.diff(t)))
    if len(t) < 3 or t[-1] - t[0] < MIN_DURATION_S:
        raise _refuse(path, f"the log covers {t[-1] - t[0]:.1f} s; identify needs at least {MIN_DURATION_S:g} s of excitation")
    if np.max(np.abs(np.diff(t) - dt)) > 1e-6:
        raise _refuse(path, "the control instants are not evenly spaced")
    plant_rate = float(meta.get("plant_rate_hz") or 0.0)
    sensors: dict[str, Any] = meta["sensors"] if isinstance(meta.get("sensors"), dict) else {}
    n = len(t)
    g = geometry(mech)
    quat = continuous(quat)
    qd = np.zeros_like(q)
    qd[1:-1] = (q[2:] - q[:-2]) / (2 * dt)
    p0 = np.array([cockpit_position(g, q[k, 0:3]) for k in range(n)])
    wheel_cols = np.zeros((n, 3, 3))
    coupling = np.zeros((n, 3))
    contact_z = np.zeros((n, 3))
    omega_v = np.zeros((n, 3))
    gravity_dir = np.zeros((n, 3))
    rt = np.zeros((3, 3))
    for k in range(n):
        parts = jacobian_parts(g, q[k])
        att.matrix_into(quat[k], rt)
        r_t = rt.T
        wheel_cols[k] = r_t @ parts.wheel  # column i: wheel i
        coupling[k] = r_t @ (parts.coupling @ qd[k, 0:3])
        contact_z[k] = (parts.n @ rt)[:, 2]  # (R^T n_i)_z = n_i . R e_z
        omega_v[k] = wheel_cols[k] @ qd[k, 3:6] + coupling[k]
        gravity_dir[k] = r_t[:, 2]
    # interval means and their triangle-kernel change around each instant
    vbar = np.diff(p0, axis=0) / dt  # (n-1, 3), over [t_k, t_k+1]
    accel_lin = np.zeros((n, 3))
    accel_lin[1:-1] = np.diff(vbar, axis=0) / dt
    wbar = _interval_mean_body_rate(q, quat, g, dt)
    accel_rot = np.zeros((n, 3))
    accel_rot[1:-1] = np.diff(wbar, axis=0) / dt
    return Signals(
        path, t, dt, 1.0 / plant_rate if plant_rate > 0 else dt / 20.0, u, quat, gyro, qd[:, 3:6], wheel_cols,
        coupling, contact_z, omega_v, accel_rot, accel_lin, gravity_dir, float(sensors.get("imu_rate_hz") or 100.0),
        sensors.get("lowpass_hz"), meta, meta.get("plant") != "hardware", bool(sensors),
    )  # fmt: skip


def _interval_mean_body_rate(q: np.ndarray, quat: np.ndarray, g: object, dt: float) -> np.ndarray:
    """(n-1, 3): the drive body rate over each interval from the joints' differences, with J's
    blocks at the mid-interval joints and the mid-interval attitude (normalised mean)."""
    n = len(q)
    out = np.zeros((n - 1, 3))
    rt = np.zeros((3, 3))
    for k in range(n - 1):
        qm = 0.5 * (q[k] + q[k + 1])
        dq = (q[k + 1] - q[k]) / dt
        parts = jacobian_parts(g, qm)  # type: ignore[arg-type]
        qq = quat[k] + quat[k + 1]
        att.matrix_into(qq / np.linalg.norm(qq), rt)
        out[k] = rt.T @ (parts.wheel @ dq[3:6] + parts.coupling @ dq[0:3])
    return out


def check_excited(sig: Signals) -> None:
    """IdentifyError unless every rotational axis moves enough for its inertia and friction to show
    above the slip and the noise (`MIN_RATE_RAD_S`, `MIN_ANGULAR_ACCEL_RAD_S2` as RMS over the log;
    the identification scenario has about twice both)."""
    inner = sig.inner
    rate = np.sqrt(np.mean(sig.omega_v[inner] ** 2, axis=0))
    accel = np.sqrt(np.mean(sig.accel_rot[inner] ** 2, axis=0))
    weak = [a for a, r, c in zip(("roll", "pitch", "yaw"), rate, accel) if r < MIN_RATE_RAD_S or c < MIN_ANGULAR_ACCEL_RAD_S2]
    if weak:
        raise _refuse(sig.path, f"the log does not excite {', '.join(weak)} (RMS rate {', '.join(f'{math.degrees(r):.2g}' for r in rate)} deg/s "
                                f"and angular acceleration {', '.join(f'{math.degrees(c):.2g}' for c in accel)} deg/s^2 on roll, pitch, yaw; "
                                f"it needs {math.degrees(MIN_RATE_RAD_S):g} and {math.degrees(MIN_ANGULAR_ACCEL_RAD_S2):g} on each): "
                                "fly the identification scenario (`launch.py simulate --scenario identification`)")  # fmt: skip
