"""The run log, version 1: a CSV of one row per control step plus a JSON sidecar (same stem).

This is the contract the viewer, replay, regression and outside tools read; `docs/run-log.md`
describes it for people. Columns (exactly these names, in this order; more may follow):

    time_s
    ref_x_m ref_y_m ref_z_m ref_roll_deg ref_pitch_deg ref_yaw_deg      reference x_d
    x_m y_m z_m roll_deg pitch_deg yaw_deg                              true pose (measured on hardware)
    meas_x_m ... meas_yaw_deg                                           what the controller saw
    q1_m q2_m q3_m q4_rad q5_rad q6_rad                                 joints
    q1dot_m_s ... q6dot_rad_s                                           joint rates
    u1 ... u6                                                           N (1-3), generalised N m (4-6)
    dk_hat1 ... dk_hat6                                                 observer estimate, SI; empty when none
    limit_flags                                                         `LimitFlag` bits, see below
    dk1 ... dk6                                                         true Delta_K (simulation), SI; empty on the rig
    qa1_rad_s ... qa6_rad_s                                             motor-side rates, Eq. (13)
    sigma1 ... sigma6                                                   sliding variable; empty when none
    ref_xdot_m_s ... ref_yawdot_deg_s, ref_xddot_m_s2 ... ref_yawddot_deg_s2   x_d_dot, x_d_ddot

Row k holds the state and measurement at time_s = t_k, the command u_k held over [t_k, t_k+1),
and in `limit_flags` the limits that acted during [t_k-1, t_k). Yaw is continuous (unwrapped).
Positions are in the base frame of `model.params`. The writer flushes every 50 rows and at the
end, so a killed run leaves complete rows that read back; the sidecar's status says
`running`, `complete` or `aborted` (with a reason).
"""

from __future__ import annotations

import datetime as dt
import json
import os
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from aircraft.csvtable import TableError, check_magnitudes, read_table
from smp_flightsim.floatfmt import csv_rows

FORMAT = "smp-flightsim-log"
VERSION = 1
FLUSH_ROWS = 50

_AXES_POSE = ("x_m", "y_m", "z_m", "roll_deg", "pitch_deg", "yaw_deg")
REQUIRED_COLUMNS: tuple[str, ...] = (
    ("time_s",)
    + tuple(f"ref_{a}" for a in _AXES_POSE)
    + _AXES_POSE
    + tuple(f"meas_{a}" for a in _AXES_POSE)
    + ("q1_m", "q2_m", "q3_m", "q4_rad", "q5_rad", "q6_rad")
    + ("q1dot_m_s", "q2dot_m_s", "q3dot_m_s", "q4dot_rad_s", "q5dot_rad_s", "q6dot_rad_s")
    + tuple(f"u{i}" for i in range(1, 7))
    + tuple(f"dk_hat{i}" for i in range(1, 7))
    + ("limit_flags",)
)
_RATE_UNITS = ("m_s", "m_s", "m_s", "deg_s", "deg_s", "deg_s")
_ACC_UNITS = ("m_s2", "m_s2", "m_s2", "deg_s2", "deg_s2", "deg_s2")
_NAMES = ("x", "y", "z", "roll", "pitch", "yaw")
REF_RATE_COLUMNS: tuple[str, ...] = tuple(f"ref_{a}dot_{u}" for a, u in zip(_NAMES, _RATE_UNITS))
REF_ACCEL_COLUMNS: tuple[str, ...] = tuple(f"ref_{a}ddot_{u}" for a, u in zip(_NAMES, _ACC_UNITS))
EXTRA_COLUMNS: tuple[str, ...] = (
    tuple(f"dk{i}" for i in range(1, 7))
    + tuple(f"qa{i}_rad_s" for i in range(1, 7))
    + tuple(f"sigma{i}" for i in range(1, 7))
    + REF_RATE_COLUMNS
    + REF_ACCEL_COLUMNS
)
COLUMNS: tuple[str, ...] = REQUIRED_COLUMNS + EXTRA_COLUMNS
INDEX = {name: i for i, name in enumerate(COLUMNS)}
OPTIONAL_EMPTY = frozenset([f"dk_hat{i}" for i in range(1, 7)] + [f"sigma{i}" for i in range(1, 7)] + [f"dk{i}" for i in range(1, 7)])
STATUSES = ("running", "complete", "aborted")


class RunLogError(TableError):
    """A run log that cannot be read: names the file and, where it applies, the line."""


def sidecar_path(csv_path: str | os.PathLike[str]) -> Path:
    """The JSON sidecar beside a log CSV (same stem)."""
    return Path(csv_path).with_suffix(".json")


def default_log_path(runs_dir: Path, name: str) -> Path:
    """runs_dir/NAME-<UTC time>.csv, for runs the user did not name."""
    stamp = dt.datetime.now(dt.timezone.utc).strftime("%Y%m%dT%H%M%S%fZ")
    return runs_dir / f"{name}-{stamp}.csv"


def _utc_now() -> str:
    return dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds")


def _write_json_atomic(path: Path, data: dict[str, Any]) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=2, allow_nan=False) + "\n")
    os.replace(tmp, path)


_FLAGS_INDEX = INDEX["limit_flags"]
_BLANK_NAN = np.array([c in OPTIONAL_EMPTY for c in COLUMNS])


