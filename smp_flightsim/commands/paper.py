"""`launch.py paper`: the paper's experiments with every controller, as tables, figures and JSON."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

from aircraft.maneuver import resolve
from smp_flightsim.closedloop.flight import SUITE_FLIGHTS as FLIGHTS
from smp_flightsim.closedloop.flight import FlightSpec, simulate_flights
from smp_flightsim.closedloop.warmup import ensure_compiled
from smp_flightsim.commands.errors import UserError
from smp_flightsim.control.dob_smc import DobSmc
from smp_flightsim.control.registry import PAPER_CONTROLLERS, make_controller
from smp_flightsim.paper.experiments import run_pairs, run_seeds
from smp_flightsim.paper.figures import write_figures
from smp_flightsim.paper.report import flight_rows, ordering, render, render_seeds, report, seed_ordering, seed_rows
from smp_flightsim.paper.scenario import suite

# the paper's claim, best < middle < worst, checked for each family of controllers
ORDERINGS = {"so3": ("dob-smc", "i-smc", "pid"), "euler": ("dob-smc-euler", "i-smc-euler", "pid-euler")}


def run(out_dir: Path, json_path: Path | None, jobs: int, scenario_names: list[str] | None = None, seeds: int = 1) -> int:
    """The suite with seed 0 (tables, figures, logs); with seeds > 1 also every pair with seeds
    1 .. seeds - 1, reported as the median and the worst seed (`paper_report.seed_rows`). The
    flights (`FLIGHTS`, or those named among scenario_names) fly with seeds 0 .. seeds - 1."""
    if jobs < 1:
        raise UserError("--jobs must be at least 1")
    if seeds < 1:
        raise UserError("--seeds must be at least 1")
    start = time.perf_counter()
    flights = list(FLIGHTS) if scenario_names is None else [n for n in scenario_names if n in FLIGHTS]
    scenarios = {s.name: s for s in suite(None if scenario_names is None else [n for n in scenario_names if n not in FLIGHTS])}
    pairs = [(s, make_controller(c)) for s in scenarios.values() for c in PAPER_CONTROLLERS]
    if "step-roll" in scenarios:
        # Theorem 1's reaching phase only exists when the integral does not start at sigma(0) = 0.
        pairs.append((scenarios["step-roll"], DobSmc(init_sigma_zero=False, name="dob-smc-no-init")))
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"cannot create {out_dir}: {exc.strerror}") from None
    ensure_compiled()
    results = run_pairs(pairs, jobs, log_dir=out_dir / "logs")
    runs = len(pairs) * seeds
    rep = report(results)
    rep["ordering"] = {family: ordering(results, *names) for family, names in ORDERINGS.items()}
    print(render(rep))
    for family, names in ORDERINGS.items():
        print()
        print(render_ordering(rep["ordering"][family], " < ".join(names)))
    if seeds > 1:
        more = run_seeds(pairs, list(range(1, seeds)), jobs)
        rows = seed_rows({key: [score] + more[key] for key, (score, _) in results.items()})
        rep["seeds"] = _seed_section(rows, seeds, None, f", median and worst of {seeds} seeds")
    if flights:
        logs = simulate_flights([FlightSpec(resolve(f)) for f in flights], [make_controller(c) for c in PAPER_CONTROLLERS], jobs, tuple(range(seeds)))
        frows = flight_rows(logs)
        title = (f"Flights (rig preset) over {seeds} seed(s) (0-{seeds - 1}): RMSE and e_Max as median/worst "
                 "(attitude: the angle to the reference, deg; x, y, z in m; dutch roll over its first 50 s)")  # fmt: skip
        rep["flights"] = _seed_section(frows, seeds, title, f" on the flights, median and worst of {seeds} seed(s)")
        runs += sum(len(v) for v in logs.values())
    figures = write_figures(results, out_dir)
    if json_path is not None:
        json_path.parent.mkdir(parents=True, exist_ok=True)
        json_path.write_text(json.dumps(rep, indent=2) + "\n")
    wall = time.perf_counter() - start
    print(f"\n{runs} runs, wall time {wall:.1f} s with {jobs} processes; figures: {', '.join(p.name for p in figures)} in {out_dir}")
    print(f"logs in {out_dir / 'logs'}" + (f"; JSON {json_path}" if json_path else ""))
    return 0


def _seed_section(rows: dict[str, Any], seeds: int, title: str | None, suffix: str) -> dict[str, Any]:
    """Print seed rows and the ordering check of each family on them; the report's section."""
    section = {"n": seeds, "rows": rows, "ordering": {family: seed_ordering(rows, *names) for family, names in ORDERINGS.items()}}
    print()
    print(render_seeds(rows, seeds, title))
    for family, names in ORDERINGS.items():
        print()
        print(render_ordering(section["ordering"][family], " < ".join(names) + suffix))
    return section


def render_ordering(order: dict[str, dict[str, dict[str, bool]]], names: str) -> str:
    lines = [f"Expected ordering {names} (RMSE and e_Max) on the commanded axes:"]
    for scen, axes in order.items():
        for axis, ok in axes.items():
            verdict = "holds" if all(ok.values()) else "FAILS (" + ", ".join(k for k, v in ok.items() if not v) + ")"
            lines.append(f"  {scen:17} {axis:5} {verdict}")
    return "\n".join(lines)
