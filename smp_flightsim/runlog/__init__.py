"""The run log, version 2: a CSV of one row per control step plus a JSON sidecar (same stem).

This is the contract the viewer, replay, regression and outside tools read; `docs/run-log.md`
describes it for people and `columns` lists the columns. Row k holds the state and measurement at
time_s = t_k, the command u_k held over [t_k, t_k+1), and in `limit_flags` the limits that acted
during [t_k-1, t_k). Positions are in the base frame of `model.params`, attitudes are quaternions
(the Euler columns are derived for people). The writer flushes every 50 rows and at the end, so a
killed run leaves complete rows that read back; the sidecar's status says `running`, `complete`
or `aborted` (with a reason). The reader also reads version 1 (ZYX Euler attitude), turning its
columns into version 2's (`rows.upgrade_v1`).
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
from smp_flightsim.files import write_atomic
from smp_flightsim.runlog.columns import (
    COLUMNS,
    ERROR_COLUMNS,
    INDEX,
    MEAS_QUAT,
    OPTIONAL_EMPTY,
    QUAT,
    REF_ACCEL_COLUMNS,
    REF_QUAT,
    REF_RATE_COLUMNS,
    REQUIRED_COLUMNS,
    V1_COLUMNS,
)
from smp_flightsim.runlog.floatfmt import csv_rows
from smp_flightsim.runlog.rows import upgrade_v1

FORMAT = "smp-flightsim-log"
VERSION = 2
READS = (1, 2)
FLUSH_ROWS = 50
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
    write_atomic(path, json.dumps(data, indent=2, allow_nan=False) + "\n")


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
    if meta.get("version") not in READS:
        raise RunLogError(side, f"unsupported log version {meta.get('version')!r} (this reader knows {', '.join(map(str, READS))})")
    if meta.get("status") not in STATUSES:
        raise RunLogError(side, f"unknown status {meta.get('status')!r}")
    return meta


# beyond these the file is not a run of this platform (units: m, deg, N and N m, rad)
PLAUSIBLE = (
    {c: 1e3 for c in ("ref_x_m", "ref_y_m", "ref_z_m", "x_m", "y_m", "z_m", "meas_x_m", "meas_y_m", "meas_z_m", "q1_m", "q2_m", "q3_m")}
    | {c: 1e7 for c in ("ref_roll_deg", "ref_pitch_deg", "ref_yaw_deg", "roll_deg", "pitch_deg", "yaw_deg")}
    | {f"u{i}": 1e9 for i in range(1, 7)}
    | {c: 1.0 + 1e-6 for c in REF_QUAT + QUAT + MEAS_QUAT}
    | {"time_s": 1e8, "limit_flags": 2**31, ERROR_COLUMNS[0]: 180.0 + 1e-6}
)


def read_run_log(path: str | os.PathLike[str]) -> RunLog:
    """Read and validate a run log (sidecar and CSV), version 1 or 2; a version-1 log comes back
    with version 2's columns (`rows.upgrade_v1`). Raises `RunLogError` naming file and line for a
    bad sidecar, and for the CSV: see `aircraft.csvtable.read_table`, plus missing required
    columns, absurd magnitudes and attitude quaternions that are not unit. A truncated last line
    is dropped with a warning."""
    path = Path(path)
    if not path.is_file():
        raise RunLogError(path, "file not found" if not path.exists() else "not a file")
    meta = read_sidecar(path)
    v1 = meta["version"] == 1
    table = read_table(path, time_column="time_s", required=V1_COLUMNS if v1 else REQUIRED_COLUMNS, optional_empty=OPTIONAL_EMPTY, error=RunLogError)
    check_magnitudes(table, PLAUSIBLE, path, error=RunLogError)
    for names in () if v1 else (REF_QUAT, QUAT, MEAS_QUAT):
        norm = np.sqrt(sum(table.column(c) ** 2 for c in names))
        bad = np.nonzero(np.abs(norm - 1.0) > 1e-6)[0]
        if bad.size:
            raise RunLogError(path, f"columns {', '.join(names)}: not a unit quaternion (norm {norm[bad[0]]:.6g})", int(bad[0]) + 2)
    for note in table.notes:
        warnings.warn(note, stacklevel=2)
    data = {h: table.values[:, j] for j, h in enumerate(table.header)}
    return RunLog(path, meta, upgrade_v1(data) if v1 else data, table.notes)


__all__ = [
    "COLUMNS", "ERROR_COLUMNS", "FORMAT", "INDEX", "REF_ACCEL_COLUMNS", "REF_RATE_COLUMNS", "RunLog", "RunLogError", "RunLogWriter",
    "VERSION", "default_log_path", "read_run_log", "read_sidecar", "sidecar_path",
]  # fmt: skip
