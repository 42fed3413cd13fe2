"""Flying a maneuver end to end: JSBSim -> washout -> controller -> plant -> run log.

JSBSim flies the maneuver in pieces of a second; each piece is washed out onto the control grid
(`flight_reference`) and flown as soon as it is there. On a machine with two cores JSBSim and the
washout run ahead in a forked process (`background.ahead`) while this one flies; the numbers are
the same either way. The platform starts on the reference (pose and rate).
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from aircraft.jsbsim_source import stream as fly_jsbsim
from aircraft.maneuver import Maneuver
from aircraft.modes import ModeFit, fit_mode
from aircraft.trajectory import FlightTrajectory
from cueing.washout import WashoutParams, WashoutResult
from smp_flightsim import __version__
from smp_flightsim.background import ahead, can_fork
from smp_flightsim.control.interface import Controller
from smp_flightsim.experiments import parallel_map
from smp_flightsim.flight_reference import ReferenceBuilder, ReferencePiece, TabulatedReference, platform_limits
from smp_flightsim.hardware.link import HardwareConfig, HardwareRun, fly_hardware
from smp_flightsim.hardware.log_thread import LogThread
from smp_flightsim.loop import ClosedLoop, SimConfig, control_times, run_metadata
from smp_flightsim.model.plant import InitialState, PlantParams, SimulatedPlant, neutral_pose
from smp_flightsim.model.uncertainty import Uncertainty, preset
from smp_flightsim.reference import sample
from smp_flightsim.runlog import COLUMNS, RunLog, RunLogWriter
from smp_flightsim.summary import summarise


@dataclass(frozen=True)
class FlightSpec:
    maneuver: Maneuver
    washout: WashoutParams = field(default_factory=WashoutParams)
    uncertainty: Uncertainty = field(default_factory=lambda: preset("rig"))
    control_rate_hz: float = 50.0
    plant_rate_hz: float = 1000.0
    seed: int = 0


@dataclass(frozen=True)
class FlightRun:
    trajectory: FlightTrajectory
    mode: ModeFit | None
    mode_error: str | None
    washout: WashoutResult
    reference: TabulatedReference
    log: RunLog


Prepared = tuple[FlightTrajectory, ModeFit | None, str | None, WashoutResult, TabulatedReference]


@dataclass(frozen=True)
class FlightEnd:
    """The last item of a flight's preparation: the mode fit over the whole trajectory, and the
    wall time JSBSim and the washout took."""

    mode: ModeFit | None
    mode_error: str | None
    wall_s: float


PIECE_S = 0.5  # flight seconds per piece: the loop starts after the first


def preparation_items(spec: FlightSpec) -> Iterator[ReferencePiece | FlightEnd]:
    """JSBSim and the washout, piece by piece: every `ReferencePiece`, then the `FlightEnd`."""
    start = time.perf_counter()
    m = spec.maneuver
    builder = ReferenceBuilder(spec.washout, m.duration_s, spec.control_rate_hz, spec.plant_rate_hz)
    if m.steps < 1:
        raise ValueError("the flight is shorter than one JSBSim step")
    pieces: list[FlightTrajectory] = []
    done = 0
    for piece in fly_jsbsim(m, max(1, round(PIECE_S * m.rate_hz))):
        pieces.append(piece)
        done += len(piece.time_s)
        yield builder.add(piece, last=done == m.steps)
    tr = FlightTrajectory.concatenate(pieces)
    try:
        mode, mode_error = fit_mode(tr, m.mode_name, m.mode_signal, m.mode_fit_from_s), None
    except (ValueError, RuntimeError) as exc:
        mode, mode_error = None, str(exc)
    yield FlightEnd(mode, mode_error, time.perf_counter() - start)


class Preparation:
    """A flight's JSBSim run and washout as they come (ahead in a forked process where it can be),
    or an already prepared flight as one piece. A context manager: leaving it stops the process.
    `first` is the first piece (a bad aircraft or trim raises there, before anything else), `pieces()`
    all of them in order (a flight that diverges later raises there), then `prepared` is the whole."""

    def __init__(self, spec: FlightSpec, prepared: Prepared | None = None, fork: bool | None = None) -> None:
        self.spec = spec
        self.forked = prepared is None and (can_fork() if fork is None else fork)
        self._items: Iterator[ReferencePiece | FlightEnd] | None = None
        self._context: Any = None
        self._received: list[ReferencePiece] = []
        self._end: FlightEnd | None = None
        self._prepared = prepared
        if prepared is not None:
            tr, mode, mode_error, res, ref = prepared
            t = control_times(spec.maneuver.duration_s, spec.control_rate_hz, spec.plant_rate_hz)
            self._received = [ReferencePiece(0, t, *ref.offsets(t), res.final_state, tr)]
            self._end = FlightEnd(mode, mode_error, 0.0)

    def __enter__(self) -> Preparation:
        if self._end is None:
            self._context = ahead(lambda: preparation_items(self.spec), self.forked)
            self._items = self._context.__enter__()
        return self

    def __exit__(self, *exc: Any) -> None:
        if self._context is not None:
            self._context.__exit__(*exc)
            self._context = None

    def _receive(self) -> bool:
        """Take the next item; False when there are no more."""
        if self._end is not None:
            return False
        if self._items is None:
            raise RuntimeError("use Preparation as a context manager")
        item = next(self._items)
        if isinstance(item, FlightEnd):
            self._end = item
            return False
        self._received.append(item)
        return True

    @property
    def first(self) -> ReferencePiece:
        if not self._received:
            self._receive()
        return self._received[0]

    @property
    def flight_meta(self) -> dict[str, Any]:
        """JSBSim's description of the flight (known after the trim)."""
        return self.first.trajectory.meta

    def pieces(self) -> Iterator[ReferencePiece]:
        k = 0
        while k < len(self._received) or self._receive():
            yield self._received[k]
            k += 1

    @property
    def end(self) -> FlightEnd:
        for _ in self.pieces():
            pass
        assert self._end is not None
        return self._end

    @property
    def prepared(self) -> Prepared:
        """The whole: trajectory, mode fit (or why it failed), washout result and platform reference."""
        if self._prepared is None:
            end = self.end
            p = self._received
            cat = lambda name: np.concatenate([getattr(x, name) for x in p])  # noqa: E731
            pose, rate, accel = cat("pose"), cat("rate"), cat("accel")
            self._prepared = (
                FlightTrajectory.concatenate([x.trajectory for x in p]),
                end.mode,
                end.mode_error,
                WashoutResult(pose, rate, accel, p[-1].washout_state),
                TabulatedReference(cat("time_s"), pose, rate, accel),
            )
        return self._prepared


