"""`launch.py live`: follow a running simulator's net-FDM telemetry in real time on the simulated
plant (or fly JSBSim here from the browser with `--pilot`), logging the run as it goes."""

from __future__ import annotations

import argparse
import contextlib
import math
import signal
import sys
import time
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from cueing.rotation import FeasibilityParams
from cueing.washout import WashoutParams
from smp_flightsim.closedloop.logged import record
from smp_flightsim.closedloop.loop import run_metadata
from smp_flightsim.closedloop.platform import smp_platform
from smp_flightsim.closedloop.summary import render, summarise
from smp_flightsim.closedloop.warmup import ensure_compiled
from smp_flightsim.commands import options
from smp_flightsim.commands.errors import UserError
from smp_flightsim.control.registry import make_controller
from smp_flightsim.live.cueing import LiveCueing, LiveParams
from smp_flightsim.live.run import LiveFeed, LiveResult, TelemetryCsv, percentiles_ms, run_live, warm_up
from smp_flightsim.live.telemetry import UdpTelemetry
from smp_flightsim.model.plant import PlantParams
from smp_flightsim.realtime.clock import RealtimeClock
from smp_flightsim.realtime.log_thread import LogThread
from smp_flightsim.runlog import RunLog, default_log_path

CONTROL_RATE_HZ = 50.0


HELP = "follow a running simulator's net-FDM telemetry (JSBSim, FlightGear) in real time, or fly JSBSim here from the browser (--pilot)"
DESCRIPTION = ("Listens on UDP for FlightGear net-FDM packets (version 24, 408 bytes; JSBSim: <output type=\"FLIGHTGEAR\" protocol=\"UDP\" "
               "port=\"PORT\" rate=\"60\"/>) at 20 to 240 Hz; washout and rotation stage on the stream, the controller at 50 Hz on the simulated "
               "plant paced to the wall clock or on the rig. Bad packets are dropped and counted; when telemetry stops the platform holds, then parks; it "
               "resumes with a ramp. Ctrl-C or SIGTERM parks the platform and closes the log as complete.")  # fmt: skip


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--listen", default="127.0.0.1:5500", metavar="HOST:PORT", help="UDP address to listen on (default 127.0.0.1:5500; port 0: any free one, printed)")
    options.controller(p)
    options.rig_link(p, "sim: the simulated plant paced to the wall clock; hardware: the rig over UDP", "the rig's address, with --plant hardware",
                     "with --plant hardware: the unauthenticated link")  # fmt: skip
    options.uncertainty(p, help="the simulated plant's uncertainty (default rig)")
    options.seed(p)
    options.log(p, "run log CSV (default runs/live-<controller>-<time>.csv)")
    options.duration(p, "park and end after S seconds (default: until Ctrl-C)")
    options.view_switch(p, "watch the platform live in the browser", "no viewer (the default, as for fly)")
    options.cueing(p)
    p.add_argument("--pilot", action="store_true", help="run JSBSim here in real time, flown from the viewer's Pilot controls (opens the viewer)")
    p.add_argument("--aircraft", default="c172x", metavar="NAME", help="with --pilot: any aircraft shipped with JSBSim (default c172x)")
    options.viewer(p, "viewer address (default 127.0.0.1)")
    p.add_argument("--runs", dest="runs_dir", type=Path, default=options.RUNS_DIR, metavar="DIR",
                   help="the viewer's runs folder and where logs go by default (default runs/)")  # fmt: skip


def telemetry_path(log: Path) -> Path:
    """Where a live run's accepted packets are kept: LOG's name with .telemetry.csv."""
    return log.with_name(log.stem + ".telemetry.csv")


class _Signals:
    """SIGINT / SIGTERM: the first parks the platform (before the flight has begun, e.g. during the
    rig's connect and approach, it stops the run), a second stops it at once."""

    def __init__(self, flying: Callable[[], bool]) -> None:
        self.got: list[str] = []
        self.flying = flying
        self._previous = {s: signal.signal(s, self._on) for s in (signal.SIGINT, signal.SIGTERM)}

    def _on(self, signum: int, _frame: Any) -> None:
        self.got.append(f"interrupted by {signal.Signals(signum).name}")

    def park(self, _t: float) -> str | None:
        return self.got[0] if self.got else None

    def now(self) -> str | None:
        if len(self.got) > 1:
            return f"{self.got[1]} while parking: stopped where it was"
        return f"{self.got[0]} before the flight began" if self.got and not self.flying() else None

    def restore(self) -> None:
        for s, h in self._previous.items():
            signal.signal(s, h)


