"""The motion at the pilot's head, in the aircraft and on the platform, from a run log.

Head axes: the cockpit's body axes, forward-left-up (`cueing.washout`), with the aircraft's
motion turned into them (the log's `aircraft_*` columns already are). The head sits at `head_m`
from the cockpit centre, in those axes (default the centre).

Specific force (m/s^2, gravity included, what the otoliths sense; at rest it reads (0, 0, +g)):
    f = R^T (a + g e_z) + alpha x r + omega x (omega x r)
with R the attitude (body -> base, Z up), a the centre's acceleration in the base frame, omega and
alpha the body rate and its derivative (body axes), r the head offset (body axes).
- The aircraft's: the log's `aircraft_f*_m_s2` (JSBSim's at the pilot, or a flight log's), taken
  as at the head (`head_m` moves the platform's point only).
- The platform's: a and alpha are not logged; they come from the logged velocity and body rates
  (true in simulation, measured on the rig) by central differences (`numpy.gradient`), which is
  the mean of the acceleration over the two control steps around each row (exact from the
  samples, no model), so the acceleration of a sine at omega is reduced by sin(omega dt) /
  (omega dt) (1.7 % at 15.85 rad/s and 50 Hz).
- The reference's (what the washout and the rotation stage asked of the platform): the same from
  the logged reference velocity and body rates, so that it and the platform's are alike (the
  logged reference acceleration is each step's mean, `cueing.filters`, not a central difference).
g is the plant's (`model.params.GRAVITY_M_S2`).

Rows: the longest stretch on one uniform time step in which the aircraft is known (a live run
before its first packet, a rig run that skipped a missed deadline); `notes` says what was left
out, and what else a reader must know (a rig's measured motion, a run that did not complete, a
flight log's made-up or differentiated specific force, a cue gap).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from smp_flightsim.model.params import GRAVITY_M_S2
from smp_flightsim.runlog import REF_RATE_COLUMNS, RunLog
from smp_flightsim.runlog.columns import CUE_FORCE, CUE_GAP, CUE_RATE, QUAT, REF_QUAT, TWIST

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


def on_step(steps_s: np.ndarray, dt_s: float) -> np.ndarray:
    """Which time steps (s) are the step dt_s (to a millionth of it, or of a second)."""
    return np.abs(steps_s - dt_s) <= 1e-6 * max(dt_s, 1.0)


def _stretch(log: RunLog) -> tuple[slice, list[str]]:
    """The longest run of rows on the log's usual time step in which the aircraft is known (when
    the log has it), and a note when that is not every row."""
    t = log.data["time_s"]
    n = len(t)
    if n < 3:
        return slice(0, n), []
    steps = np.diff(t)
    dt = float(np.median(steps))
    good = np.ones(n, dtype=bool)
    if all(c in log.data for c in CUE_RATE):
        known = np.all(np.isfinite(log.array(CUE_RATE)), axis=1)
        good = known if known.any() else good
    joined = np.r_[False, on_step(steps, dt)]  # row k follows row k - 1 by one step
    cont = np.r_[False, good[1:] & good[:-1] & joined[1:]]  # row k continues a good stretch
    ids = np.cumsum(~cont) - 1  # the stretch of each row (a bad row is one of its own, weighing nothing)
    best = int(np.argmax(np.bincount(ids, weights=good)))
    at = np.flatnonzero(ids == best)
    rows = slice(int(at[0]), int(at[-1]) + 1)
    if rows.stop - rows.start == n:
        return rows, []
    unknown = n - int(good.sum())
    why = [f"the aircraft was unknown in {unknown} rows (no telemetry yet, or lost)"] if unknown else []
    if not np.all(joined[1:]):
        why.append(f"the time step was not {dt * 1e3:.0f} ms at {int(np.count_nonzero(~joined[1:]))} rows (skipped periods)")
    return rows, [f"{'; '.join(why)}: the report covers t = {t[rows.start]:.2f}..{t[rows.stop - 1]:.2f} s ({rows.stop - rows.start} of {n} rows), "
                  "the longest stretch on one time step with the aircraft known"]  # fmt: skip


def _context(log: RunLog) -> list[str]:
    """What a reader of a report on `log` must know beyond its numbers."""
    m, out = log.meta, []
    if m.get("plant") == "hardware":
        out.append("a rig run: the platform's motion is the measured one (encoders and AHRS, differentiated), not the true one")
    if m.get("status", "complete") != "complete":  # (a log in memory, not written, has none)
        out.append(f"the run's status is {m.get('status')!r}: the report covers the rows it wrote")
    impact = (m.get("flight") or {}).get("impact") or m.get("impact")
    if impact:
        out.append(f"the aircraft hit the ground at t = {impact['at_s']:.2f} s, {impact['reason']}: the run ends at the impact")
    for note in m.get("flight_log_notes") or ():
        if "position twice" in note:
            out.append("the flight log had no accelerations: the aircraft's specific force is its position differentiated twice")
    if CUE_GAP in log.data and np.any(np.isfinite(log.data[CUE_GAP])) and np.nanmax(log.data[CUE_GAP]) > 1.0:
        out.append(f"the aircraft outran the platform (cue gap up to {np.nanmax(log.data[CUE_GAP]):.1f} deg): the perceived rotation error "
                   "includes what the rotation stage left out; the motion delay is against the platform's reference")  # fmt: skip
    return out


def head_motion(log: RunLog, head_m: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> HeadMotion:
    """The motion at the head over a log (module docstring: which rows, and the `notes`).
    ValueError when it has fewer than three such rows or no platform rates (a version-1 log)."""
    rows, notes = _stretch(log)
    notes += _context(log)
    t = log.data["time_s"][rows]
    if len(t) < 3:
        raise ValueError(f"the log has {len(t)} usable rows: at least 3 are needed")
    twist = log.array(TWIST)[rows]
    if not np.all(np.isfinite(twist)):
        raise ValueError("the log has no platform rates (a version-1 log, or empty cells): the motion at the head is unknown")
    head = np.asarray(head_m, dtype=np.float64)
    vel, w = twist[:, 0:3], twist[:, 3:6] * _DEG
    platform = specific_force_at_head(log.array(QUAT)[rows], np.gradient(vel, t, axis=0), w, np.gradient(w, t, axis=0), head)
    ref_rate = log.array(REF_RATE_COLUMNS)[rows]
    w_ref = ref_rate[:, 3:6] * _DEG
    reference = specific_force_at_head(log.array(REF_QUAT)[rows], np.gradient(ref_rate[:, 0:3], t, axis=0), w_ref, np.gradient(w_ref, t, axis=0), head)
    ac_rate = _column(log, CUE_RATE, rows)
    return HeadMotion(t, (float(head[0]), float(head[1]), float(head[2])), None if ac_rate is None else ac_rate * _DEG,
                      _column(log, CUE_FORCE, rows), w, platform, w_ref, reference, tuple(notes))  # fmt: skip
