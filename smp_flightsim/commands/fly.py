"""`launch.py fly`: fly a JSBSim maneuver through the washout and a controller on the simulated plant
(optionally watched live in the browser)."""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

from aircraft.maneuver import ManeuverError, builtin_maneuvers, resolve
from cueing.washout import WashoutFileError, WashoutParams, load_washout_params
from smp_flightsim.closedloop.flight import (
    FlightSpec,
    cue_warning,
    cueing_line,
    euler_singularity,
    initial_state,
    optimiser_warning,
    prepare,
    simulate_flight_logged,
)
from smp_flightsim.closedloop.summary import render
from smp_flightsim.closedloop.warmup import ensure_compiled
from smp_flightsim.commands import options
from smp_flightsim.commands.errors import UserError
from smp_flightsim.control.interface import Controller
from smp_flightsim.control.registry import make_controller
from smp_flightsim.runlog import default_log_path

HELP = "fly a JSBSim maneuver through the washout and a controller on the simulated plant (the main job)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--maneuver", default="phugoid", metavar="NAME|FILE",
                   help=f"{', '.join(builtin_maneuvers())} (`launch.py maneuvers` describes them) or a maneuver .toml (default phugoid)")  # fmt: skip
    p.add_argument("--aircraft", default=None, metavar="NAME", help="any aircraft shipped with JSBSim (default: the maneuver's, c172x)")
    p.add_argument("--altitude", dest="altitude_ft", type=float, default=None, metavar="FT", help="initial altitude, ft (default: the maneuver's)")
    p.add_argument("--airspeed", dest="airspeed_kcas", type=float, default=None, metavar="KT", help="initial calibrated airspeed, kt (default: the maneuver's)")
    options.controller(p)
    options.rig_link(p, "sim: the simulated plant; hardware: the rig over UDP (docs/hardware-protocol.md)",
                     "the rig's address, with --plant hardware (e.g. an emulate-hardware on 127.0.0.1:9870)",
                     "with --plant hardware: fly over the unauthenticated link (any process that can reach it could command the rig)")  # fmt: skip
    options.uncertainty(p)
    options.duration(p, "flight seconds (default: the maneuver's)")
    options.seed(p)
    options.log(p, "run log CSV (default runs/<maneuver>-<aircraft>-<controller>-<time>.csv)")
    p.add_argument("--washout", dest="washout_file", type=Path, default=None, metavar="FILE",
                   help="TOML overriding washout parameters (scale, omega_n_rad_s, zeta, omega_b_rad_s, heading_offset)")  # fmt: skip
    p.add_argument("--washout-scale", default=None, metavar="SX,SY,SZ", help="translational scale per axis")
    options.cueing(p)
    options.view_switch(p, "watch the run live in the browser, then replay it there (Ctrl-C to stop)", "no viewer (the default)")
    options.viewer(p)
    p.add_argument("--no-pace", dest="pace", action="store_false", help="with --view: do not slow the run to real time")


def _washout(args: argparse.Namespace) -> WashoutParams:
    params = WashoutParams()
    if args.washout_file is not None:
        try:
            params = load_washout_params(args.washout_file, params)
        except WashoutFileError as exc:
            raise UserError(str(exc)) from None
    scale = options.three_numbers(args.washout_scale, "--washout-scale", "SX,SY,SZ")
    if scale is not None:
        try:
            params = replace(params, scale=scale)
        except ValueError as exc:
            raise UserError(str(exc)) from None
    return params