class _Rows:
    """What is done with each flown row off the real-time thread (`LogThread`): the log (on the
    simulated plant; the rig's loop writes its own), the viewer, and the supervisor's mode changes
    printed as they happen (the cueing's notes on stderr)."""

    def __init__(self, cueing: LiveCueing, viewer: Any | None, write: Callable[[np.ndarray], None] | None) -> None:
        self.cueing, self.viewer, self.write, self.shown, self.noted = cueing, viewer, write, 0, 0

    def __call__(self, row: np.ndarray) -> None:
        if self.write is not None:
            self.write(row)
        if self.viewer is not None:
            self.viewer.append_row(row)
        while self.shown < len(self.cueing.events):
            e = self.cueing.events[self.shown]
            print(f"t = {e.t_s:7.2f} s  {e.mode.name.lower():<8}  {e.reason}", flush=True)
            self.shown += 1
        while self.noted < len(self.cueing.notes):
            n = self.cueing.notes[self.noted]
            print(f"t = {n.t_s:7.2f} s  warning: {n.text}", file=sys.stderr, flush=True)
            self.noted += 1


def run(args: argparse.Namespace) -> int:
    from smp_flightsim.commands.fly import hardware_config
    from smp_flightsim.hardware.endpoint import parse_address

    try:
        listen = parse_address(args.listen, any_port=True)
    except ValueError as exc:
        raise UserError(f"--listen: {exc}") from None
    try:
        controller = make_controller(args.controller)
        rig = options.rig_of(args.uncertainty)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    if args.duration_s is not None and not (args.duration_s > 0 and math.isfinite(args.duration_s)):
        raise UserError("--duration must be a positive number of seconds")
    hardware = hardware_config(args.plant, args.hardware, "--pilot" if args.pilot else "--view" if args.view else None, args.key_file,
                               args.insecure_no_key)  # fmt: skip
    if getattr(controller, "euler_form", False):
        why = (f"{controller.name} is one of the paper's forms on ZYX Euler angles, singular at pitch +/-90 deg, and a live flight may "
               "pass there (the SO(3) controllers are not: dob-smc)")  # fmt: skip
        if hardware is not None:
            raise UserError(f"refused: {why}; on the rig that would turn the cockpit over")
        print(f"warning: {why}", file=sys.stderr)
    plant = PlantParams(uncertainty=rig.uncertainty, sensors=rig.sensors)
    mode = options.cueing_of(args)
    cueing_args = (1.0 / CONTROL_RATE_HZ, WashoutParams(), smp_platform(), LiveParams(), FeasibilityParams(), mode)
    ensure_compiled()
    warm_up(make_controller(args.controller), plant, LiveCueing(*cueing_args))
    path = args.log or default_log_path(args.runs_dir, f"live-{'pilot-' + args.aircraft + '-' if args.pilot else ''}{controller.name}")
    with contextlib.ExitStack() as cleanup:
        try:
            telemetry = UdpTelemetry(listen)
        except OSError as exc:
            raise UserError(f"cannot listen on {args.listen}: {exc.strerror or exc}") from None
        cleanup.callback(telemetry.close)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            packets = TelemetryCsv(telemetry_path(path))
        except OSError as exc:
            raise UserError(f"cannot write {telemetry_path(path)}: {exc.strerror or exc}") from None
        cleanup.callback(packets.close)
        meta = {"scenario": None, "maneuver": "live", "aircraft": args.aircraft if args.pilot else None,
                "live": {"listen": f"{telemetry.address[0]}:{telemetry.address[1]}", "pilot": args.pilot, "params": asdict(LiveParams()),
                         "telemetry_csv": telemetry_path(path).name}, "cueing": mode.as_dict()}  # fmt: skip
        viewer = None
        if args.view or args.pilot:
            from smp_flightsim.viewer.live import start_viewer

            viewer = start_viewer(args.host, args.port, args.runs_dir)
            cleanup.callback(viewer.stop)
            viewer.begin_live(f"live ({controller.name})")
            if args.pilot:
                cleanup.callback(_start_pilot(viewer, args.aircraft, telemetry.address).stop)
        planner = None
        if mode.mode == "perceptual":
            from smp_flightsim.live.planner import WorkerPlanner

            planner = WorkerPlanner(mode.perceptual)
            cleanup.callback(planner.close)
        cueing = LiveCueing(*cueing_args, planner=planner)
        target = f"the rig at {hardware.rig_text}" if hardware else "the simulated plant"
        print(f"live: listening for net-FDM (version 24) on UDP {meta['live']['listen']}; {controller.name} on {target}"
              f"{'' if hardware else f', uncertainty {rig.name!r}'}; Ctrl-C parks the platform and ends the run "
              "(a second Ctrl-C stops at once)", flush=True)  # fmt: skip
        packet_rows = LogThread(packets.write, name="telemetry-csv")
        cleanup.callback(packet_rows.close)
        fly = _live_on_rig if hardware else _live_on_plant
        return fly(args, controller, telemetry, cueing, plant, hardware, path, meta, viewer, packet_rows.put)
    raise AssertionError("unreachable")