def prepare(spec: FlightSpec) -> Prepared:
    """JSBSim and the washout, whole: the trajectory, its mode fit and the platform reference."""
    with Preparation(spec, fork=False) as p:
        return p.prepared


def initial_state(ref: TabulatedReference | ReferencePiece, plant: PlantParams) -> InitialState:
    """The platform starts on the reference; ValueError when the platform cannot (the flight
    starts faster than the drives or outside the workspace)."""
    start = ref.pose[0].copy()
    start[0:3] += neutral_pose(plant.mechanical)[0:3]
    initial = InitialState(tuple(start), tuple(ref.rate[0]))
    try:
        SimulatedPlant(plant).reset(initial)
    except ValueError as exc:
        raise ValueError(f"the platform cannot start on this flight's reference: {exc}") from None
    return initial


def flight_metadata(spec: FlightSpec, flight: dict[str, Any], mode: ModeFit | None) -> dict[str, Any]:
    """The sidecar fields that describe a flight: the maneuver, JSBSim's `flight` meta, the washout, the mode."""
    m = spec.maneuver
    return {
        "scenario": None,
        "maneuver": m.name,
        "maneuver_source": m.source,
        "aircraft": m.aircraft,
        "flight": flight,
        "washout": {"scale": list(spec.washout.scale), "omega_n_rad_s": spec.washout.omega_n_rad_s, "zeta": spec.washout.zeta,
                    "omega_b_rad_s": spec.washout.omega_b_rad_s, "limits": {"position_m": list(platform_limits().position_m)}},
        "mode": _mode_meta(mode),
    }  # fmt: skip


def _mode_meta(mode: ModeFit | None) -> dict[str, Any] | None:
    return None if mode is None else {"name": mode.name, "signal": mode.signal, "period_s": mode.period_s, "damping_ratio": mode.damping_ratio}


def _plant(spec: FlightSpec) -> PlantParams:
    return PlantParams(uncertainty=spec.uncertainty, plant_rate_hz=spec.plant_rate_hz)


def _fly(source: Preparation, controller: Controller[Any], initial: InitialState | None, log: RunLogWriter | None, on_row: Any) -> FlightRun:
    """Fly each piece of `source` as it comes; the platform starts on the reference unless `initial`."""
    spec = source.spec
    plant = _plant(spec)
    loop = ClosedLoop(controller, plant, SimConfig(spec.maneuver.duration_s, spec.control_rate_hz, spec.seed),
                      initial or initial_state(source.first, plant), log, on_row)  # fmt: skip
    for piece in source.pieces():
        loop.run(sample(TabulatedReference(piece.time_s, piece.pose, piece.rate, piece.accel), piece.time_s, loop.neutral))
    run_log = loop.finish()
    tr, mode, mode_error, res, ref = source.prepared
    return FlightRun(tr, mode, mode_error, res, ref, run_log)


