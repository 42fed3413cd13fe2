"""`launch.py simulate`: one scenario with one controller on the simulated plant, logged and summarised.

This is the end-to-end command until `fly` (JSBSim maneuvers) exists.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from pathlib import Path

from smp_flightsim.closedloop.logged import simulate_logged
from smp_flightsim.closedloop.loop import SimConfig
from smp_flightsim.closedloop.summary import render, run_summary
from smp_flightsim.closedloop.warmup import ensure_compiled
from smp_flightsim.commands.errors import UserError
from smp_flightsim.control.registry import make_controller
from smp_flightsim.model.plant import PlantParams
from smp_flightsim.model.uncertainty import preset
from smp_flightsim.paper.scenario import Scenario, builtin_scenarios, load_scenario
from smp_flightsim.runlog import default_log_path


@dataclass(frozen=True)
class SimulateArgs:
    scenario: str = "sine-roll"  # a built-in name or a TOML file
    controller: str = "dob-smc"
    uncertainty: str | None = None  # None: the scenario's
    duration_s: float | None = None  # None: the scenario's
    seed: int = 0
    plant_rate_hz: float = 1000.0
    control_rate_hz: float = 50.0
    log: Path | None = None
    runs_dir: Path = Path("runs")


def resolve_scenario(args: SimulateArgs) -> Scenario:
    builtins = builtin_scenarios()
    if args.scenario in builtins:
        scen = builtins[args.scenario]
    elif args.scenario.endswith(".toml"):
        scen = load_scenario(args.scenario)
    else:
        raise UserError(f"unknown scenario {args.scenario!r}; choose from {', '.join(builtins)} or give a .toml file")
    changes = {}
    if args.uncertainty is not None:
        changes["uncertainty"] = preset(args.uncertainty)
    if args.duration_s is not None:
        if not args.duration_s > scen.metric_from_s:
            raise UserError(f"--duration must exceed the scenario's metric window start ({scen.metric_from_s:g} s)")
        changes["duration_s"] = args.duration_s
    return dataclasses.replace(scen, **changes)


def run(args: SimulateArgs) -> int:
    try:
        scen = resolve_scenario(args)
        controller = make_controller(args.controller)
        plant = PlantParams(uncertainty=scen.uncertainty, plant_rate_hz=args.plant_rate_hz)
        config = SimConfig(scen.duration_s, args.control_rate_hz, args.seed)
        SimConfig.check_rates(plant.plant_rate_hz, config.control_rate_hz)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    ensure_compiled()
    path = args.log or default_log_path(args.runs_dir, f"{scen.name}-{controller.name}")
    meta = {"scenario": scen.name, "maneuver": None, "aircraft": None}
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