def _should_stop(args: argparse.Namespace, signals: _Signals) -> Callable[[float], str | None]:
    d = args.duration_s
    return lambda t: signals.park(t) or ("the --duration elapsed" if d is not None and t >= d else None)


def _live_summary(cueing: LiveCueing, telemetry: UdpTelemetry, feed: LiveFeed, ended: str) -> dict[str, Any]:
    """The live part of the summary; `clock_zero_monotonic_ns`: period 0 on the monotonic clock
    (row times are seconds after it)."""
    return {"live": {"events": [e.as_dict() for e in cueing.events], "cueing_notes": [n.as_dict() for n in cueing.notes], "telemetry": telemetry.counts(),
                     "input_to_command_ms": percentiles_ms(np.asarray(feed.latency_ms)), "clock_zero_monotonic_ns": feed.t0_ns,
                     "ended": ended}}  # fmt: skip


def _print_live(summary: dict[str, Any]) -> None:
    live = summary["live"]
    tel, lat = live["telemetry"], live["input_to_command_ms"]
    dropped = {k: v for k, v in tel.items() if k not in ("accepted", "sender_changes", "jumps") and v}
    print(f"telemetry: {tel['accepted']} packets used, {sum(dropped.values())} dropped"
          + (f" ({', '.join(f'{k} {v}' for k, v in dropped.items())})" if dropped else "")
          + (f"; the sender changed {tel['sender_changes']} times (after a park)" if tel["sender_changes"] else "")
          + (f"; the aircraft jumped back {tel['jumps']} times (a reset or trim: followed)" if tel["jumps"] else ""))  # fmt: skip
    if lat["n"]:
        print(f"packet arrival -> command: p50 {lat['p50']:.1f} ms, p99 {lat['p99']:.1f} ms, max {lat['max']:.1f} ms")


