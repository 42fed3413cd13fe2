"""`launch.py paper`: the paper's experiments with every controller, as tables, figures and JSON."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

from smp_flightsim.closedloop.flight import simulate_flights
from smp_flightsim.closedloop.warmup import ensure_compiled
from smp_flightsim.commands import options
from smp_flightsim.commands.errors import UserError
from smp_flightsim.control.dob_smc import DobSmc
from smp_flightsim.control.registry import PAPER_CONTROLLERS, make_controller
from smp_flightsim.files import write_atomic
from smp_flightsim.paper.experiments import run_pairs, run_seeds
from smp_flightsim.paper.figures import write_figures
from smp_flightsim.paper.report import flight_rows, ordering, render, render_seeds, report, seed_ordering, seed_rows

# the paper's claim, best < middle < worst, checked for each family of controllers
ORDERINGS = {"so3": ("dob-smc", "i-smc", "pid"), "euler": ("dob-smc-euler", "i-smc-euler", "pid-euler")}


HELP = "run the paper's experiments with every controller: Tables IV-V, robustness, effort, lag, T1, figures"
DESCRIPTION = ("Runs every scenario of the paper on the simulated plant under the rig preset with both families of controllers: "
               "on SO(3) (pid, i-smc, i-smc-encoder, dob-smc) and the paper's forms on ZYX Euler angles (pid-euler, i-smc-euler, "
               "i-smc-encoder-euler, dob-smc-euler, dob-smc-printed). JSON shape: {table_iv: {step|sine: {ctrl: {roll|pitch|yaw: {rmse_deg, emax_deg}}}}, "
               "table_v: {position: {ctrl: {x|y|z: {rmse_m, emax_m}}}, coupled_rotation: {...}}, robustness: {scenario: {ctrl: {roll: ...}}}, "
               "effort, lag_s, convergence_s, limit_steps, t1, ordering: {so3|euler: {scenario: {axis: {rmse, emax}}}}, "
               "and with --seeds N: seeds: {n, rows: {scenario: {ctrl: {axis: {rmse_median, rmse_worst, emax_median, emax_worst}}}}, ordering}}.")  # fmt: skip


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=Path, default=options.RUNS_DIR / "paper", metavar="DIR", help="figures and logs (default runs/paper)")
    p.add_argument("--json", dest="json_path", type=Path, default=None, metavar="FILE", help="write the results as JSON")
    options.jobs(p)
    p.add_argument("--scenarios", default=None, metavar="A,B",
                   help="only these scenarios or flights (comma-separated; default all, with the flights phugoid, dutch-roll, loop)")  # fmt: skip
    options.uncertainty(p, None, "the rig the suite flies on, each experiment's own steps and changes on top (default: each experiment's)")
    p.add_argument("--seeds", type=int, default=1, metavar="N",
                   help="also fly seeds 1..N-1 and report RMSE and e_Max as the median and the worst of the N seeds (default 1)")  # fmt: skip


def run(args: argparse.Namespace) -> int:
    """The suite with seed 0 (tables, figures, logs); with seeds > 1 also every pair with seeds
    1 .. seeds - 1, reported as the median and the worst seed (`paper.report.seed_rows`). The
    flights (`closedloop.flight.SUITE_FLIGHTS`, or those named among scenario_names) fly with seeds 0 .. seeds - 1."""
    out_dir, json_path, jobs, scenario_names, seeds = args.out, args.json_path, args.jobs, options.names(args.scenarios), args.seeds
    if jobs < 1:
        raise UserError("--jobs must be at least 1")
    if seeds < 1:
        raise UserError("--seeds must be at least 1")
    start = time.perf_counter()
    rig = options.rig_of(args.uncertainty) if args.uncertainty is not None else None
    flights, listed = options.suite_cases(scenario_names, rig)
    scenarios = {s.name: s for s in listed}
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
        logs = simulate_flights(flights, [make_controller(c) for c in PAPER_CONTROLLERS], jobs, tuple(range(seeds)))
        frows = flight_rows(logs)
        title = (f"Flights ({'rig preset' if rig is None else 'rig ' + rig.name}) over {seeds} seed(s) (0-{seeds - 1}): RMSE and e_Max as median/worst "
                 "(attitude: the angle to the reference, deg; x, y, z in m; dutch roll over its first 50 s)")  # fmt: skip
        rep["flights"] = _seed_section(frows, seeds, title, f" on the flights, median and worst of {seeds} seed(s)")
        runs += sum(len(v) for v in logs.values())
    figures = write_figures(results, out_dir)
    if json_path is not None:
        json_path.parent.mkdir(parents=True, exist_ok=True)
        write_atomic(json_path, json.dumps(rep, indent=2) + "\n")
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
