"""Writing run-log rows from the loop's arrays (compiled: the simulated and the hardware loops use
it every control step), and version 1's columns turned into version 2's.

Log units: m, deg, deg/s, deg/s^2; quaternions as they are. See `columns`.
"""

from __future__ import annotations

import math

import numpy as np

from smp_flightsim.geometry import attitude as att
from smp_flightsim.jit import kernel
from smp_flightsim.runlog.columns import (
    COLUMNS,
    CUE_COLUMNS,
    ERROR_COLUMNS,
    INDEX,
    MEAS_POSE_COLUMNS,
    MEAS_QUAT,
    MEAS_TWIST,
    POSE_COLUMNS,
    QUAT,
    REF_ACCEL_COLUMNS,
    REF_POSE_COLUMNS,
    REF_QUAT,
    REF_RATE_COLUMNS,
    TWIST,
    V1_REF_ACCEL_COLUMNS,
    V1_REF_RATE_COLUMNS,
)

_DEG = 180.0 / math.pi
_FIRSTS = ("x_m", "qw", "xdot_m_s", "meas_x_m", "meas_qw", "meas_xdot_m_s", "q1_m", "q1dot_m_s", "u1", "limit_flags", "dk1",
           "qa1_rad_s", "dk_hat1", "sigma1", "att_err_deg", "ref_qw")  # fmt: skip
AT = np.array([INDEX[c] for c in _FIRSTS])  # where `record` writes


@kernel
def _pose_cells(row: np.ndarray, i_pose: int, i_quat: int, i_twist: int, pose: np.ndarray, twist: np.ndarray, near: np.ndarray) -> None:
    e = np.empty(3)
    att.euler_into(pose[3:7], near, e)
    near[:] = e
    for j in range(3):
        row[i_pose + j] = pose[j]
        row[i_pose + 3 + j] = e[j] * _DEG
        row[i_twist + j] = twist[j]
        row[i_twist + 3 + j] = twist[3 + j] * _DEG
    for j in range(4):
        row[i_quat + j] = pose[3 + j]


@kernel
def record(
    at: np.ndarray, row: np.ndarray, near: np.ndarray, x: np.ndarray, xd: np.ndarray, mpose: np.ndarray, mrate: np.ndarray,
    q: np.ndarray, qd: np.ndarray, u: np.ndarray, dk_hat: np.ndarray, sigma: np.ndarray, flags: int, dk: np.ndarray,
    motor_factor: np.ndarray,
) -> int:
    """Write the platform's and the command's cells of one row (the reference's are in it already):
    the true pose x (7,) and twist xd (6,), the measurement, the joints, the command u (6,), the
    Delta_K estimate and sigma (6,) (NaN where a controller reports none), the limit bits, the true Delta_K (NaN on the rig)
    and the motor rates; near (2, 3) holds the previous row's Euler angles (rad) of the true and
    measured attitude and receives this row's. Returns 1 (nothing written) if u is not finite, 2
    if the state is not finite, else 0."""
    for j in range(6):
        if not np.isfinite(u[j]):
            return 1
    _pose_cells(row, at[0], at[1], at[2], x, xd, near[0])
    _pose_cells(row, at[3], at[4], at[5], mpose, mrate, near[1])
    for j in range(6):
        row[at[6] + j] = q[j]
        row[at[7] + j] = qd[j]
        row[at[8] + j] = u[j]
        row[at[10] + j] = dk[j]
        row[at[11] + j] = motor_factor[j] * qd[j]
        row[at[12] + j] = dk_hat[j]
        row[at[13] + j] = sigma[j]
    row[at[9]] = flags
    e = np.empty(3)
    row[at[14]] = att.error_into(x[3:7], row[at[15] : at[15] + 4], e) * _DEG
    for j in range(3):
        row[at[14] + 1 + j] = e[j] * _DEG
    return 0 if np.all(np.isfinite(x)) and np.all(np.isfinite(xd)) else 2


