"""Tracking metrics over a run log's columns (log units: m and deg).

The errors are ref - platform: per position axis in the base frame; per rotation axis the
components of the attitude error's rotation vector log(R^T R_ref) in the platform's body axes
(`err_roll_deg` ...: roll about body x, pitch about body y, yaw about body z); and `attitude`,
the geodesic angle between the two attitudes (`att_err_deg`), whose maximum is the run's
orientation e_Max. Both come from the quaternions; Euler angles play no part.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from smp_flightsim.runlog import RunLog
from smp_flightsim.runlog.columns import ERROR_COLUMNS, POSE_COLUMNS, QUAT, REF_POSE_COLUMNS, REF_QUAT

AXES = ("x", "y", "z", "roll", "pitch", "yaw")
ALL_AXES = AXES + ("attitude",)


def axis_errors(log: RunLog) -> np.ndarray:
    """(rows, 7) ref - platform per axis of `ALL_AXES` (m, deg; the attitude's is the angle)."""
    pos = log.array(REF_POSE_COLUMNS[0:3]) - log.array(POSE_COLUMNS[0:3])
    rot = log.array(ERROR_COLUMNS[1:4] + ERROR_COLUMNS[0:1])
    return np.hstack([pos, rot])


@dataclass(frozen=True)
class AxisError:
    """RMSE and maximum absolute error of one axis over a window (m or deg)."""

    rmse: float
    emax: float


def tracking_errors(log: RunLog, t_from_s: float = 0.0, t_to_s: float = float("inf")) -> dict[str, AxisError]:
    """RMSE and e_Max of ref - true pose over t_from_s <= t <= t_to_s, per axis of `ALL_AXES`."""
    t = log.data["time_s"]
    sel = (t >= t_from_s) & (t <= t_to_s)
    if not np.any(sel):
        raise ValueError(f"no rows between {t_from_s} s and {t_to_s} s")
    e = axis_errors(log)[sel]
    return {a: AxisError(float(np.sqrt(np.mean(e[:, i] ** 2))), float(np.max(np.abs(e[:, i])))) for i, a in enumerate(ALL_AXES)}



@dataclass(frozen=True)
class Effort:
    """The paper's control effort sum ||u||^2 dt (Fig. 9), split at t_split_s. Rotational in
    (N m)^2 s; translational in N^2 s without the weight m g that holding the cockpit costs."""

    rotational_transient: float
    rotational_steady: float
    translational_transient: float
    translational_steady: float


def control_effort(log: RunLog, t_split_s: float, weight_n: float) -> Effort:
    t = log.data["time_s"]
    u = log.array([f"u{i}" for i in range(1, 7)]).copy()
    u[:, 2] -= weight_n
    dt = np.diff(t, append=t[-1] + (t[-1] - t[-2] if len(t) > 1 else 0.0))
    rot = np.sum(u[:, 3:6] ** 2, axis=1) * dt
    tra = np.sum(u[:, 0:3] ** 2, axis=1) * dt
    early = t < t_split_s
    return Effort(float(rot[early].sum()), float(rot[~early].sum()), float(tra[early].sum()), float(tra[~early].sum()))


def torque_chatter(log: RunLog, t_from_s: float = 0.0) -> float:
    """The RMS over control steps from t_from_s of the change of the rotational torque from one
    step to the next, |u_rot,k - u_rot,k-1| (N m): the buzz a noisy or high-gain controller puts
    into the cockpit, which tracking errors do not show."""
    t = log.data["time_s"]
    u = log.array(("u4", "u5", "u6"))[t >= t_from_s]
    if len(u) < 2:
        return 0.0
    return float(np.sqrt(np.mean(np.sum(np.diff(u, axis=0) ** 2, axis=1))))


def convergence_time(log: RunLog, axis: str, band: float) -> float | None:
    """First time after which |ref - pose| on `axis` stays within `band` (m or deg); None if never."""
    e = np.abs(axis_errors(log)[:, ALL_AXES.index(axis)])
    outside = np.nonzero(e > band)[0]
    t = log.data["time_s"]
    if outside.size == 0:
        return float(t[0])
    if outside[-1] == len(t) - 1:
        return None
    return float(t[outside[-1] + 1])


def _angles_from_start(log: RunLog, quat_columns: tuple[str, ...]) -> np.ndarray:
    """(rows, 3) the rotation vector (deg) of the attitude in quat_columns relative to the
    reference's first attitude: for motion about one axis its angle, continuous while within
    180 deg of the start."""
    quat = lambda names: Rotation.from_quat(log.array(names), scalar_first=True)  # noqa: E731
    return (quat(REF_QUAT)[0].inv() * quat(quat_columns)).as_rotvec(degrees=True)


def lag_s(log: RunLog, axis: str, t_from_s: float = 0.0, max_lag_s: float = 2.0) -> float | None:
    """Delay of the response behind the reference on `axis` (s, > 0 when it lags), from the peak
    of their cross-correlation (Pearson coefficient over each lag's overlap) over t >= t_from_s,
    refined by a parabola through the peak. Position axes compare positions; rotation axes the
    attitudes' rotation vectors relative to the reference's first attitude, about that axis (not
    the derived Euler angles, which jump at the vertical). None when the reference does not move
    in the window (a hold has no lag to measure)."""
    i = AXES.index(axis)
    t = log.data["time_s"]
    sel = t >= t_from_s
    if i < 3:
        r, y = log.data[REF_POSE_COLUMNS[i]][sel], log.data[POSE_COLUMNS[i]][sel]
    else:
        r, y = _angles_from_start(log, REF_QUAT)[sel, i - 3], _angles_from_start(log, QUAT)[sel, i - 3]
    if np.ptp(r) <= 1e-12 * max(1.0, float(np.max(np.abs(r)))):
        return None
    dt = float(np.median(np.diff(t)))
    n = min(int(round(max_lag_s / dt)), len(r) - 2)
    lags = np.arange(-n, n + 1)
    c = np.array([_pearson(r[max(0, -k) : len(r) - max(0, k)], y[max(0, k) : len(y) - max(0, -k)]) for k in lags])
    j = int(np.argmax(c))
    frac = 0.0
    if 0 < j < len(c) - 1:
        den = c[j - 1] - 2 * c[j] + c[j + 1]
        frac = 0.5 * (c[j - 1] - c[j + 1]) / den if den != 0 else 0.0
    return float((lags[j] + frac) * dt)


def _pearson(a: np.ndarray, b: np.ndarray) -> float:
    a, b = a - a.mean(), b - b.mean()
    den = float(np.sqrt(np.dot(a, a) * np.dot(b, b)))
    return float(np.dot(a, b)) / den if den > 0 else 0.0


def finite_time_bound(sigma0: np.ndarray, inertia_norm: float, k1: float, p: float) -> float:
    """T1 of Theorem 1 from Eqs. (11)-(12) with alpha_1 = k1 (2 / ||M_A||)^((p+1)/2) (the exponent the
    printed (11) drops): T1 = 2 V1(0)^((1-p)/2) / ((1 - p) alpha_1), V1(0) = 1/2 ||M_A|| |sigma0|^2
    (M_A is a multiple of the identity at zero pitch with I_a = I_t)."""
    v1 = 0.5 * inertia_norm * float(np.dot(sigma0, sigma0))
    alpha1 = k1 * (2.0 / inertia_norm) ** ((p + 1.0) / 2.0)
    return 2.0 * v1 ** ((1.0 - p) / 2.0) / ((1.0 - p) * alpha1)


def reaching_time(log: RunLog, columns: tuple[str, ...], fraction: float = 0.05, floor: float = 2e-3) -> float | None:
    """First time after which ||sigma|| (over `columns`) stays below max(fraction ||sigma(0)||, floor)."""
    s = np.linalg.norm(log.array(columns), axis=1)
    if np.isnan(s[0]):
        return None
    band = max(fraction * s[0], floor)
    above = np.nonzero(s > band)[0]
    t = log.data["time_s"]
    if above.size == 0:
        return float(t[0])
    return None if above[-1] == len(t) - 1 else float(t[above[-1] + 1])