def fly(
    spec: FlightSpec,
    controller: Controller[Any],
    log: RunLogWriter | None = None,
    on_row: Any = None,
    prepared: Prepared | Preparation | None = None,
    initial: InitialState | None = None,
) -> FlightRun:
    """Fly `spec` with `controller` on the simulated plant (from `initial`, by default on the
    reference), JSBSim running alongside unless `prepared` is given."""
    if isinstance(prepared, Preparation):
        return _fly(prepared, controller, initial, log, on_row)
    with Preparation(spec, prepared) as source:
        return _fly(source, controller, initial, log, on_row)


def _fly_one(job: tuple[FlightSpec, Controller[Any], Any]) -> RunLog:
    spec, controller, prepared = job
    return fly(spec, controller, prepared=prepared).log


def fly_many(specs: list[FlightSpec], controllers: list[Controller[Any]], jobs: int = 2) -> dict[tuple[str, str], RunLog]:
    """Every flight with every controller (JSBSim once per flight), in `jobs` processes."""
    work = [(spec, c, prepared) for spec in specs for prepared in [prepare(spec)] for c in controllers]
    logs = parallel_map(_fly_one, work, jobs)
    return {(spec.maneuver.name, c.name): log for (spec, c, _), log in zip(work, logs)}


def fly_logged(
    spec: FlightSpec,
    controller: Controller[Any],
    path: Path,
    on_row: Any = None,
    prepared: Prepared | Preparation | None = None,
    initial: InitialState | None = None,
) -> tuple[FlightRun, dict[str, Any]]:
    """Fly and write the run log at `path` with the flight's metadata and summary (what `launch.py
    fly` and the viewer's Fly button do). ValueError or ManeuverError (before anything is written)
    when the flight cannot be flown or the platform cannot start on its reference; ManeuverError
    (with the log marked aborted) when JSBSim's flight diverges on the way; OSError when the log
    cannot be written. `initial` is the one `initial_state` already gave, if the caller checked it."""
    if isinstance(prepared, Preparation):
        return _fly_logged(prepared, controller, path, on_row, initial)
    with Preparation(spec, prepared) as source:
        return _fly_logged(source, controller, path, on_row, initial)


def _fly_logged(source: Preparation, controller: Controller[Any], path: Path, on_row: Any, initial: InitialState | None) -> tuple[FlightRun, dict[str, Any]]:
    spec = source.spec
    plant = _plant(spec)
    initial = initial or initial_state(source.first, plant)
    config = SimConfig(spec.maneuver.duration_s, spec.control_rate_hz, spec.seed)
    meta = run_metadata(controller, plant, config) | flight_metadata(spec, source.flight_meta, None)
    with RunLogWriter(path, meta) as writer:
        result = _fly(source, controller, initial, writer, on_row)
        writer.meta["mode"] = _mode_meta(result.mode)  # known once the whole flight is in
        summary = summarise(result.log) | {
            "limit_counts": result.log.meta["limit_counts"],
            "washout_velocity_exceeded_samples": result.washout.final_state.exceed_velocity,
            "washout_acceleration_exceeded_samples": result.washout.final_state.exceed_acceleration,
        }
        writer.close("complete", summary=summary)
    return result, summary


def fly_hardware_logged(
    spec: FlightSpec,
    controller: Controller[Any],
    config: HardwareConfig,
    path: Path,
    on_row: Any = None,
    prepared: Prepared | None = None,
) -> tuple[HardwareRun, RunLog, dict[str, Any]]:
    """Fly `spec` on the rig over the link and write the run log at `path` (marked aborted, with
    the reason, when the run stopped early). OSError when the log cannot be written."""
    tr, mode, _, _, ref = prepared or prepare(spec)
    mech = config.safety.mechanical
    meta = {
        "software_version": __version__,
        "controller": controller.describe(),
        "plant": "hardware",
        "hardware": {"rig": config.rig_text, "soft_stage_limits_m": [config.safety.soft_min_m, config.safety.soft_max_m],
                     "watchdog_cycles": config.safety.watchdog_cycles},
        "control_rate_hz": spec.control_rate_hz,
        "duration_s": spec.maneuver.duration_s,
    } | flight_metadata(spec, tr.meta, mode)  # fmt: skip
    if abs(config.control_rate_hz - spec.control_rate_hz) > 1e-9:
        raise ValueError("the hardware loop's control rate must be the flight's")
    with RunLogWriter(path, meta) as writer:
        rows = LogThread(writer)  # disk writes off the real-time thread

        def row(r: np.ndarray) -> None:
            rows.put(r)
            if on_row is not None:
                on_row(r)

        try:
            run = fly_hardware(controller, sample(ref, ref.time_s, neutral_pose(mech)), config, on_row=row)
        finally:
            rows.close()
        log = RunLog(path, writer.meta, {c: run.table[:, j] for j, c in enumerate(COLUMNS)})
        summary = (summarise(log) if log.rows else {}) | {
            "loop": run.loop,
            "link": run.link,
            "stop": run.stop.as_dict(),
            "approach_s": run.approach_s,
        }
        writer.close("aborted" if run.stop.reason else "complete", reason=run.stop.reason, summary=summary)
    return run, log, summary
