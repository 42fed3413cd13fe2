"""`launch.py simulate`: one scenario with one controller on the simulated plant (or, with --plant
hardware, on the rig over its link), logged and summarised."""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path
from typing import Any

import numpy as np

from smp_flightsim.closedloop.logged import simulate_logged
from smp_flightsim.closedloop.loop import SimConfig
from smp_flightsim.closedloop.reference import sample
from smp_flightsim.closedloop.summary import render, run_summary
from smp_flightsim.closedloop.warmup import ensure_compiled
from smp_flightsim.commands import options
from smp_flightsim.commands.errors import UserError
from smp_flightsim.control.registry import make_controller
from smp_flightsim.model.params import MechanicalParams
from smp_flightsim.model.plant import PlantParams, neutral_pose
from smp_flightsim.paper.scenario import Scenario, builtin_scenario_names, builtin_scenarios, excitation_scenarios, load_scenario
from smp_flightsim.runlog import default_log_path

HELP = "fly one of the paper's scenarios (or a scenario file) on the simulated plant, or on the rig, and log it"
DEFAULT_SCENARIO = "sine-roll"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", default=DEFAULT_SCENARIO, metavar="NAME|FILE",
                   help=f"{', '.join(builtin_scenario_names())}, identification (the excitation for `identify`) or a .toml file "
                        f"(default {DEFAULT_SCENARIO})")  # fmt: skip
    options.controller(p)
    options.uncertainty(p, None, "the plant the scenario's own steps and changes apply to (default: the scenario's, mostly rig)")
    options.duration(p, "simulated seconds (default: the scenario's)")
    options.seed(p)
    p.add_argument("--plant-rate", dest="plant_rate_hz", type=float, default=1000.0, metavar="HZ")
    p.add_argument("--control-rate", dest="control_rate_hz", type=float, default=50.0, metavar="HZ")
    options.log(p, "run log CSV (default runs/<scenario>-<controller>-<time>.csv)")
    options.rig_link(p, "sim: the simulated plant; hardware: the rig over UDP (docs/hardware-protocol.md), in real time",
                     "the rig's address, with --plant hardware (e.g. an emulate-hardware on 127.0.0.1:9870)",
                     "with --plant hardware: fly over the unauthenticated link (any process that can reach it could command the rig)")  # fmt: skip


def resolve_scenario(args: argparse.Namespace) -> Scenario:
    builtins = builtin_scenarios() | excitation_scenarios()
    if args.scenario in builtins:
        scen = builtins[args.scenario]
    elif args.scenario.endswith(".toml"):
        scen = load_scenario(args.scenario)
    else:
        raise UserError(f"unknown scenario {args.scenario!r}; choose from {', '.join(builtins)} or give a .toml file")
    changes: dict[str, Any] = {}
    if args.uncertainty is not None:
        scen = scen.on_rig(options.rig_of(args.uncertainty))
    if args.duration_s is not None:
        if not args.duration_s > scen.metric_from_s:
            raise UserError(f"--duration must exceed the scenario's metric window start ({scen.metric_from_s:g} s)")
        changes["duration_s"] = args.duration_s
    return dataclasses.replace(scen, **changes)


def run(args: argparse.Namespace) -> int:
    from smp_flightsim.commands.fly import hardware_config

    hardware = hardware_config(args.plant, args.hardware, None, args.key_file, args.insecure_no_key)
    if hardware is not None and args.uncertainty is not None:
        raise UserError("--uncertainty sets the simulated plant; with --plant hardware the rig is the plant (drop --uncertainty)")
    if hardware is not None and abs(hardware.control_rate_hz - args.control_rate_hz) > 1e-9:
        raise UserError(f"--control-rate must be the link's {hardware.control_rate_hz:g} Hz with --plant hardware")
    try:
        scen = resolve_scenario(args)
        controller = make_controller(args.controller)
        plant = PlantParams(uncertainty=scen.uncertainty, sensors=scen.sensors, plant_rate_hz=args.plant_rate_hz)
        config = SimConfig(scen.duration_s, args.control_rate_hz, args.seed)
        SimConfig.check_rates(plant.plant_rate_hz, config.control_rate_hz)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    ensure_compiled()
    path = args.log or default_log_path(options.RUNS_DIR, f"{scen.name}-{controller.name}")
    meta = {"scenario": scen.name, "maneuver": None, "aircraft": None}
    if hardware is not None:
        return _run_hardware(scen, controller, hardware, path, meta, config)
    start = time.perf_counter()
    try:
        summary = simulate_logged(controller, scen.reference, plant, config, scen.initial, path, meta, lambda log: run_summary(log, scen.metric_from_s)).summary
    except OSError as exc:
        raise UserError(f"cannot write the log {path}: {exc}") from None
    wall = time.perf_counter() - start
    print(f"{scen.name}: {controller.name} on the simulated plant, uncertainty '{scen.uncertainty.name}', {config.duration_s:g} s")
    print(render(summary))
    print(f"wall time {wall:.2f} s ({config.duration_s / wall:.0f}x real time); log {path}")
    return 0


def _run_hardware(scen: Scenario, controller: Any, hardware: Any, path: Path, meta: dict[str, Any], config: SimConfig) -> int:
    """The scenario's reference on the rig in real time (`hardware.run.run_on_rig_logged`; the rig
    first moves to its start); exit codes as `fly --plant hardware`'s."""
    from smp_flightsim.commands.fly import report_hardware
    from smp_flightsim.commands.keyfile import warn_unauthenticated
    from smp_flightsim.hardware.run import run_on_rig_logged

    if hardware.key is None:
        warn_unauthenticated("the outer loop")
    t = np.arange(round(config.duration_s * config.control_rate_hz)) / config.control_rate_hz
    reference = sample(scen.reference, t, neutral_pose(MechanicalParams()))
    print(f"{scen.name}: {controller.name} on the rig at {hardware.rig_text}, {config.duration_s:g} s (control {config.control_rate_hz:g} Hz); "
          "Ctrl-C stops it safely", flush=True)  # fmt: skip
    try:
        run, _, summary = run_on_rig_logged(controller, reference, hardware, path, meta)
    except OSError as exc:
        raise UserError(f"cannot write the log {path}: {exc}") from None
    return report_hardware(run, summary, path)

