"""`launch.py tune`: the procedure that chose the default DOB-SMC's gains (`paper.tuning`), run again."""

from __future__ import annotations

import argparse
import math
import time

from smp_flightsim.closedloop.warmup import ensure_compiled
from smp_flightsim.commands import options
from smp_flightsim.commands.errors import UserError
from smp_flightsim.control.gains import DOB_SMC_TUNED
from smp_flightsim.paper import tuning

HELP = "run again the procedure that chose the default DOB-SMC's gains: a grid over the training scenarios (about 4 min)"
DESCRIPTION = ("Flies every point of paper.tuning.GRID on the training scenarios (smp_flightsim/paper/scenarios/training) with the "
               "training seeds, ranks them by the documented cost (errors and torque chatter; out if a limit acts while a run is judged) and says whether "
               "the shipped default (control/gains.py DOB_SMC_TUNED) is the winner.")  # fmt: skip


def add_arguments(p: argparse.ArgumentParser) -> None:
    options.jobs(p)
    p.add_argument("--top", type=int, default=10, metavar="N", help="show the best N (default 10)")
    p.add_argument("--seeds", type=int, default=5, metavar="N", help="use the first N training seeds (default all 5)")
    options.uncertainty(p, None, "the rig to tune on, the training scenarios' own steps and changes on top (default: theirs, the rig preset)")


def run(args: argparse.Namespace) -> int:
    """Rank the grid over the training set; say whether the shipped default is still the winner."""
    jobs, top, n_seeds = args.jobs, args.top, args.seeds
    if jobs < 1:
        raise UserError("--jobs must be at least 1")
    if top < 1:
        raise UserError("--top must be at least 1")
    if not 1 <= n_seeds <= len(tuning.TRAINING_SEEDS):
        raise UserError(f"--seeds must lie in 1..{len(tuning.TRAINING_SEEDS)}")
    seeds = tuning.TRAINING_SEEDS[:n_seeds]
    rig = options.rig_of(args.uncertainty) if args.uncertainty is not None else None
    candidates = tuning.grid()
    names = [s.name for s in tuning.training_scenarios(rig)]
    on = f" on the rig {rig.name}" + (f" ({rig.source})" if rig.source else "") if rig is not None else ""
    print(f"{len(candidates)} candidates x {len(names)} training scenarios x seeds {', '.join(map(str, seeds))}{on}: "
          f"{len(candidates) * len(names) * len(seeds)} runs", flush=True)  # fmt: skip
    ensure_compiled()
    start = time.perf_counter()
    ranked = tuning.tune(candidates, seeds, jobs, rig)
    print(f"\n{'rank':>4}  {'cost':>9}  {'c1':>5}  {'c2 x':>5}  {'k1 x':>5}  {'jerk':>6}")
    for i, (cost, c) in enumerate(ranked[:top], 1):
        mark = "  <- shipped" if c == DOB_SMC_TUNED else ""
        print(f"{i:4d}  {cost:9.3f}  {c.c1:5g}  {c.c2_scale:5g}  {c.k1_scale:5g}  {c.jerk_density:6g}{mark}")
    out = sum(1 for cost, _ in ranked if math.isinf(cost))
    print(f"({out} of {len(ranked)} candidates out: a limit acted while a run was judged)")
    rank = next((i for i, (_, c) in enumerate(ranked, 1) if c == DOB_SMC_TUNED), None)
    if rank == 1:
        print(f"\nthe shipped default {DOB_SMC_TUNED} is the winner")
    elif rank is None:
        print(f"\nthe shipped default {DOB_SMC_TUNED} is not a point of the grid")
    else:
        print(f"\nthe shipped default {DOB_SMC_TUNED} ranks {rank}; the winner is {ranked[0][1]} "
              f"(its cost {ranked[0][0]:.3f} against the default's {ranked[rank - 1][0]:.3f}; to fly it, set control/gains.py DOB_SMC_TUNED)")
    print(f"wall time {time.perf_counter() - start:.0f} s with {jobs} processes")
    return 0