def reference_table(t: np.ndarray, pose: np.ndarray, rate: np.ndarray, accel: np.ndarray, cue: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(table, near): the log's rows (n, len(COLUMNS)) for the times t (n,) (s), NaN but for the
    time and the reference's cells, filled from the absolute reference pose (n, 7), rate and accel
    (n, 6) (SI) and, when given, the aircraft's cells from cue (n, `cueing.chain.CUE_WIDTH`: quaternion,
    body rates rad/s, cue gap rad, specific force m/s^2); and `record`'s Euler memory near (2, 3) for the first row: the
    platform's angles start on the reference's branches."""
    table = empty_table(len(t))
    table[:, 0] = t
    euler = att.euler_series(np.ascontiguousarray(pose[:, 3:7]), np.zeros(3))
    cols = lambda names: [INDEX[c] for c in names]  # noqa: E731
    table[:, cols(REF_POSE_COLUMNS[0:3])] = pose[:, 0:3]
    table[:, cols(REF_POSE_COLUMNS[3:6])] = euler * _DEG
    table[:, cols(REF_QUAT)] = pose[:, 3:7]
    scale = np.array([1.0, 1.0, 1.0, _DEG, _DEG, _DEG])
    table[:, cols(REF_RATE_COLUMNS)] = rate * scale
    table[:, cols(REF_ACCEL_COLUMNS)] = accel * scale
    if cue is not None:
        table[:, cols(CUE_COLUMNS)] = cue * np.array([1.0, 1.0, 1.0, 1.0, _DEG, _DEG, _DEG, _DEG, 1.0, 1.0, 1.0, _DEG])
    return table, np.tile(euler[0], (2, 1))


def upgrade_v1(data: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Version 2's columns from a version-1 log's (ZYX Euler attitude, Euler-rate reference
    derivatives, generalised torques, Euler-rate slip): quaternions from the Euler angles, body
    rates from the Euler rates, body torques E^-T u at the measured angles (what the controller
    used), the slip and its estimate as body rates at the true and the measured angles, the
    attitude error; the platform's rates, which version 1 did not record, are NaN."""
    n = len(data["time_s"])
    rad = math.pi / 180.0
    out = dict(data)
    quats, euler = {}, {}
    for names, quat_names in ((REF_POSE_COLUMNS, REF_QUAT), (POSE_COLUMNS, QUAT), (MEAS_POSE_COLUMNS, MEAS_QUAT)):
        euler[quat_names] = np.ascontiguousarray(np.column_stack([data[c] for c in names[3:6]]) * rad)
        quats[quat_names] = att.quaternions_from_euler(euler[quat_names])
        for j, c in enumerate(quat_names):
            out[c] = quats[quat_names][:, j]
    nan = np.full(n, np.nan)
    zeros = np.zeros((n, 3))
    if all(c in data for c in V1_REF_RATE_COLUMNS + V1_REF_ACCEL_COLUMNS):
        eta_d = np.column_stack([data[c] for c in V1_REF_RATE_COLUMNS[3:6]]) * rad
        eta_dd = np.column_stack([data[c] for c in V1_REF_ACCEL_COLUMNS[3:6]]) * rad
        w, wd = att.body_rates_series(euler[REF_QUAT], np.ascontiguousarray(eta_d), np.ascontiguousarray(eta_dd))
        for j in range(3):
            out[REF_RATE_COLUMNS[j]] = data[V1_REF_RATE_COLUMNS[j]]
            out[REF_ACCEL_COLUMNS[j]] = data[V1_REF_ACCEL_COLUMNS[j]]
            out[REF_RATE_COLUMNS[3 + j]] = w[:, j] / rad
            out[REF_ACCEL_COLUMNS[3 + j]] = wd[:, j] / rad
    for names, at_angles in ((("dk4", "dk5", "dk6"), euler[QUAT]), (("dk_hat4", "dk_hat5", "dk_hat6"), euler[MEAS_QUAT])):
        if all(c in data for c in names):
            body, _ = att.body_rates_series(at_angles, np.ascontiguousarray(np.column_stack([data[c] for c in names])), zeros)
            for j, c in enumerate(names):
                out[c] = body[:, j]
    torque, tau = np.column_stack([data[f"u{i}"] for i in (4, 5, 6)]), np.empty(3)
    m = euler[MEAS_QUAT]
    for k in range(n):
        att.generalised_to_body_torque_into(m[k, 0], m[k, 1], np.ascontiguousarray(torque[k]), tau)
        torque[k] = tau
    for j in range(3):
        out[f"u{4 + j}"] = torque[:, j]
    for c in TWIST + MEAS_TWIST:
        out.setdefault(c, nan.copy())
    err = att.error_series(quats[QUAT], quats[REF_QUAT])
    out[ERROR_COLUMNS[0]] = err[:, 0] / rad
    for j in range(3):
        out[ERROR_COLUMNS[1 + j]] = err[:, 1 + j] / rad
    return out


def empty_table(n: int) -> np.ndarray:
    """n rows of NaN in the log's column order."""
    return np.full((n, len(COLUMNS)), np.nan)
