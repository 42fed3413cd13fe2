"""Flight logs from outside: JSBSim's own CSV output and a simple flight CSV, as `FlightTrajectory`.

**JSBSim CSV** (`<output type="CSV">`): a header such as `Time,P (deg/s),...,Phi (deg),Theta (deg),
Psi (deg),Q(1)_{LOCAL},...`, units read from the parentheses (deg, rad, deg/s, rad/s, deg/s^2,
rad/s^2, ft, ft/s, ft/s^2, m, m/s, m/s^2). Used: `Time`; the attitude from JSBSim's quaternion
`Q(1)_{LOCAL}` .. `Q(4)_{LOCAL}` (w, x, y, z, body -> local NED; `<position> ON` writes it) when
present, else from `Phi`, `Theta`, `Psi`; `P`, `Q`, `R` and `P dot`, `Q dot`, `R dot` (else from
the attitude); the specific force at the pilot from properties ending in
`accelerations/a-pilot-{x,y,z}-ft_sec2` (or captioned `a-pilot-x (ft/s^2)`...), else
`accelerations/n-pilot-{x,y,z}-norm` (in g); without either, the log drives rotation only.
`accelerations/gravity-ft_sec2` is used when present, else 9.80665 m/s^2. Any rate. With its
ground reactions and altitude (`<ground_reactions>`, `<position>`) a log that ends in the ground is
replayed up to the impact (`aircraft.ground`; meta["impact"]).

**Simple flight CSV**: `time_s` and the aircraft's attitude (NED / forward-right-down): the unit
quaternion `qw, qx, qy, qz` (body -> NED), or the ZYX Euler angles `roll_deg, pitch_deg, yaw_deg`
(wrapped or not); optional `p_deg_s, q_deg_s, r_deg_s` (body rates), `fx_m_s2, fy_m_s2, fz_m_s2`
(specific force at the pilot, body axes, gravity included: level flight reads (0, 0, -9.81)), or
instead `north_m, east_m, down_m` (position, differentiated twice into the inertial
acceleration). Other columns are ignored.

Either way the attitude becomes sign-continuous quaternions: Euler angles are turned into
rotations sample by sample (JSBSim's yaw forced to 0 at +/-90 deg pitch still gives the right
rotation there), never interpolated or differentiated. Missing body rates come from the rotation
itself (scipy's `RotationSpline`, whose rates are body rates), missing rate derivatives from the
body rates. Flights through the vertical and through inverted replay.
"""

from __future__ import annotations

import re
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation, RotationSpline

from aircraft.csvtable import Table, TableError, check_magnitudes, read_table
from aircraft.ground import Impact, find_impact
from aircraft.properties import DEG, FT
from aircraft.trajectory import FlightTrajectory, continuous

STANDARD_GRAVITY = 9.80665
FORMATS = ("jsbsim-csv", "flight-csv")
_UNIT = {
    "deg": DEG, "rad": 1.0, "deg/s": DEG, "rad/s": 1.0, "deg/s^2": DEG, "rad/s^2": 1.0,
    "ft": FT, "ft/s": FT, "ft/s^2": FT, "m": 1.0, "m/s": 1.0, "m/s^2": 1.0, "s": 1.0, "sec": 1.0,
}  # fmt: skip
_SIMPLE_EULER = ("roll_deg", "pitch_deg", "yaw_deg")
_SIMPLE_QUAT = ("qw", "qx", "qy", "qz")
_JSBSIM_QUAT = tuple(f"Q({i})_{{LOCAL}}" for i in range(1, 5))
_SIMPLE_LIMITS = {"time_s": 1e7, "roll_deg": 1e5, "pitch_deg": 1e5, "yaw_deg": 1e5, "p_deg_s": 1e4, "q_deg_s": 1e4, "r_deg_s": 1e4,
                  "fx_m_s2": 1e3, "fy_m_s2": 1e3, "fz_m_s2": 1e3, "north_m": 1e8, "east_m": 1e8, "down_m": 1e8,
                  "qw": 1.001, "qx": 1.001, "qy": 1.001, "qz": 1.001}  # fmt: skip


