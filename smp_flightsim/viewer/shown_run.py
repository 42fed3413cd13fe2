"""The run the viewer shows, shared by its parts: rows, running largest errors, the frame; no viser.

Rows are in COLUMNS order (a log, or a live run growing) with, per row, the largest |error| so far
per `ERROR_ROWS` entry, so a frame costs the same at any length. Callers hold `lock` while they
read or change it.
"""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np

from smp_flightsim.model.params import MechanicalParams
from smp_flightsim.model.plant import neutral_pose
from smp_flightsim.runlog import COLUMNS, ERROR_COLUMNS, INDEX, RunLog
from smp_flightsim.viewer.scene import POSITION, REF_POSITION

# the error readout's rows: the attitude error's angle and its rotation vector in the platform's
# body axes (deg, from the log's error columns), then ref - pose per position axis (m)
ERROR_ROWS = ("attitude", "roll (body x)", "pitch (body y)", "yaw (body z)", "x", "y", "z")
_ERR_AT = [INDEX[c] for c in ERROR_COLUMNS]
_POS_AT, _REF_POS_AT = [INDEX[c] for c in POSITION], [INDEX[c] for c in REF_POSITION]


def errors(rows: np.ndarray) -> np.ndarray:
    """(n, 7) errors of rows (n, len(COLUMNS)) in `ERROR_ROWS` order (deg, then m)."""
    return np.hstack([rows[:, _ERR_AT], rows[:, _REF_POS_AT] - rows[:, _POS_AT]])


class ShownRun:
    """The shown run's rows, their running largest errors, and the row drawn (`frame`)."""

    def __init__(self, mech: MechanicalParams) -> None:
        self._mech = mech
        self.lock = threading.RLock()
        self.table = np.zeros((0, len(COLUMNS)))
        self.emax = np.zeros((0, len(ERROR_ROWS)))
        self.rows = 0
        self.live = False
        self.rate_hz = 50.0  # rows per second of the shown run (for the trail length)
        self.frame = 0
        self.log_path: Path | None = None

    def show(self, log: RunLog) -> None:
        """Replace the rows with `log`'s, at its first row."""
        nan = np.full(log.rows, np.nan)
        self.table = np.column_stack([np.asarray(log.data.get(c, nan), dtype=float) for c in COLUMNS])
        self.rows = log.rows
        self.emax = np.maximum.accumulate(np.abs(errors(self.table)), axis=0)
        t = self.col("time_s")
        self.rate_hz = 1.0 / float(np.median(np.diff(t))) if log.rows > 1 else 50.0
        self.live = False
        self.log_path = log.path
        self.frame = 0

    def begin_live(self) -> None:
        """No rows yet: a run being computed, its rows to come through `append`."""
        self.table = np.zeros((1024, len(COLUMNS)))
        self.emax = np.zeros((1024, len(ERROR_ROWS)))
        self.live = True
        self.rows = 0
        self.frame = 0

    def append(self, row: np.ndarray) -> None:
        """One more row (COLUMNS order) of a live run; `frame` moves to it."""
        n = self.rows
        if n == len(self.table):
            self.table = np.vstack([self.table, np.zeros_like(self.table)])
            self.emax = np.vstack([self.emax, np.zeros_like(self.emax)])
        self.table[n] = row
        err = np.abs(errors(self.table[n : n + 1])[0])
        self.emax[n] = np.maximum(self.emax[n - 1], err) if n else err
        self.rows = n + 1
        self.frame = n

    def neutral_row(self) -> dict[str, float]:
        """A row with the cockpit at rest at the neutral point (shown before any run is open)."""
        qm = 0.5 * (self._mech.stage_min_m + self._mech.stage_max_m)
        z = float(neutral_pose(self._mech)[2])
        row = {c: 0.0 for c in COLUMNS}
        row.update(z_m=z, ref_z_m=z, q1_m=qm, q2_m=qm, q3_m=qm, qw=1.0, ref_qw=1.0)
        return row

    def row_dict(self, k: int) -> dict[str, float]:
        """Row k by column name (the neutral row while there are none)."""
        if self.rows == 0:
            return self.neutral_row()
        return dict(zip(COLUMNS, self.table[k].tolist()))

    def col(self, name: str) -> np.ndarray:
        """One column of the shown run's rows."""
        return self.table[: self.rows, COLUMNS.index(name)]
