"""Flying a maneuver end to end: JSBSim -> washout -> controller -> plant -> run log.

The flight trajectory (JSBSim's rate) is resampled onto the control grid by linear interpolation
(quaternions renormalised), washed out sample by sample, and the resulting x_d, x_d_dot, x_d_ddot
drive the closed loop. The platform starts on the reference (pose and rate).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from aircraft.jsbsim_source import fly as fly_jsbsim
from aircraft.maneuver import Maneuver
from aircraft.modes import ModeFit, fit_mode
from aircraft.trajectory import FlightTrajectory, quaternion_to_matrix
from cueing.limits import TranslationLimits
from cueing.washout import CueSeries, Washout, WashoutParams, WashoutResult, run_batch
from smp_flightsim import __version__
from smp_flightsim.control.interface import Controller
from smp_flightsim.experiments import parallel_map
from smp_flightsim.hardware.link import HardwareConfig, HardwareRun, fly_hardware
from smp_flightsim.hardware.log_thread import LogThread
from smp_flightsim.loop import SimConfig, run_metadata, simulate, substeps
from smp_flightsim.model.params import MechanicalParams, MotionCapability
from smp_flightsim.model.plant import InitialState, PlantParams, SimulatedPlant, neutral_pose
from smp_flightsim.model.uncertainty import Uncertainty, preset
from smp_flightsim.model.workspace import inscribed_box
from smp_flightsim.reference import sample
from smp_flightsim.runlog import COLUMNS, RunLog, RunLogWriter
from smp_flightsim.summary import summarise


def platform_limits(mech: MechanicalParams = MechanicalParams(), table: MotionCapability = MotionCapability()) -> TranslationLimits:
    """The washout's workspace: the box inscribed in the reachable workspace (not Table II's
    unreachable Y), and Table II's velocity and acceleration limits."""
    return TranslationLimits(inscribed_box(mech), table.max_velocity_m_s, table.max_acceleration_m_s2)