def detect(path: str | Path) -> str | None:
    """"jsbsim-csv", "flight-csv" or None, from the first line of the file."""
    try:
        with open(path, "rb") as f:
            first = f.readline(65536).decode("utf-8", "replace")
    except OSError:
        return None
    names = [h.strip() for h in first.strip().split(",")]
    if names and names[0] == "Time" and (any(re.match(r"Phi \(", n) for n in names) or _JSBSIM_QUAT[0] in names):
        return "jsbsim-csv"
    if "time_s" in names and (all(c in names for c in _SIMPLE_EULER) or all(c in names for c in _SIMPLE_QUAT)):
        return "flight-csv"
    return None


def _split_unit(name: str) -> tuple[str, str | None]:
    m = re.match(r"^(.*?)\s*\(([^)]*)\)\s*$", name)
    return (m.group(1).strip(), m.group(2).strip()) if m else (name.strip(), None)


def _jsbsim_column(table: Table, path: Path, label: str) -> np.ndarray | None:
    """The SI values of the column called `label (unit)`; None when absent."""
    for j, name in enumerate(table.header):
        base, unit = _split_unit(name)
        if base == label:
            if unit is None or unit not in _UNIT:
                raise TableError(path, f"column {name!r}: unknown unit {unit!r}", 1)
            return table.values[:, j] * _UNIT[unit]
    return None


def _property_column(table: Table, suffix: str) -> np.ndarray | None:
    for j, name in enumerate(table.header):
        if name.endswith(suffix):
            return table.values[:, j]
    return None


def _attitude(path: Path, quat: np.ndarray | None, euler: np.ndarray | None, notes: list[str]) -> np.ndarray:
    """Sign-continuous unit quaternions (n, 4) from the log's quaternion columns (checked for unit
    norm) or else its ZYX Euler angles (n, 3, rad)."""
    if quat is not None:
        norm = np.linalg.norm(quat, axis=1)
        bad = np.nonzero(np.abs(norm - 1.0) > 1e-3)[0]
        if bad.size:
            raise TableError(path, f"the attitude quaternion has norm {norm[bad[0]]:.4g}, not 1", int(bad[0]) + 2)
        return continuous(quat / norm[:, None])
    assert euler is not None
    notes.append("attitude from the Euler angles (turned into rotations, made continuous)")
    return continuous(Rotation.from_euler("ZYX", euler[:, ::-1]).as_quat(scalar_first=True))


