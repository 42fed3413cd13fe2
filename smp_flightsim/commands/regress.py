"""`launch.py regress`: e_Max of the regression suite against the committed baseline."""

from __future__ import annotations

import argparse
import math
from importlib import resources
from pathlib import Path
from typing import Any

from smp_flightsim.closedloop.flight import FlightSpec, simulate_flights
from smp_flightsim.closedloop.metrics import ALL_AXES, tracking_errors
from smp_flightsim.closedloop.warmup import ensure_compiled
from smp_flightsim.commands import options
from smp_flightsim.commands.errors import UserError
from smp_flightsim.control.interface import Controller
from smp_flightsim.control.registry import PAPER_CONTROLLERS, make_controller
from smp_flightsim.model.rig import Rig
from smp_flightsim.paper.experiments import run_seeds
from smp_flightsim.paper.regress import (
    SEEDS,
    BaselineError,
    Table,
    cell,
    compare,
    read_baseline,
    render,
    rig_identity,
    save_baseline,
)
from smp_flightsim.paper.scenario import Scenario

HELP = "e_Max of the regression suite against the committed baseline (exit 0 ok, 1 regressed, 2 bad input)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--baseline", type=Path, default=None, metavar="FILE", help="baseline JSON (default: the committed one)")
    p.add_argument("--update-baseline", action="store_true", help="rewrite the baseline with the values measured now")
    p.add_argument("--tolerance", type=float, default=0.10, metavar="FRAC", help="allowed relative increase (default 0.10)")
    p.add_argument("--scenarios", default=None, metavar="A,B", help="only these scenarios or flights (comma-separated; flights: phugoid, dutch-roll, loop)")
    options.uncertainty(p, "rig", "the rig the suite flies on (default rig; a baseline judges only runs on the rig it was measured on)")
    options.jobs(p)


def run(args: argparse.Namespace) -> int:
    rig = options.rig_of(args.uncertainty)
    return check(args.baseline, args.update_baseline, args.tolerance, options.names(args.scenarios), jobs=args.jobs, rig=rig)


def default_baseline() -> Path:
    return Path(str(resources.files("smp_flightsim.paper.baselines") / "regress.json"))


def measure(scenarios: list[Scenario], flights: list[FlightSpec], controllers: list[Controller[Any]], jobs: int) -> Table:
    """e_Max per axis as its median and spread over `regress.SEEDS`: scenarios over their metric
    windows, flights over the whole flight."""
    table: Table = {}
    for (scen, ctrl), scores in run_seeds([(s, c) for s in scenarios for c in controllers], list(SEEDS), jobs).items():
        table.setdefault(scen, {})[ctrl] = {a: cell([s.errors[a].emax for s in scores]) for a in ALL_AXES}
    for (name, ctrl), logs in simulate_flights(flights, controllers, jobs, SEEDS).items():
        errors = [tracking_errors(log) for log in logs]
        table.setdefault(name, {})[ctrl] = {a: cell([e[a].emax for e in errors]) for a in ALL_AXES}
    return table


def check(
    baseline: Path | None,
    update: bool,
    tolerance: float,
    scenario_names: list[str] | None = None,
    controllers: list[Controller[Any]] | None = None,
    jobs: int = 2,
    rig: Rig | None = None,
) -> int:
    """Exit status: 0 all within tolerance, 1 any regressed (or missing from the baseline)."""
    if not (math.isfinite(tolerance) and 0 <= tolerance < 10):
        raise UserError(f"--tolerance must be a fraction in [0, 10), got {tolerance}")
    if jobs < 1:
        raise UserError("--jobs must be at least 1")
    path = baseline or default_baseline()
    identity = rig_identity(rig) if rig is not None else "rig"
    if path == default_baseline() and update and identity != "rig":
        raise UserError(f"the committed baseline is the rig preset's: give --baseline FILE for the rig {identity}")
    old: Table = {}
    if not update or path.exists():
        try:
            old, measured_on = read_baseline(path)
        except BaselineError as exc:
            if not update:
                raise UserError(str(exc)) from None
            measured_on = identity
        if measured_on != identity:
            raise UserError(f"{path} was measured on the rig {measured_on}, this run flies {identity}: "
                            f"give the baseline of this rig (make one: --update-baseline --baseline FILE --uncertainty ...)")  # fmt: skip
    flights, scenarios = options.suite_cases(scenario_names, rig if identity != "rig" else None)
    ensure_compiled()
    now = measure(scenarios, flights, controllers or [make_controller(c) for c in PAPER_CONTROLLERS], jobs)
    if update:
        merged = {**old}
        for scen, ctrls in now.items():
            merged[scen] = {**merged.get(scen, {}), **ctrls}
        save_baseline(path, merged, identity)
        print(f"baseline {path} updated: {sum(len(c) for c in now.values())} scenario x controller entries")
        return 0
    rows = compare(old, now, tolerance)
    print(render(rows))
    failed = [r for r in rows if r.failed]
    print(f"\n{len(rows)} checks (the median over seeds {', '.join(map(str, SEEDS))}), {len(failed)} failed (band: the baseline's seed spread, "
          f"plus {tolerance:.0%} of its median, plus floors of 0.01 deg / 0.1 mm); baseline {path}, rig {identity}")
    return 1 if failed else 0