@dataclass(frozen=True)
class TabulatedReference:
    """x_d on a time grid (translation about neutral), as the loop's `ReferenceTrajectory`."""

    time_s: np.ndarray
    pose: np.ndarray
    rate: np.ndarray
    accel: np.ndarray

    def offsets(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if len(t_s) == len(self.time_s) and np.allclose(t_s, self.time_s, rtol=0, atol=1e-9):
            return self.pose, self.rate, self.accel
        cols = lambda a: np.column_stack([np.interp(t_s, self.time_s, a[:, i]) for i in range(6)])  # noqa: E731
        return cols(self.pose), cols(self.rate), cols(self.accel)


def cue_series(tr: FlightTrajectory, t_s: np.ndarray) -> CueSeries:
    """The trajectory resampled at t_s (linear interpolation; held before the first sample)."""
    lin = lambda a: np.column_stack([np.interp(t_s, tr.time_s, a[:, i]) for i in range(a.shape[1])])  # noqa: E731
    q = lin(tr.quaternion_wxyz)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    r = quaternion_to_matrix(q)
    f, eu, er = lin(tr.specific_force_body_m_s2), lin(tr.euler_rad), lin(tr.euler_rates_rad_s)
    ea = lin(tr.euler_accelerations())
    g = np.interp(t_s, tr.time_s, tr.gravity_m_s2)
    return CueSeries(r, f, g, eu, er, ea)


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


def reference_from_trajectory(
    tr: FlightTrajectory, params: WashoutParams, duration_s: float, control_rate_hz: float = 50.0, plant_rate_hz: float = 1000.0
) -> tuple[WashoutResult, TabulatedReference]:
    """Wash out a flight trajectory onto the control grid: the platform reference."""
    dt = substeps(plant_rate_hz, control_rate_hz) / plant_rate_hz
    t = np.arange(int(np.floor(duration_s / dt + 1e-9))) * dt
    res = run_batch(Washout(params, platform_limits(), dt), cue_series(tr, t))
    return res, TabulatedReference(t, res.pose, res.rate, res.accel)


def prepare(spec: FlightSpec) -> tuple[FlightTrajectory, ModeFit | None, str | None, WashoutResult, TabulatedReference]:
    """JSBSim and the washout: the trajectory, its mode fit and the platform reference."""
    m = spec.maneuver
    tr = fly_jsbsim(m)
    try:
        mode, mode_error = fit_mode(tr, m.mode_name, m.mode_signal, m.mode_fit_from_s), None
    except (ValueError, RuntimeError) as exc:
        mode, mode_error = None, str(exc)
    res, ref = reference_from_trajectory(tr, spec.washout, m.duration_s, spec.control_rate_hz, spec.plant_rate_hz)
    return tr, mode, mode_error, res, ref


def initial_state(ref: TabulatedReference, plant: PlantParams) -> InitialState:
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


def flight_metadata(spec: FlightSpec, tr: FlightTrajectory, mode: ModeFit | None) -> dict[str, Any]:
    m = spec.maneuver
    return {
        "scenario": None,
        "maneuver": m.name,
        "maneuver_source": m.source,
        "aircraft": m.aircraft,
        "flight": tr.meta,
        "washout": {"scale": list(spec.washout.scale), "omega_n_rad_s": spec.washout.omega_n_rad_s, "zeta": spec.washout.zeta,
                    "omega_b_rad_s": spec.washout.omega_b_rad_s, "limits": {"position_m": list(platform_limits().position_m)}},
        "mode": None if mode is None else {"name": mode.name, "signal": mode.signal, "period_s": mode.period_s, "damping_ratio": mode.damping_ratio},
    }  # fmt: skip


def fly(
    spec: FlightSpec,
    controller: Controller[Any],
    log: RunLogWriter | None = None,
    on_row: Any = None,
    prepared: tuple[FlightTrajectory, ModeFit | None, str | None, WashoutResult, TabulatedReference] | None = None,
    initial: InitialState | None = None,
) -> FlightRun:
    """Fly `spec` with `controller` on the simulated plant (from `initial`, by default on the reference)."""
    tr, mode, mode_error, res, ref = prepared or prepare(spec)
    plant = PlantParams(uncertainty=spec.uncertainty, plant_rate_hz=spec.plant_rate_hz)
    config = SimConfig(spec.maneuver.duration_s, spec.control_rate_hz, spec.seed)
    run_log = simulate(controller, ref, plant, config, initial or initial_state(ref, plant), log=log, on_row=on_row)
    return FlightRun(tr, mode, mode_error, res, ref, run_log)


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
    prepared: tuple[FlightTrajectory, ModeFit | None, str | None, WashoutResult, TabulatedReference] | None = None,
    initial: InitialState | None = None,
) -> tuple[FlightRun, dict[str, Any]]:
    """Fly and write the run log at `path` with the flight's metadata and summary (what `launch.py
    fly` and the viewer's Fly button do). ValueError (before anything is written) when the platform
    cannot start on the reference; OSError when the log cannot be written. `initial` is the one
    `initial_state` already gave, if the caller checked it."""
    prepared = prepared or prepare(spec)
    tr, mode, _, _, ref = prepared
    plant = PlantParams(uncertainty=spec.uncertainty, plant_rate_hz=spec.plant_rate_hz)
    initial = initial or initial_state(ref, plant)
    config = SimConfig(spec.maneuver.duration_s, spec.control_rate_hz, spec.seed)
    meta = run_metadata(controller, plant, config) | flight_metadata(spec, tr, mode)
    with RunLogWriter(path, meta) as writer:
        result = fly(spec, controller, log=writer, on_row=on_row, prepared=prepared, initial=initial)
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
    prepared: tuple[FlightTrajectory, ModeFit | None, str | None, WashoutResult, TabulatedReference] | None = None,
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
    } | flight_metadata(spec, tr, mode)  # fmt: skip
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