def _finish(path: Path, t: np.ndarray, quat: np.ndarray, pqr: np.ndarray | None, pqr_dot: np.ndarray | None,
            f_body: np.ndarray | None, pos_ned: np.ndarray | None, gravity: np.ndarray, fmt: str, notes: list[str]) -> FlightTrajectory:  # fmt: skip
    if len(t) < 3:
        raise TableError(path, f"only {len(t)} rows: at least 3 are needed to replay", len(t) + 1)
    dt = np.diff(t)
    if np.median(dt) > 1.0:
        raise TableError(path, f"sample interval {np.median(dt):.3g} s is too coarse to replay (at most 1 s)", 3)
    rot = Rotation.from_quat(quat, scalar_first=True)
    if pqr is None:
        pqr = RotationSpline(t, rot)(t, 1)
        notes.append("no body rates in the log: from the attitude (rotation spline)")
    if pqr_dot is None:
        pqr_dot = np.gradient(pqr, t, axis=0)
    r = rot.as_matrix()
    g_ned = np.column_stack([np.zeros_like(t), np.zeros_like(t), gravity])
    if f_body is None and pos_ned is not None:
        a_ned = np.gradient(np.gradient(pos_ned, t, axis=0), t, axis=0)
        f_body = np.einsum("nji,nj->ni", r, a_ned - g_ned)
        notes.append("no specific force in the log: differentiated the position twice")
    elif f_body is None:
        f_body = np.einsum("nji,nj->ni", r, -g_ned)  # no translation cue: inertial acceleration zero
        notes.append("no accelerations in the log: rotation only")
        assumed = True
    else:
        assumed = False
    nan = np.full(len(t), np.nan)
    return FlightTrajectory(
        time_s=t - t[0],
        position_ned_m=pos_ned - pos_ned[0] if pos_ned is not None else np.zeros((len(t), 3)),
        velocity_ned_m_s=np.gradient(pos_ned, t, axis=0) if pos_ned is not None else np.zeros((len(t), 3)),
        quaternion_wxyz=quat,
        body_rates_rad_s=pqr,
        body_accel_rad_s2=pqr_dot,
        specific_force_body_m_s2=f_body,
        gravity_m_s2=gravity,
        airspeed_m_s=nan,
        alpha_rad=nan,
        beta_rad=nan.copy(),
        meta={"source": str(path), "format": fmt, "notes": notes, "rate_hz": float(1.0 / np.median(dt)), "specific_force_assumed": assumed},
    )


def read_jsbsim_csv(path: str | Path) -> FlightTrajectory:
    """A JSBSim CSV output file; `TableError` naming file and line on any problem."""
    path = Path(path)
    table = read_table(path, time_column="Time")
    notes = list(table.notes)
    t = table.column("Time")
    impact = _jsbsim_impact(table, path, t - t[0])
    if impact is not None:  # what the log holds after the impact (the crash's forces, the bounces) is not read
        notes.append(f"the aircraft hit the ground at t = {impact.at_s:.2f} s, {impact.reason}: the rows after it are not replayed")
        table = replace(table, values=table.values[: int(np.searchsorted(t - t[0], impact.at_s, side="right"))])
    quat = np.column_stack([table.column(c) for c in _JSBSIM_QUAT]) if all(c in table.header for c in _JSBSIM_QUAT) else None
    euler = None
    if quat is None:
        euler_cols = [_jsbsim_column(table, path, n) for n in ("Phi", "Theta", "Psi")]
        if any(c is None for c in euler_cols):
            raise TableError(path, "a JSBSim CSV needs the attitude: Q(1..4)_{LOCAL} or Phi, Theta, Psi (enable <position> in the output)", 1)
        euler = np.column_stack(euler_cols)  # type: ignore[arg-type]
        if np.max(np.abs(euler)) > 1e5 * DEG:
            k = int(np.argmax(np.max(np.abs(euler), axis=1) > 1e5 * DEG))
            raise TableError(path, "attitude beyond any plausible value", k + 2)
    rate_cols = [_jsbsim_column(table, path, n) for n in ("P", "Q", "R")]
    pqr = np.column_stack(rate_cols) if all(c is not None for c in rate_cols) else None  # type: ignore[arg-type]
    dot_cols = [_jsbsim_column(table, path, n) for n in ("P dot", "Q dot", "R dot")]
    pqr_dot = np.column_stack(dot_cols) if all(c is not None for c in dot_cols) else None  # type: ignore[arg-type]
    f_cols = [_property_column(table, f"accelerations/a-pilot-{a}-ft_sec2") for a in "xyz"]
    if all(c is None for c in f_cols):
        f_cols = [_jsbsim_column(table, path, f"a-pilot-{a}") for a in "xyz"]
    if all(c is not None for c in f_cols):
        f_body = np.column_stack(f_cols) * (FT if _property_column(table, "a-pilot-x-ft_sec2") is not None else 1.0)  # type: ignore[arg-type]
    else:
        n_cols = [_property_column(table, f"accelerations/n-pilot-{a}-norm") for a in "xyz"]
        f_body = np.column_stack(n_cols) * STANDARD_GRAVITY if all(c is not None for c in n_cols) else None  # type: ignore[arg-type]
    if f_body is not None and np.max(np.abs(f_body)) > 1e3:
        k = int(np.argmax(np.max(np.abs(f_body), axis=1) > 1e3))
        raise TableError(path, "specific force beyond any plausible value (1000 m/s^2)", k + 2)
    g_col = _property_column(table, "accelerations/gravity-ft_sec2")
    gravity = g_col * FT if g_col is not None else np.full(len(table.values), STANDARD_GRAVITY)
    tr = _finish(path, table.column("Time"), _attitude(path, quat, euler, notes), pqr, pqr_dot, f_body, None, gravity, "jsbsim-csv", notes)
    return tr if impact is None else replace(tr, meta=tr.meta | {"impact": impact.as_dict()})


