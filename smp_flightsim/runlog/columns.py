"""The run log's columns, version 2 (the contract; `docs/run-log.md` describes it for people).

Exactly these names, in this order (more may follow):

    time_s
    ref_x_m ref_y_m ref_z_m ref_roll_deg ref_pitch_deg ref_yaw_deg      reference (Euler derived)
    x_m y_m z_m roll_deg pitch_deg yaw_deg                              true pose (measured on hardware)
    meas_x_m ... meas_yaw_deg                                           what the controller saw
    q1_m q2_m q3_m q4_rad q5_rad q6_rad                                 joints
    q1dot_m_s ... q6dot_rad_s                                           joint rates
    u1 ... u6                                                           N (base frame), N m (body axes)
    dk_hat1 ... dk_hat6                                                 observer estimate, SI; empty when none
    limit_flags                                                         `LimitFlag` bits
    ref_qw ref_qx ref_qy ref_qz, qw qx qy qz, meas_qw ... meas_qz       attitudes (body -> base)
    ref_xdot_m_s ref_ydot_m_s ref_zdot_m_s ref_p_deg_s ref_q_deg_s ref_r_deg_s         reference twist
    ref_xddot_m_s2 ... ref_pdot_deg_s2 ref_qdot_deg_s2 ref_rdot_deg_s2                 its derivative
    xdot_m_s ydot_m_s zdot_m_s p_deg_s q_deg_s r_deg_s                  true twist (measured on hardware)
    meas_xdot_m_s ... meas_r_deg_s                                      the twist the controller saw
    att_err_deg err_roll_deg err_pitch_deg err_yaw_deg                  attitude error: geodesic angle, body-frame rotation vector
    dk1 ... dk6                                                         true Delta_K (simulation); empty on the rig
    qa1_rad_s ... qa6_rad_s                                             motor-side rates, Eq. (13)
    sigma1 ... sigma6                                                   sliding variable; empty when none
    aircraft_qw ... aircraft_qz, aircraft_p_deg_s ... aircraft_r_deg_s  the aircraft (after the frame change); empty when none
    cue_gap_deg                                                         geodesic angle aircraft -> reference; empty when none
    aircraft_fx_m_s2 aircraft_fy_m_s2 aircraft_fz_m_s2                  the aircraft's specific force at the pilot, platform body axes; empty when none or unknown
    cue_tilt_deg                                                        the cueing mode's tilt off the aircraft's attitude (0 one to one); empty when none

The quaternions are the attitude; the Euler columns (ZYX, deg) are derived from them for people:
pitch in [-90, 90], roll and yaw continuous from row to row except where pitch passes +/-90 deg
(where ZYX angles are singular and jump). Angular rates are body rates about the body's own
axes (the reference's about the reference's). The attitude error is log(R^T R_ref): the rotation
from the platform to the reference, the short way round, in the platform's body axes.
"""

from __future__ import annotations

_POSE = ("x_m", "y_m", "z_m", "roll_deg", "pitch_deg", "yaw_deg")
_QUAT = ("qw", "qx", "qy", "qz")
_TWIST = ("xdot_m_s", "ydot_m_s", "zdot_m_s", "p_deg_s", "q_deg_s", "r_deg_s")
_ACCEL = ("xddot_m_s2", "yddot_m_s2", "zddot_m_s2", "pdot_deg_s2", "qdot_deg_s2", "rdot_deg_s2")

V1_COLUMNS: tuple[str, ...] = (
    ("time_s",)
    + tuple(f"ref_{a}" for a in _POSE)
    + _POSE
    + tuple(f"meas_{a}" for a in _POSE)
    + ("q1_m", "q2_m", "q3_m", "q4_rad", "q5_rad", "q6_rad")
    + ("q1dot_m_s", "q2dot_m_s", "q3dot_m_s", "q4dot_rad_s", "q5dot_rad_s", "q6dot_rad_s")
    + tuple(f"u{i}" for i in range(1, 7))
    + tuple(f"dk_hat{i}" for i in range(1, 7))
    + ("limit_flags",)
)
REF_QUAT = tuple(f"ref_{a}" for a in _QUAT)
QUAT = _QUAT
MEAS_QUAT = tuple(f"meas_{a}" for a in _QUAT)
REF_RATE_COLUMNS = tuple(f"ref_{a}" for a in _TWIST)
REF_ACCEL_COLUMNS = tuple(f"ref_{a}" for a in _ACCEL)
TWIST = _TWIST
MEAS_TWIST = tuple(f"meas_{a}" for a in _TWIST)
ERROR_COLUMNS = ("att_err_deg", "err_roll_deg", "err_pitch_deg", "err_yaw_deg")
REQUIRED_COLUMNS: tuple[str, ...] = V1_COLUMNS + REF_QUAT + QUAT + MEAS_QUAT + REF_RATE_COLUMNS + REF_ACCEL_COLUMNS + TWIST + MEAS_TWIST + ERROR_COLUMNS
CUE_QUAT = tuple(f"aircraft_{a}" for a in _QUAT)
CUE_RATE = ("aircraft_p_deg_s", "aircraft_q_deg_s", "aircraft_r_deg_s")
CUE_GAP = "cue_gap_deg"
CUE_FORCE = ("aircraft_fx_m_s2", "aircraft_fy_m_s2", "aircraft_fz_m_s2")
CUE_TILT = "cue_tilt_deg"
CUE_COLUMNS = CUE_QUAT + CUE_RATE + (CUE_GAP,) + CUE_FORCE + (CUE_TILT,)
EXTRA_COLUMNS: tuple[str, ...] = (
    tuple(f"dk{i}" for i in range(1, 7)) + tuple(f"qa{i}_rad_s" for i in range(1, 7)) + tuple(f"sigma{i}" for i in range(1, 7))
    + CUE_COLUMNS
)
COLUMNS: tuple[str, ...] = REQUIRED_COLUMNS + EXTRA_COLUMNS
INDEX = {name: i for i, name in enumerate(COLUMNS)}
OPTIONAL_EMPTY = frozenset([f"dk_hat{i}" for i in range(1, 7)] + [f"sigma{i}" for i in range(1, 7)] + [f"dk{i}" for i in range(1, 7)] + list(CUE_COLUMNS))
POSE_COLUMNS = _POSE
REF_POSE_COLUMNS = tuple(f"ref_{a}" for a in _POSE)
MEAS_POSE_COLUMNS = tuple(f"meas_{a}" for a in _POSE)

# Version 1's reference derivatives were Euler rates (read and turned into body rates).
V1_REF_RATE_COLUMNS = ("ref_xdot_m_s", "ref_ydot_m_s", "ref_zdot_m_s", "ref_rolldot_deg_s", "ref_pitchdot_deg_s", "ref_yawdot_deg_s")
V1_REF_ACCEL_COLUMNS = ("ref_xddot_m_s2", "ref_yddot_m_s2", "ref_zddot_m_s2", "ref_rollddot_deg_s2", "ref_pitchddot_deg_s2", "ref_yawddot_deg_s2")
V1_EXTRA = tuple(f"dk{i}" for i in range(1, 7)) + tuple(f"qa{i}_rad_s" for i in range(1, 7)) + tuple(f"sigma{i}" for i in range(1, 7)) + V1_REF_RATE_COLUMNS + V1_REF_ACCEL_COLUMNS
