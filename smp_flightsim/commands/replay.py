"""`launch.py replay PATH`: recompute a run log's metrics (and re-fly it), or fly a flight log.

PATH is detected as a run log (a `NAME.json` sidecar, or the run-log columns), a JSBSim CSV or a
simple flight CSV (`aircraft.flightlog` documents both); `--format` overrides. Every input is
validated before anything is written: bad input is one line on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import math
import sys
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from aircraft.csvtable import TableError
from aircraft.flightlog import FORMATS, detect, read_flight_log
from cueing.washout import WashoutParams
from smp_flightsim.closedloop.flight import (
    TabulatedReference,
    cue_report,
    cue_warning,
    cueing_line,
    euler_singularity,
    impact_of,
    initial_state,
    optimiser_warning,
    reference_from_trajectory,
)
from smp_flightsim.closedloop.logged import simulate_logged
from smp_flightsim.closedloop.loop import SimConfig
from smp_flightsim.closedloop.metrics import ALL_AXES
from smp_flightsim.closedloop.summary import render, run_summary, stored_cue, summarise
from smp_flightsim.closedloop.warmup import ensure_compiled
from smp_flightsim.commands import options
from smp_flightsim.commands.errors import UserError
from smp_flightsim.control.registry import FACTORIES, make_controller
from smp_flightsim.model.kinematics import geometry, jacobian_parts, pose_rates
from smp_flightsim.model.plant import InitialState, PlantParams, SimulatedPlant, neutral_pose
from smp_flightsim.model.sensors import SensorParams
from smp_flightsim.model.uncertainty import Uncertainty
from smp_flightsim.runlog import RunLog, RunLogError, default_log_path, read_run_log, sidecar_path
from smp_flightsim.runlog.columns import (
    CUE_COLUMNS,
    CUE_FORCE,
    CUE_TILT,
    POSE_COLUMNS,
    QUAT,
    REF_ACCEL_COLUMNS,
    REF_POSE_COLUMNS,
    REF_QUAT,
    REF_RATE_COLUMNS,
)

RUN_LOG = "runlog"
_LOG_TO_SI = np.array([1.0, 1.0, 1.0, math.pi / 180, math.pi / 180, math.pi / 180])  # log's m, deg -> m, rad
ALL_FORMATS = (RUN_LOG, *FORMATS)


HELP = "recompute a run log's metrics (--refly: fly its reference again), or fly a JSBSim / simple flight CSV"
DESCRIPTION = ("PATH is a run log (CSV with its JSON sidecar), a JSBSim CSV (<output type=\"CSV\">; its Q(1..4)_{LOCAL} quaternion "
               "when present, else Phi, Theta, Psi) or a simple flight CSV (time_s and qw, qx, qy, qz or roll_deg, pitch_deg, yaw_deg; optional "
               "p_deg_s q_deg_s r_deg_s, fx_m_s2 fy_m_s2 fz_m_s2 or north_m east_m down_m). Flights through the vertical and inverted replay.")  # fmt: skip


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("path", type=Path, metavar="PATH")
    options.controller(p, None, "controller for a flight log or --refly")
    p.add_argument("--refly", action="store_true", help="fly a run log's reference again and print both side by side")
    options.uncertainty(p, None, "plant uncertainty (default: the log's, or rig)")
    options.cueing(p)
    p.add_argument("--format", dest="fmt", choices=ALL_FORMATS, default=None, help="override the detected format")
    options.seed(p)
    options.log(p, "run log to write (default under runs/)", "OUT")
    p.add_argument("--view", action="store_true", help="then play it (or the re-flown / replayed run) in the browser viewer at 127.0.0.1:8080")


def detect_format(path: Path) -> str:
    if not path.exists():
        raise UserError(f"{path}: file not found")
    if path.is_dir():
        raise UserError(f"{path}: is a directory (use `launch.py runs {path}` to list runs)")
    if sidecar_path(path).exists():
        return RUN_LOG
    try:
        with open(path, "rb") as f:
            head = f.read(65536)
    except OSError as exc:
        raise UserError(f"{path}: cannot read ({exc.strerror})") from None
    if not head.strip():
        raise UserError(f"{path}:1: empty file")
    if b"\x00" in head:
        raise UserError(f"{path}: binary data, not a CSV text file")
    fmt = detect(path)
    if fmt is not None:
        return fmt
    if b"ref_x_m" in head.split(b"\n", 1)[0]:
        raise UserError(f"{path}: looks like a run log but its sidecar {sidecar_path(path).name} is missing")
    raise UserError(
        f"{path}:1: unrecognised format: not a run log (no sidecar {sidecar_path(path).name}), a JSBSim CSV "
        "(Time, Phi (deg), ...) or a flight CSV (time_s, roll_deg, pitch_deg, yaw_deg); see --format"
    )


def _read_run_log(path: Path) -> RunLog:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            log = read_run_log(path)
        except RunLogError as exc:
            raise UserError(str(exc)) from None
    for w in caught:
        print(f"warning: {w.message}", file=sys.stderr)
    return log


def _controller(name: str | None, default: str) -> Any:
    chosen = name or default
    if chosen not in FACTORIES:
        raise UserError(f"unknown controller {chosen!r}; choose from {', '.join(FACTORIES)}")
    return make_controller(chosen)


def _reference_from_log(log: RunLog, neutral: np.ndarray) -> TabulatedReference:
    missing = [c for c in REF_RATE_COLUMNS + REF_ACCEL_COLUMNS if c not in log.data]
    if missing:
        raise UserError(f"{log.path}: the log has no reference derivatives ({missing[0]}, ...): it cannot be re-flown")
    pose = np.hstack([log.array(REF_POSE_COLUMNS[0:3]) - neutral[0:3], log.array(REF_QUAT)])
    pose[:, 3:7] /= np.linalg.norm(pose[:, 3:7], axis=1, keepdims=True)
    cue = log.array(CUE_COLUMNS[0:8]) if all(c in log.data for c in CUE_COLUMNS[0:8]) else None
    if cue is not None and np.all(np.isfinite(cue)):
        force = log.array(CUE_FORCE) if all(c in log.data for c in CUE_FORCE) else np.full((len(cue), 3), np.nan)  # older logs: unknown
        tilt = log.data[CUE_TILT] if CUE_TILT in log.data else np.zeros(len(cue))  # older logs: one to one
        cue = np.hstack([cue, force, np.radians(tilt)[:, None]])
        cue[:, 0:4] /= np.linalg.norm(cue[:, 0:4], axis=1, keepdims=True)
        cue[:, 4:8] *= math.pi / 180.0  # the aircraft's rates and the gap kept in the re-flown log
    else:
        cue = None
    return TabulatedReference(log.data["time_s"] - log.data["time_s"][0], pose, log.array(REF_RATE_COLUMNS) * _LOG_TO_SI,
                              log.array(REF_ACCEL_COLUMNS) * _LOG_TO_SI, cue)  # fmt: skip


def _initial_from_log(log: RunLog, plant: PlantParams) -> InitialState:
    pose = np.r_[log.array(POSE_COLUMNS[0:3])[0], log.array(QUAT)[0]]
    pose[3:7] /= np.linalg.norm(pose[3:7])
    q = log.array(["q1_m", "q2_m", "q3_m", "q4_rad", "q5_rad", "q6_rad"])[0]
    qd = log.array(["q1dot_m_s", "q2dot_m_s", "q3dot_m_s", "q4dot_rad_s", "q5dot_rad_s", "q6dot_rad_s"])[0]
    rate = pose_rates(jacobian_parts(geometry(plant.mechanical), np.ascontiguousarray(q)), pose[3:7], np.ascontiguousarray(qd))
    initial = InitialState(tuple(float(v) for v in pose), tuple(float(v) for v in rate))
    try:
        SimulatedPlant(plant).reset(initial)
    except ValueError as exc:
        raise UserError(f"{log.path}: the first row cannot start the platform: {exc}") from None
    return initial


def _simulate_logged(controller: Any, ref: TabulatedReference, plant: PlantParams, config: SimConfig, initial: InitialState, out: Path,
                meta: dict[str, Any], t_from_s: float, cue: dict[str, Any]) -> dict[str, Any]:  # fmt: skip
    """Fly ref on the simulated plant into the run log `out` (metadata `meta` and the run's);
    returns its summary over t >= t_from_s, with the rotation stage's figures `cue`
    (`flight.cue_report`). An Euler-form controller near the vertical is warned off on stderr and
    in the log (`euler_singularity`)."""
    singular = euler_singularity(controller, ref)
    if singular:
        print(f"warning: {singular}", file=sys.stderr)
        meta = meta | {"warnings": [singular]}
    try:
        return simulate_logged(controller, ref, plant, config, initial, out, meta, lambda log: run_summary(log, t_from_s, cue)).summary
    except OSError as exc:
        raise UserError(f"cannot write the log {out}: {exc}") from None


def replay_run_log(args: argparse.Namespace) -> Path:
    """Print the log's metrics (and re-fly it); returns the log to show: the re-flown one or PATH."""
    if args.cueing != "one-to-one" or args.cueing_file is not None:
        raise UserError("--cueing cues a flight log; a run log's reference was cued when it was flown (--refly flies it again as it is)")
    log = _read_run_log(args.path)
    meta = log.meta
    t_from = float((meta.get("summary") or {}).get("metric_from_s", 0.0))
    what = meta.get("maneuver") or meta.get("scenario") or "?"
    ctrl_name = (meta.get("controller") or {}).get("name", "?")
    print(f"{args.path}: {what}, {meta.get('aircraft') or '-'}, {ctrl_name}, {log.rows} rows, {log.data['time_s'][-1]:.2f} s, status {meta['status']}")
    if meta["status"] != "complete":
        print(f"note: the run did not complete (status {meta['status']}{': ' + meta['reason'] if meta.get('reason') else ''}); metrics of its rows", file=sys.stderr)
    original = summarise(log, t_from)
    if (warn := cue_warning(original)) is not None:
        print(f"warning: {warn}", file=sys.stderr)
    if not args.refly:
        if args.controller or args.uncertainty:
            raise UserError("--controller and --uncertainty re-fly a run log: add --refly")
        print(render(original))
        return args.path
    try:
        if args.uncertainty:
            rig = options.rig_of(args.uncertainty)
            unc, sensors = rig.uncertainty, rig.sensors
        else:
            unc = Uncertainty.from_description(meta.get("uncertainty") or {"components": []})
            sensors = SensorParams(**meta["sensors"]) if isinstance(meta.get("sensors"), dict) else SensorParams()
        plant = PlantParams(uncertainty=unc, sensors=sensors, plant_rate_hz=float(meta.get("plant_rate_hz", 1000.0)))
        rate = float(meta.get("control_rate_hz", 50.0))
        config = SimConfig(log.rows / rate, rate, args.seed)
        SimConfig.check_rates(plant.plant_rate_hz, config.control_rate_hz)
    except (ValueError, TypeError) as exc:
        raise UserError(f"{sidecar_path(args.path)}: cannot re-fly: {exc}") from None
    controller = _controller(args.controller, ctrl_name if ctrl_name in FACTORIES else "dob-smc")
    ensure_compiled()
    ref = _reference_from_log(log, neutral_pose(plant.mechanical))
    initial = _initial_from_log(log, plant)
    out = args.log or default_log_path(options.RUNS_DIR, f"{args.path.stem}-refly-{controller.name}")
    new_meta = {"scenario": meta.get("scenario"), "maneuver": meta.get("maneuver"), "aircraft": meta.get("aircraft"), "replay_of": str(args.path)}
    again = _simulate_logged(controller, ref, plant, config, initial, out, new_meta, t_from, stored_cue(meta))
    print(f"re-flown with {controller.name} under '{unc.name}' -> {out}")
    print(f"errors over t >= {t_from:g} s: RMSE / e_Max")
    print(f"{'axis':<8} {ctrl_name + ' (log)':<26} {controller.name + ' (re-flown)':<26}")
    for a in ALL_AXES:
        unit = "m" if a in ("x", "y", "z") else "deg"
        o = f"{original['rmse'][a]:.4g} / {original['emax'][a]:.4g}"
        n = f"{again['rmse'][a]:.4g} / {again['emax'][a]:.4g}"
        print(f"{a:<8} {o:<26} {n:<26} {unit}")
    return out


def replay_flight(args: argparse.Namespace, fmt: str) -> Path:
    """Fly a flight log like `fly`; returns the run log written."""
    if args.refly:
        raise UserError("--refly re-flies a run log; a flight log is always flown: drop --refly")
    try:
        tr = read_flight_log(args.path, fmt)
    except TableError as exc:
        raise UserError(str(exc)) from None
    controller = _controller(args.controller, "dob-smc")
    rig = options.rig_of(args.uncertainty or "rig")
    plant = PlantParams(uncertainty=rig.uncertainty, sensors=rig.sensors)
    duration = float(tr.time_s[-1])
    if duration < 0.1:
        raise UserError(f"{args.path}: the log covers {duration:.3f} s, too short to replay")
    params, cueing = WashoutParams(), options.cueing_of(args)
    ensure_compiled()
    try:
        res, ref = reference_from_trajectory(tr, params, duration, cueing=cueing)
    except ValueError as exc:
        raise UserError(f"{args.path}: {exc}") from None
    try:
        initial = initial_state(ref, plant)
    except ValueError as exc:
        raise UserError(f"{args.path}: {exc}") from None
    config = SimConfig(duration, 50.0, args.seed)
    out = args.log or default_log_path(options.RUNS_DIR, f"replay-{args.path.stem}-{controller.name}")
    meta = {"scenario": None, "maneuver": f"replay of {args.path.name}", "aircraft": None, "flight_log": str(args.path), "flight_log_format": fmt,
            "flight_log_notes": list(tr.meta.get("notes", [])), "cueing": cueing.as_dict()}
    impact = impact_of(tr)
    extra = cue_report(ref) | ({} if impact is None else {"impact": impact.summary(impact.at_s)})
    summary = _simulate_logged(controller, ref, plant, config, initial, out, meta, 0.0, extra)
    print(f"{args.path}: {fmt}, {len(tr.time_s)} samples at {tr.meta['rate_hz']:.4g} Hz, {duration:.2f} s; {controller.name} under '{plant.uncertainty.name}'")
    for note in tr.meta.get("notes", []):
        print(f"note: {note}")
    print(render(summary))
    if (line := cueing_line(cueing.mode, summary)) is not None:
        print(line)
    if (warn := optimiser_warning(summary)) is not None:
        print(f"warning: {warn}", file=sys.stderr)
    if (warn := cue_warning(summary)) is not None:
        print(f"warning: {warn}", file=sys.stderr)
    if res.final_state.exceed_velocity or res.final_state.exceed_acceleration:
        print(f"washout: reference above Table II's velocity in {res.final_state.exceed_velocity} and acceleration in {res.final_state.exceed_acceleration} samples")
    print(f"log {out}")
    return out


def run(args: argparse.Namespace) -> int:
    if args.fmt is not None and args.fmt not in ALL_FORMATS:
        raise UserError(f"--format must be one of {', '.join(ALL_FORMATS)}")
    fmt = args.fmt or detect_format(args.path)
    if not args.path.is_file():
        raise UserError(f"{args.path}: file not found")
    shown = replay_run_log(args) if fmt == RUN_LOG else replay_flight(args, fmt)
    if args.view:
        from smp_flightsim.viewer.live import serve_until_interrupted, start_viewer

        viewer = start_viewer("127.0.0.1", 8080, options.RUNS_DIR)
        viewer.load_log(shown)
        print("Ctrl-C to stop", flush=True)
        serve_until_interrupted(viewer)
    return 0