def _jsbsim_impact(table: Table, path: Path, t: np.ndarray) -> Impact | None:
    """The impact with the ground in a JSBSim CSV with its ground reactions (`<ground_reactions>`:
    a `<unit> WOW` column per contact unit, gear and structure alike, so any of them with weight on
    it counts as the gear) and its altitude (`Altitude AGL`; the rate of descent from `V_{Down}`, or
    else the altitude differentiated); None without those columns or without an impact."""
    wow = [j for j, name in enumerate(table.header) if name.strip().endswith(" WOW")]
    agl = _jsbsim_column(table, path, "Altitude AGL")
    if not wow and agl is None:
        return None
    down = _jsbsim_column(table, path, "V_{Down}")
    if down is None:
        height = agl if agl is not None else _jsbsim_column(table, path, "Altitude ASL")
        if height is None:
            return None
        down = -np.gradient(height, t)
    on_ground = np.any(table.values[:, wow] > 0.5, axis=1) if wow else None
    return find_impact(t, down, on_ground, None, agl)


def read_flight_csv(path: str | Path) -> FlightTrajectory:
    """A simple flight CSV (columns in the module docstring); `TableError` naming file and line."""
    path = Path(path)
    table = read_table(path, time_column="time_s")
    has = lambda *names: all(n in table.header for n in names)  # noqa: E731
    if not (has(*_SIMPLE_QUAT) or has(*_SIMPLE_EULER)):
        raise TableError(path, "missing the attitude: columns qw, qx, qy, qz or roll_deg, pitch_deg, yaw_deg", 1)
    check_magnitudes(table, _SIMPLE_LIMITS, path)
    notes = list(table.notes)
    col = table.column
    quat = np.column_stack([col(c) for c in _SIMPLE_QUAT]) if has(*_SIMPLE_QUAT) else None
    euler = None if quat is not None else np.column_stack([col("roll_deg"), col("pitch_deg"), col("yaw_deg")]) * DEG
    pqr = np.column_stack([col("p_deg_s"), col("q_deg_s"), col("r_deg_s")]) * DEG if has("p_deg_s", "q_deg_s", "r_deg_s") else None
    f_body = np.column_stack([col("fx_m_s2"), col("fy_m_s2"), col("fz_m_s2")]) if has("fx_m_s2", "fy_m_s2", "fz_m_s2") else None
    pos = np.column_stack([col("north_m"), col("east_m"), col("down_m")]) if has("north_m", "east_m", "down_m") else None
    gravity = np.full(len(table.values), STANDARD_GRAVITY)
    return _finish(path, col("time_s"), _attitude(path, quat, euler, notes), pqr, None, f_body, pos, gravity, "flight-csv", notes)


def read_flight_log(path: str | Path, fmt: str) -> FlightTrajectory:
    if fmt == "jsbsim-csv":
        return read_jsbsim_csv(path)
    if fmt == "flight-csv":
        return read_flight_csv(path)
    raise ValueError(f"unknown flight-log format {fmt!r}; choose from {', '.join(FORMATS)}")
