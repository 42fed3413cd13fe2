"""Flying a prepared flight (or any sampled reference) on the rig and logging it (what `launch.py
fly --plant hardware` does)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from smp_flightsim import __version__
from smp_flightsim.closedloop.flight import FlightSpec, PreparedFlight, cue_report, flight_metadata, prepare
from smp_flightsim.closedloop.logged import record
from smp_flightsim.closedloop.reference import SampledReference, sample
from smp_flightsim.closedloop.summary import summarise
from smp_flightsim.control.interface import Controller
from smp_flightsim.hardware.auth import key_id
from smp_flightsim.hardware.config import HardwareConfig
from smp_flightsim.hardware.endpoint import Transport
from smp_flightsim.hardware.link import HardwareRun, ReferenceFeed, run_on_rig
from smp_flightsim.model.plant import neutral_pose
from smp_flightsim.realtime.clock import Clock, RealtimeClock
from smp_flightsim.realtime.log_thread import LogThread
from smp_flightsim.runlog import COLUMNS, RunLog


def flight_on_rig_logged(
    spec: FlightSpec,
    controller: Controller[Any],
    config: HardwareConfig,
    path: Path,
    on_row: Any = None,
    prepared: PreparedFlight | None = None,
    clock: Callable[[int], Clock] = RealtimeClock,
    transport: Transport | None = None,
) -> tuple[HardwareRun, RunLog, dict[str, Any]]:
    """Fly `spec` on the rig over the link and write the run log at `path` (`run_on_rig_logged`)."""
    tr, mode, _, _, ref, _ = prepared or prepare(spec)
    if abs(config.control_rate_hz - spec.control_rate_hz) > 1e-9:
        raise ValueError("the hardware loop's control rate must be the flight's")
    reference = sample(ref, ref.time_s, neutral_pose(config.safety.mechanical))
    return run_on_rig_logged(controller, reference, config, path, flight_metadata(spec, tr, mode), on_row, clock, transport, cue_report(ref))


def run_on_rig_logged(
    controller: Controller[Any],
    reference: SampledReference | ReferenceFeed,
    config: HardwareConfig,
    path: Path,
    meta: dict[str, Any] | None = None,
    on_row: Any = None,
    clock: Callable[[int], Clock] = RealtimeClock,
    transport: Transport | None = None,
    cue: dict[str, Any] | None = None,
    stop_requests: Callable[[], str | None] | None = None,
    more_summary: Callable[[], dict[str, Any]] = dict,
) -> tuple[HardwareRun, RunLog, dict[str, Any]]:
    """Fly `reference` (absolute, one sample per control period, or a feed that makes them as it
    goes) on the rig and write the run log at `path`, with `meta` in the sidecar and the rotation
    stage's figures `cue` and what `more_summary()` gives after the run in its summary
    (`flight.cue_report`); marked aborted, with the reason, when the run stopped early. `clock`,
    `transport` and `stop_requests` as for `run_on_rig`. OSError when the log cannot be written."""
    meta = {
        "software_version": __version__,
        "controller": controller.describe(),
        "plant": "hardware",
        "hardware": {"rig": config.rig_text, "soft_stage_limits_m": [config.safety.soft_min_m, config.safety.soft_max_m],
                     "watchdog_cycles": config.safety.watchdog_cycles, "authenticated": config.key is not None,
                     "key_id": key_id(config.key) if config.key is not None else None},
        "control_rate_hz": config.control_rate_hz,
        "duration_s": reference.pose.shape[0] / config.control_rate_hz if isinstance(reference, SampledReference) else None,
    } | (meta or {})  # fmt: skip
    runs: list[HardwareRun] = []

    def fly(write: Callable[[np.ndarray], None]) -> RunLog:
        rows = LogThread(write)  # disk writes off the real-time thread

        def row(r: np.ndarray) -> None:
            rows.put(r)
            if on_row is not None:
                on_row(r)

        try:
            runs.append(run_on_rig(controller, reference, config, on_row=row, clock=clock, transport=transport, stop_requests=stop_requests))
        finally:
            rows.close()
        return RunLog(path, meta, {c: runs[0].table[:, j] for j, c in enumerate(COLUMNS)})

    def summary(log: RunLog) -> dict[str, Any]:
        run = runs[0]
        return (summarise(log) if log.rows else {}) | (cue or {}) | {"loop": run.loop, "link": run.link, "protocol_version": run.protocol,
                                                                     "stop": run.stop.as_dict(), "approach_s": run.approach_s} | more_summary()  # fmt: skip

    done = record(path, meta, fly, summary, lambda log: ("aborted" if runs[0].stop.reason else "complete", runs[0].stop.reason))
    return runs[0], done.log, done.summary