class _Progress:
    """A one-line progress bar on stderr (only on a terminal, only for runs over 30 simulated s)."""

    def __init__(self, total_rows: int, label: str) -> None:
        self.total, self.label, self.done, self.shown = total_rows, label, 0, -1
        self.active = sys.stderr.isatty() and total_rows > 1500

    def __call__(self, row: object) -> None:
        self.done += 1
        pct = self.done * 100 // self.total
        if self.active and pct != self.shown:
            self.shown = pct
            print(f"\r{self.label} [{'#' * (pct // 4):<25}] {pct:3d}%", end="", file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.active:
            print(file=sys.stderr)


def hardware_config(plant: str, hardware: str | None, viewer_option: str | None, key_file: Path | None = None, insecure: bool = False) -> Any:
    """The link's `HardwareConfig` for --plant hardware (None for the simulated plant) with the
    rig's key from `key_file` (or none with `insecure`, `keyfile.rig_key`); `viewer_option`, the
    option that asked for the viewer (refused with the rig), if any."""
    if plant == "sim":
        for given, option in ((hardware, "--hardware HOST:PORT"), (key_file, "--key-file"), (insecure or None, "--insecure-no-key")):
            if given is not None:
                raise UserError(f"{option} needs --plant hardware")
        return None
    if hardware is None:
        raise UserError("--plant hardware needs --hardware HOST:PORT (the rig's address; `launch.py emulate-hardware` serves one)")
    if viewer_option is not None:
        raise UserError(f"{viewer_option} is not available with --plant hardware (the viewer would share the real-time loop's process); "
                        "open the log with `launch.py view` afterwards")  # fmt: skip
    from smp_flightsim.commands.keyfile import rig_key
    from smp_flightsim.hardware.config import HardwareConfig
    from smp_flightsim.hardware.endpoint import parse_address

    try:
        address = parse_address(hardware)
    except ValueError as exc:
        raise UserError(f"--hardware: {exc}") from None
    return HardwareConfig(address, key=rig_key(key_file, insecure))


def run(args: argparse.Namespace) -> int:
    hardware = hardware_config(args.plant, args.hardware, "--view" if args.view else None, args.key_file, args.insecure_no_key)
    try:
        maneuver = resolve(args.maneuver).with_overrides(args.aircraft, args.altitude_ft, args.airspeed_kcas, args.duration_s)
        controller = make_controller(args.controller)
        rig = options.rig_of(args.uncertainty)
        spec = FlightSpec(maneuver, _washout(args), rig.uncertainty, seed=args.seed, cueing=options.cueing_of(args), sensors=rig.sensors)
    except (ManeuverError, ValueError) as exc:
        raise UserError(str(exc)) from None
    ensure_compiled()
    start = time.perf_counter()
    try:
        prepared = prepare(spec)
        initial = initial_state(prepared.reference, spec.plant())
    except ManeuverError as exc:
        raise UserError(str(exc)) from None
    except ValueError as exc:
        raise UserError(f"{maneuver.source}: {exc}") from None
    jsbsim_s = time.perf_counter() - start
    mode, mode_error = prepared.mode, prepared.mode_error
    singular = euler_singularity(controller, prepared.reference)
    if singular and hardware is not None:
        raise UserError(f"refused: {singular}; on the rig that would turn the cockpit over")
    if singular:
        print(f"warning: {singular}", file=sys.stderr)
    path = args.log or default_log_path(options.RUNS_DIR, f"{maneuver.name}-{maneuver.aircraft}-{controller.name}")
    if hardware is not None:
        return _run_hardware(args, spec, controller, hardware, prepared, path)
    progress = _Progress(len(prepared.reference.time_s), f"flying {maneuver.name}")
    viewer = live = None
    if args.view:
        from smp_flightsim.viewer.live import LiveView

        live = LiveView(args.host, args.port, options.RUNS_DIR, pace=args.pace)
        viewer = live.viewer
        live.begin(f"{maneuver.name} ({maneuver.aircraft}, {controller.name})")
    on_row = (lambda row: (progress(row), live.row(row))) if live else progress  # type: ignore[union-attr]
    try:
        result, summary = simulate_flight_logged(spec, controller, path, on_row=on_row, prepared=prepared, initial=initial)
    except OSError as exc:
        raise UserError(f"cannot write the log {path}: {exc}") from None
    finally:
        progress.close()
    wall = time.perf_counter() - start
    print(f"{maneuver.name}: {maneuver.aircraft} at {maneuver.altitude_m / 0.3048:.0f} ft, {maneuver.airspeed_cas_m_s / 0.514444:.0f} KCAS, "
          f"{maneuver.duration_s:g} s; {controller.name} on the simulated plant, uncertainty '{rig.name}'")  # fmt: skip
    if mode is not None:
        print(f"measured {mode.name} mode ({mode.signal}): period {mode.period_s:.2f} s, damping ratio {mode.damping_ratio:.3f}")
    else:
        print(f"mode fit: {mode_error}")
    print(render(summary))
    if (line := cueing_line(spec.cueing.mode, summary)) is not None:
        print(line)
    if (warn := optimiser_warning(summary)) is not None:
        print(f"warning: {warn}", file=sys.stderr)
    if "impact" in summary:
        print(f"warning: {summary['impact']['sentence']}", file=sys.stderr)
    if (warn := cue_warning(summary)) is not None:
        print(f"warning: {warn}", file=sys.stderr)
    ws = result.washout.final_state
    if ws.exceed_velocity or ws.exceed_acceleration:
        print(f"washout: reference above Table II's velocity in {ws.exceed_velocity} and acceleration in {ws.exceed_acceleration} samples")
    print(f"wall time {wall:.2f} s (JSBSim and washout {jsbsim_s:.2f} s; {maneuver.duration_s / wall:.0f}x real time); log {path}")
    if live is not None and viewer is not None:
        viewer.load_log(path)
        print(f"the run is in the viewer at {viewer.url}; Ctrl-C to stop", flush=True)
        live.serve_forever()
    return 0


def _run_hardware(args: argparse.Namespace, spec: FlightSpec, controller: Controller[Any], config: Any, prepared: Any, path: Path) -> int:
    """Fly on the rig; exit 0 when the flight completed, 1 when it was stopped early, 2 when the
    rig refused the key."""
    from smp_flightsim.commands.keyfile import warn_unauthenticated
    from smp_flightsim.hardware.run import flight_on_rig_logged

    if config.key is None:
        warn_unauthenticated("the outer loop")
    m = spec.maneuver
    print(f"{m.name}: {m.aircraft}, {m.duration_s:g} s; {controller.name} on the rig at {config.rig_text} "
          f"(control {config.control_rate_hz:g} Hz); Ctrl-C stops it safely", flush=True)  # fmt: skip
    try:
        run, log, summary = flight_on_rig_logged(spec, controller, config, path, prepared=prepared)
    except OSError as exc:
        raise UserError(f"cannot write the log {path}: {exc}") from None
    return report_hardware(run, summary, path)


def report_hardware(run: Any, summary: dict[str, Any], path: Path) -> int:
    """Print a rig run's errors, loop timing, link counts and stop; 0 when it completed, 1 when
    it was stopped early, 2 when the rig refused the key (one line on stderr)."""
    if run.authentication_failed:
        print(f"error: {run.stop.reason}; log {path}", file=sys.stderr)
        return 2
    if run.table.shape[0]:
        print(render(summary))
    if (warn := cue_warning(summary)) is not None:
        print(f"warning: {warn}", file=sys.stderr)
    lp, st, ln = summary["loop"], summary["stop"], summary["link"]
    print(f"loop: {lp['periods']} periods, jitter p50 {lp['jitter_p50_ms']:.3f} ms, p99 {lp['jitter_p99_ms']:.3f} ms, "
          f"max {lp['jitter_max_ms']:.3f} ms, {lp['missed_deadlines']} missed deadlines"
          f"{'' if lp['realtime_priority'] else ' (no real-time priority: run as root or with CAP_SYS_NICE for SCHED_FIFO)'}")  # fmt: skip
    dropped = {k: v for k, v in ln.items() if k not in ("received", "accepted", "sent", "lost", "feedback_dropped", "handshake") and v}
    print(f"link: {ln.get('sent', 0)} commands sent, {ln.get('accepted', 0)} feedback packets accepted, {ln.get('lost', 0)} lost, "
          f"{ln['feedback_dropped']} dropped" + (f" ({', '.join(f'{k} {v}' for k, v in dropped.items())})" if dropped else ""))  # fmt: skip
    if run.approach_s:
        print(f"moved to the start pose first ({run.approach_s:.1f} s)")
    stopped = "confirmed by the rig" if st["confirmed_by_rig"] else "NOT confirmed by the rig"
    print(f"controlled stop: set-points at zero {st['ramp_s'] * 1e3:.0f} ms after the decision, drives disabled {stopped}")
    if st["reason"]:
        print(f"ABORTED at flight time {max(st['at_flight_time_s'], 0.0):.2f} s: {st['reason']}; log {path}", file=sys.stderr)
        return 1
    print(f"log {path}")
    return 0
