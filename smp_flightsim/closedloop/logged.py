"""The logged run, once: a run log opened with the run's metadata, each row written as the run flies
it, the run's summary computed from what was flown, and the log closed with the run's status.

`record` is the mechanism, for any loop (the simulated one here, the rig's in
`hardware.run`); `simulate_logged` is the closed loop on the simulated plant through it, which
`fly`, `simulate`, `replay`, the paper's experiments and the campaign's samples use. An exception
while flying marks the log aborted with it (`runlog.RunLogWriter`) and propagates.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from smp_flightsim.closedloop.loop import SimConfig, run_metadata, simulate
from smp_flightsim.closedloop.reference import ReferenceTrajectory
from smp_flightsim.closedloop.summary import run_summary
from smp_flightsim.control.interface import Controller
from smp_flightsim.model.plant import InitialState, PlantParams
from smp_flightsim.runlog import RunLog, RunLogWriter

Row = Callable[[np.ndarray], None]


@dataclass(frozen=True)
class LoggedRun:
    """A run that was logged: its log (in memory, `path` set) and the summary its sidecar holds."""

    log: RunLog
    summary: dict[str, Any]


def complete(log: RunLog) -> tuple[str, str | None]:
    """Every run that returns is complete (a run that raises is aborted by the writer)."""
    return "complete", None


def record(path: Path, meta: dict[str, Any], fly: Callable[[Row], RunLog], summary: Callable[[RunLog], dict[str, Any]],
           outcome: Callable[[RunLog], tuple[str, str | None]] = complete) -> LoggedRun:  # fmt: skip
    """Open the run log at `path` with `meta`, fly the run (`fly(write)` writes each finished row
    with `write` and returns the run's log), and close the log with `summary(log)` and
    `outcome(log)` = (status, reason). OSError when the log cannot be written (before anything is
    flown when it cannot be opened, or a path that is no run log's)."""
    try:
        writer = RunLogWriter(path, meta)
    except ValueError as exc:  # not a .csv
        raise OSError(str(exc)) from None
    with writer:
        log = replace(fly(writer.write), path=path)
        doc = summary(log)
        status, reason = outcome(log)
        writer.close(status, reason=reason, summary=doc)
    return LoggedRun(log, doc)


def simulate_logged(controller: Controller[Any], reference: ReferenceTrajectory, plant: PlantParams, config: SimConfig, initial: InitialState,
                    path: Path, meta: dict[str, Any], summary: Callable[[RunLog], dict[str, Any]] = run_summary,
                    on_row: Row | None = None) -> LoggedRun:  # fmt: skip
    """The closed loop on the simulated plant (`loop.simulate`) into the run log at `path`: the
    run's metadata (`loop.run_metadata`) then `meta` (what was flown) in the sidecar, and
    `summary(log)` (default: `summary.run_summary` over the whole run) when it is done; each row
    also goes to `on_row` after it is written."""

    def fly(write: Row) -> RunLog:
        return simulate(controller, reference, plant, config, initial, on_row=write if on_row is None else lambda row: (write(row), on_row(row)))

    return record(path, run_metadata(controller, plant, config.control_rate_hz, config.seed, config.duration_s) | meta, fly, summary)