def _live_on_plant(args: argparse.Namespace, controller: Any, telemetry: UdpTelemetry, cueing: LiveCueing, plant: PlantParams, _hw: Any, path: Path,
             meta: dict[str, Any], viewer: Any | None, on_packet: Callable[[np.ndarray], None]) -> int:  # fmt: skip
    """On the simulated plant: exit 0 when it ended parked, 1 when a second signal stopped it where it was."""
    meta = run_metadata(controller, plant, CONTROL_RATE_HZ, args.seed, None) | meta
    results: list[LiveResult] = []
    start = time.perf_counter()
    signals = _Signals(lambda: True)

    def fly(write: Callable[[np.ndarray], None]) -> RunLog:
        rows = LogThread(_Rows(cueing, viewer, write))
        try:
            results.append(run_live(controller, telemetry, cueing, plant, RealtimeClock(round(1e9 / CONTROL_RATE_HZ)), args.seed, rows.put,
                                    _should_stop(args, signals), signals.now, on_packet))  # fmt: skip
        finally:
            rows.close()
        return results[0].log

    def summarise_live(log: RunLog) -> dict[str, Any]:
        r = results[0]
        return (summarise(log) if log.rows else {}) | {"limit_counts": log.meta["limit_counts"], "loop": _finite(r.loop)} | _live_summary(
            cueing, telemetry, r.feed, r.stop_reason)  # fmt: skip

    try:
        summary = record(path, meta, fly, summarise_live, lambda log: ("complete" if cueing.finished else "aborted", results[0].stop_reason)).summary
    except OSError as exc:
        raise UserError(f"cannot write the log {path}: {exc}") from None
    except FloatingPointError as exc:
        raise UserError(f"the live run failed: {exc}; log {path}") from None
    finally:
        signals.restore()
    result, parked = results[0], cueing.finished
    if result.log.rows and result.telemetry["accepted"]:
        print(render(summary))
    _print_live(summary)
    lp = result.loop
    print(f"loop: {lp['periods']} periods, {lp['missed_deadlines']} missed deadlines (each flown late, none skipped); "
          f"{result.log.rows / CONTROL_RATE_HZ:.1f} s flown in {time.perf_counter() - start:.1f} s; ended: {result.stop_reason}")  # fmt: skip
    print(f"log {path} (telemetry {telemetry_path(path)})")
    return 0 if parked else 1


def _live_on_rig(args: argparse.Namespace, controller: Any, telemetry: UdpTelemetry, cueing: LiveCueing, _plant: PlantParams, config: Any, path: Path,
                  meta: dict[str, Any], _viewer: Any | None, on_packet: Callable[[np.ndarray], None]) -> int:  # fmt: skip
    """On the rig: `commands.fly.report_hardware`'s exit status."""
    from smp_flightsim.commands.fly import report_hardware
    from smp_flightsim.commands.keyfile import warn_unauthenticated
    from smp_flightsim.hardware.run import run_on_rig_logged

    if config.key is None:
        warn_unauthenticated("the outer loop")
    started: list[bool] = []
    signals = _Signals(lambda: bool(started))
    feed = LiveFeed(cueing, telemetry, time.monotonic_ns, _should_stop(args, signals), on_packet)
    rows = LogThread(_Rows(cueing, None, None), name="live-events")

    def on_row(row: np.ndarray) -> None:
        if not started:
            started.append(True)
        rows.put(row)

    ended = lambda: cueing.park_requested or "the rig's loop stopped"  # noqa: E731
    try:
        run, _, summary = run_on_rig_logged(controller, feed, config, path, meta, on_row, stop_requests=signals.now,
                                               more_summary=lambda: _live_summary(cueing, telemetry, feed, ended()))  # fmt: skip
    except OSError as exc:
        raise UserError(f"cannot write the log {path}: {exc}") from None
    finally:
        signals.restore()
        rows.close()
    _print_live(summary)
    print(f"telemetry {telemetry_path(path)}")
    return report_hardware(run, summary, path)


def _finite(d: dict[str, Any]) -> dict[str, Any]:
    """NaN and infinities as None (the sidecar is strict JSON)."""
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in d.items()}


def _start_pilot(viewer: Any, aircraft: str, address: tuple[str, int]) -> Any:
    """JSBSim flown from the viewer's Pilot panel, its samples sent to `address`; UserError (one line)
    for an unknown aircraft or one that does not trim."""
    from smp_flightsim.live.pilot import Pilot
    from smp_flightsim.live.pilot_loop import PilotThread
    from smp_flightsim.viewer.pilot_panel import add_pilot_panel

    try:
        pilot = Pilot(aircraft)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    panel = add_pilot_panel(viewer.server.gui, pilot.set_controls, pilot.trim, pilot.reset, pilot.controls)
    panel.set_status(f"flying the **{aircraft}**: move the stick; Trim levels it where it is, Reset starts again")
    return PilotThread(pilot, address, panel.set_status)
