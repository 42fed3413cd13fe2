"""The motion at the pilot's head, in the aircraft and on the platform, from a run log.

Head axes: the cockpit's body axes, forward-left-up (`cueing.washout`), with the aircraft's
motion turned into them (the log's `aircraft_*` columns already are). The head sits at `head_m`
from the cockpit centre, in those axes (default the centre).

Specific force (m/s^2, gravity included, what the otoliths sense; at rest it reads (0, 0, +g)):
    f = R^T (a + g e_z) + alpha x r + omega x (omega x r)
with R the attitude (body -> base, Z up), a the centre's acceleration in the base frame, omega and
alpha the body rate and its derivative (body axes), r the head offset (body axes).
- The aircraft's: the log's `aircraft_f*_m_s2` (JSBSim's at the pilot), taken as at the head.
- The platform's: a and alpha are not logged; they come from the logged true velocity and body
  rates by central differences (`numpy.gradient`), which is the mean of the true acceleration over
  the two control steps around each row (exact from the samples, no model), so the acceleration
  of a sine at omega is reduced by sin(omega dt) / (omega dt) (1.7 % at 15.85 rad/s and 50 Hz).
- The reference's: from the logged reference acceleration and body-rate derivative (exact).
g is the plant's (`model.params.GRAVITY_M_S2`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from smp_flightsim.model.params import GRAVITY_M_S2
from smp_flightsim.runlog import REF_ACCEL_COLUMNS, REF_RATE_COLUMNS, RunLog
from smp_flightsim.runlog.columns import CUE_FORCE, CUE_RATE, QUAT, REF_QUAT, TWIST

_DEG = np.pi / 180.0


def specific_force_at_head(quat: np.ndarray, accel_base_m_s2: np.ndarray, rate_rad_s: np.ndarray, rate_dot_rad_s2: np.ndarray,
                           head_m: np.ndarray = np.zeros(3), gravity_m_s2: float = GRAVITY_M_S2) -> np.ndarray:  # fmt: skip
    """(n, 3) the specific force at the head in body axes (module docstring) of attitudes quat
    (n, 4; w, x, y, z, body -> base), the centre's acceleration (n, 3, base frame), the body rates
    and their derivative (n, 3, body axes); head_m (3,) the head's offset in body axes."""
    lifted = np.asarray(accel_base_m_s2, dtype=np.float64) + np.array([0.0, 0.0, gravity_m_s2])
    f = Rotation.from_quat(np.asarray(quat, dtype=np.float64), scalar_first=True).inv().apply(lifted)
    r = np.broadcast_to(np.asarray(head_m, dtype=np.float64), f.shape)
    w = np.asarray(rate_rad_s, dtype=np.float64)
    return f + np.cross(rate_dot_rad_s2, r) + np.cross(w, np.cross(w, r))


@dataclass(frozen=True)
class HeadMotion:
    """Body rates (rad/s) and specific force at the head (m/s^2), (n, 3) each in head axes, of the
    aircraft (None when the log has none: a scenario, or a log from before the specific-force
    columns for `aircraft_force_m_s2`), the platform (true in simulation, measured on the rig) and
    its reference."""

    time_s: np.ndarray
    head_m: tuple[float, float, float]
    aircraft_rate_rad_s: np.ndarray | None
    aircraft_force_m_s2: np.ndarray | None
    platform_rate_rad_s: np.ndarray
    platform_force_m_s2: np.ndarray
    reference_rate_rad_s: np.ndarray
    reference_force_m_s2: np.ndarray
    notes: tuple[str, ...] = ()


def _column(log: RunLog, names: tuple[str, ...], rows: slice) -> np.ndarray | None:
    if not all(c in log.data for c in names):
        return None
    a = log.array(names)[rows]
    return a if np.all(np.isfinite(a)) else None


def _known_stretch(log: RunLog) -> tuple[slice, list[str]]:
    """The longest run of rows in which the aircraft is known (a live run has none before its first
    packet), and a note when that is not every row."""
    n = len(log.data["time_s"])
    if not all(c in log.data for c in CUE_RATE):
        return slice(0, n), []
    known = np.all(np.isfinite(log.array(CUE_RATE)), axis=1)
    if known.all() or not known.any():
        return slice(0, n), []
    edges = np.flatnonzero(np.diff(np.r_[0, known.astype(np.int8), 0]))
    starts, ends = edges[0::2], edges[1::2]
    k = int(np.argmax(ends - starts))
    t = log.data["time_s"]
    return slice(int(starts[k]), int(ends[k])), [
        f"the aircraft was unknown in {n - int(known.sum())} of {n} rows (no telemetry yet, or lost): the report covers t = "
        f"{t[starts[k]]:.2f}..{t[ends[k] - 1]:.2f} s, the longest stretch with it"]  # fmt: skip


def head_motion(log: RunLog, head_m: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> HeadMotion:
    """The motion at the head over a log (module docstring), over the longest stretch of rows in
    which the aircraft is known (`notes` says when that is not all of them). ValueError when it has
    fewer than three rows or no platform rates (a version-1 log)."""
    rows, notes = _known_stretch(log)
    t = log.data["time_s"][rows]
    if len(t) < 3:
        raise ValueError(f"the log has {len(t)} rows{' with the aircraft known' if notes else ''}: at least 3 are needed")
    twist = log.array(TWIST)[rows]
    if not np.all(np.isfinite(twist)):
        raise ValueError("the log has no platform rates (a version-1 log, or empty cells): the motion at the head is unknown")
    head = np.asarray(head_m, dtype=np.float64)
    vel, w = twist[:, 0:3], twist[:, 3:6] * _DEG
    platform = specific_force_at_head(log.array(QUAT)[rows], np.gradient(vel, t, axis=0), w, np.gradient(w, t, axis=0), head)
    ref_rate, ref_accel = log.array(REF_RATE_COLUMNS)[rows], log.array(REF_ACCEL_COLUMNS)[rows]
    w_ref = ref_rate[:, 3:6] * _DEG
    reference = specific_force_at_head(log.array(REF_QUAT)[rows], ref_accel[:, 0:3], w_ref, ref_accel[:, 3:6] * _DEG, head)
    ac_rate = _column(log, CUE_RATE, rows)
    return HeadMotion(t, (float(head[0]), float(head[1]), float(head[2])), None if ac_rate is None else ac_rate * _DEG,
                      _column(log, CUE_FORCE, rows), w, platform, w_ref, reference, tuple(notes))  # fmt: skip
