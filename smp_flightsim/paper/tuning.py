"""The one procedure that chooses the default DOB-SMC's gains and its estimator's jerk density.

**Training set**, disjoint from what the product is judged on: the scenarios in
`smp_flightsim/paper/scenarios/training/` (a hold, a yaw step with friction and more inertia, slip and
torque steps, sines on three axes, a fast yaw sine, translation, friction with less inertia;
none is a paper experiment or a flight), every one on the rig preset, with seeds
`TRAINING_SEEDS` (`paper --seeds` and `regress` use seeds from 0).

**Grid** (`GRID`): c1 (shared by position and orientation, as in Table III), c2 and k1 as
multiples of Table III's (position, orientation) values, and the estimator's jerk density
(`estimator.EstimatorParams`); p and rho_D stay (Table III's p, rho_D from Theorem 1's condition,
`gains.RHO_D_ALL_ATTITUDES`). Every candidate flies every training scenario with every seed.
c1 stops at 25 1/s: c1 tau <= 0.25 rad of phase at the sliding surface's bandwidth for the
zero-order hold's delay tau = 10 ms (half the 50 Hz period), leaving margin for delays the
simulation does not have. The winner (`gains.DOB_SMC_TUNED`, c1 12, c2 15 x, k1 27 x, jerk 0.01)
sits at the grid's top for c2 and k1; the cost there is flat (the best ten within 1.2 of about
-171), and larger gains were not tried: c2 = 15 x already makes the surface's poles complex for
c1 < 23 (c2 > c1^2 / 4 for the position), and k1 = 27 x Table III's is 108 N m per (rad/s)^p.

**Cost** (lower is better): the sum over (scenario, commanded axis) of ln(median RMSE) +
ln(median e_Max) + ln(worst e_Max) + ln(median torque chatter), so that a relative gain weighs the
same on every axis and scenario and the worst seed counts as much as the typical one; the chatter
(`metrics.torque_chatter`, the step-to-step change of the torque, felt in the cockpit as a buzz)
means that gains which double it must cut each of the three errors by a fifth (2^(1/3)) to pay
for it. Without it the cost keeps falling as gains grow (measured: c1 = 25 with 27 x Table III's
k1 won, with the same step and sine errors as Table III's gains, 0.028 deg, at four times the
chatter, 31 against 8 N m). A candidate is out if a limit acts while a run is judged (from its
scenario's metric_from_s): a step may saturate the drives at its start, as it does under every
gain, but not the hold after it, and a reference followed from t = 0 never. Without the step the
training set chose a weak reaching gain (k1 3 x) that recovers slowly after a saturated step
(measured on the paper's 30 deg friction and inertia steps: e_Max 0.32 deg against 0.034 with 9 x). The candidate of lowest cost is
`gains.DOB_SMC_TUNED`; `launch.py tune` runs the procedure again and says whether the shipped
default is still its winner; `--uncertainty NAME|FILE` runs it on another rig (an identified one:
docs/rig.md), the training scenarios' own steps and changes on top.
"""

from __future__ import annotations

import itertools
import math
from importlib import resources
from pathlib import Path

import numpy as np

from smp_flightsim.control.dob_smc import DobSmc
from smp_flightsim.control.estimator import EstimatorParams
from smp_flightsim.control.gains import DobSmcTuning
from smp_flightsim.model.rig import Rig
from smp_flightsim.paper.experiments import RunScore, run_seeds
from smp_flightsim.paper.scenario import Scenario, load_scenario

TRAINING_SEEDS = (100, 101, 102, 103, 104)
GRID: dict[str, tuple[float, ...]] = {
    "c1": (8.0, 12.0, 18.0, 25.0),
    "c2_scale": (2.5, 6.0, 15.0),
    "k1_scale": (3.0, 9.0, 27.0),
    "jerk_density": (0.001, 0.01, 0.1),
}


def controller(c: DobSmcTuning) -> DobSmc:
    """The DOB-SMC of one grid point, named after it."""
    name = f"dob-smc c1={c.c1:g} c2x{c.c2_scale:g} k1x{c.k1_scale:g} jerk={c.jerk_density:g}"
    return DobSmc(gains=c.gains(), estimator=EstimatorParams.from_models(jerk_density=c.jerk_density), name=name)


def grid(spec: dict[str, tuple[float, ...]] = GRID) -> list[DobSmcTuning]:
    """Every combination of `spec`'s values."""
    keys = ("c1", "c2_scale", "k1_scale", "jerk_density")
    return [DobSmcTuning(**dict(zip(keys, values))) for values in itertools.product(*(spec[k] for k in keys))]


def training_scenarios(rig: Rig | None = None) -> list[Scenario]:
    """The training set, on `rig` when given (each scenario's own steps and changes on top: `Scenario.on_rig`)."""
    folder = resources.files("smp_flightsim.paper.scenarios") / "training"
    found = [load_scenario(Path(str(folder / p.name))) for p in sorted(folder.iterdir(), key=lambda p: p.name) if p.name.endswith(".toml")]
    return found if rig is None else [s.on_rig(rig) for s in found]


def cost(scores: dict[str, list[RunScore]], scenarios: list[Scenario]) -> float:
    """The module docstring's cost of one candidate from its scores per scenario name (over seeds);
    infinite when a limit acted in any run's judged window (gains the rig cannot deliver)."""
    total = 0.0
    for s in scenarios:
        if any(r.limit_steps_judged for r in scores[s.name]):
            return math.inf
        for axis in s.commanded_axes:
            rmse = [r.errors[axis].rmse for r in scores[s.name]]
            emax = [r.errors[axis].emax for r in scores[s.name]]
            total += math.log(float(np.median(rmse))) + math.log(float(np.median(emax))) + math.log(max(emax))
        total += len(s.commanded_axes) * math.log(float(np.median([r.chatter_n_m for r in scores[s.name]])))
    return total


def tune(candidates: list[DobSmcTuning], seeds: tuple[int, ...] = TRAINING_SEEDS, jobs: int = 2, rig: Rig | None = None) -> list[tuple[float, DobSmcTuning]]:
    """(cost, candidate) for every candidate over the training set (on `rig` when given), best first."""
    scenarios = training_scenarios(rig)
    ctrls = {controller(c).name: c for c in candidates}
    results = run_seeds([(s, controller(c)) for s in scenarios for c in candidates], list(seeds), jobs)
    ranked = [(cost({s.name: results[(s.name, name)] for s in scenarios}, scenarios), cand) for name, cand in ctrls.items()]
    return sorted(ranked, key=lambda pair: pair[0])