def _format_rows(rows: np.ndarray) -> str:
    """CSV lines of rows (n, len(COLUMNS)): every cell as repr (its shortest round-trip form, so
    the reader gets the same double), limit_flags as an integer, NaN in the optional columns empty."""
    return csv_rows(rows, _FLAGS_INDEX, _BLANK_NAN).tobytes().decode("ascii")


class RunLogWriter:
    """Writes a run log incrementally. Use as a context manager; an exception inside marks the
    run aborted with the exception as reason."""

    def __init__(self, path: str | os.PathLike[str], meta: dict[str, Any]) -> None:
        self.path = Path(path)
        if self.path.suffix != ".csv":
            raise ValueError(f"{self.path}: a run log must end in .csv")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.meta = {
            "format": FORMAT,
            "version": VERSION,
            "created": _utc_now(),
            **meta,
            "columns": list(COLUMNS),
            "status": "running",
            "rows": 0,
        }
        self._file = open(self.path, "w", newline="")
        self._file.write(",".join(COLUMNS) + "\n")
        self._file.flush()
        self._pending = np.empty((FLUSH_ROWS, len(COLUMNS)))
        self._n_pending = 0
        _format_rows(self._pending[:0])  # load the compiled formatter now, not at the first flush inside a real-time loop
        self.rows = 0
        _write_json_atomic(sidecar_path(self.path), self.meta)

    def write(self, row: np.ndarray) -> None:
        """Append one row (log units, in `COLUMNS` order)."""
        self._pending[self._n_pending] = row
        self._n_pending += 1
        self.rows += 1
        if self._n_pending == FLUSH_ROWS:
            self.flush()

    def flush(self) -> None:
        if self._n_pending:
            self._file.write(_format_rows(self._pending[: self._n_pending]))
            self._n_pending = 0
        self._file.flush()

    def close(self, status: str = "complete", reason: str | None = None, summary: dict[str, Any] | None = None) -> None:
        """Flush, close, and record the final status in the sidecar."""
        if status not in STATUSES[1:]:
            raise ValueError(f"status must be complete or aborted, got {status!r}")
        if self._file.closed:
            return
        self.flush()
        self._file.close()
        self.meta.update(status=status, rows=self.rows, finished=_utc_now())
        if reason is not None:
            self.meta["reason"] = reason
        if summary is not None:
            self.meta["summary"] = summary
        _write_json_atomic(sidecar_path(self.path), self.meta)

    def __enter__(self) -> RunLogWriter:
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        if exc is None:
            self.close("complete")
        else:
            self.close("aborted", reason=f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__)


@dataclass(frozen=True)
class RunLog:
    """A log read back: the sidecar, the columns (float arrays, NaN for empty dk_hat cells) and
    warnings (e.g. a truncated last line that was dropped)."""

    path: Path
    meta: dict[str, Any]
    data: dict[str, np.ndarray]
    warnings: tuple[str, ...] = ()

    @property
    def rows(self) -> int:
        return len(self.data["time_s"])

    def array(self, names: tuple[str, ...] | list[str]) -> np.ndarray:
        """Columns stacked as (rows, len(names))."""
        return np.column_stack([self.data[n] for n in names])


def read_sidecar(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The sidecar of a log CSV, validated (format, version, status)."""
    side = sidecar_path(path)
    try:
        meta = json.loads(side.read_text())
    except FileNotFoundError:
        raise RunLogError(side, "sidecar missing") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise RunLogError(side, f"sidecar is not valid JSON ({exc})") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise RunLogError(side, f"not an {FORMAT} sidecar")
    if meta.get("version") != VERSION:
        raise RunLogError(side, f"unsupported log version {meta.get('version')!r} (this reader knows {VERSION})")
    if meta.get("status") not in STATUSES:
        raise RunLogError(side, f"unknown status {meta.get('status')!r}")
    return meta


# beyond these the file is not a run of this platform (units: m, deg, N and N m, rad)
PLAUSIBLE = (
    {c: 1e3 for c in ("ref_x_m", "ref_y_m", "ref_z_m", "x_m", "y_m", "z_m", "meas_x_m", "meas_y_m", "meas_z_m", "q1_m", "q2_m", "q3_m")}
    | {c: 1e7 for c in ("ref_roll_deg", "ref_pitch_deg", "ref_yaw_deg", "roll_deg", "pitch_deg", "yaw_deg")}
    | {f"u{i}": 1e9 for i in range(1, 7)}
    | {"time_s": 1e8, "limit_flags": 2**31}
)


def read_run_log(path: str | os.PathLike[str]) -> RunLog:
    """Read and validate a run log (sidecar and CSV). Raises `RunLogError` naming file and line
    for a bad sidecar, and for the CSV: see `aircraft.csvtable.read_table`, plus missing required
    columns and absurd magnitudes. A truncated last line is dropped with a warning."""
    path = Path(path)
    if not path.is_file():
        raise RunLogError(path, "file not found" if not path.exists() else "not a file")
    meta = read_sidecar(path)
    table = read_table(path, time_column="time_s", required=REQUIRED_COLUMNS, optional_empty=OPTIONAL_EMPTY, error=RunLogError)
    check_magnitudes(table, PLAUSIBLE, path, error=RunLogError)
    for note in table.notes:
        warnings.warn(note, stacklevel=2)
    data = {h: table.values[:, j] for j, h in enumerate(table.header)}
    return RunLog(path, meta, data, table.notes)
