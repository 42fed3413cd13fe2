"""Running scenarios with controllers and scoring them: shared by `paper`, `regress` and tests."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from smp_flightsim.closedloop.logged import simulate_logged
from smp_flightsim.closedloop.loop import SimConfig, simulate
from smp_flightsim.closedloop.metrics import (
    AxisError,
    Effort,
    control_effort,
    convergence_time,
    lag_s,
    torque_chatter,
    tracking_errors,
)
from smp_flightsim.control.interface import Controller
from smp_flightsim.control.registry import make_controller
from smp_flightsim.model.plant import PlantParams
from smp_flightsim.paper.scenario import Scenario
from smp_flightsim.pool import parallel_map
from smp_flightsim.runlog import RunLog

CONVERGENCE_BAND = {"x": 5e-3, "y": 5e-3, "z": 5e-3, "roll": 0.5, "pitch": 0.5, "yaw": 0.5}  # m, deg


@dataclass(frozen=True)
class RunScore:
    """The metrics of one scenario x controller run."""

    scenario: str
    controller: str
    errors: dict[str, AxisError]  # over t >= metric_from_s
    effort: Effort  # split at metric_from_s (or 10 s when the window starts at 0)
    convergence_s: dict[str, float | None]  # commanded axes
    lag_s: dict[str, float | None]  # commanded axes (None for a hold)
    limit_steps: int  # plant steps during which a limit acted, over the whole run
    limit_steps_judged: int  # control steps with a limit flag over t >= metric_from_s
    chatter_n_m: float  # `metrics.torque_chatter` over t >= metric_from_s


@dataclass(frozen=True)
class RunSpec:
    scenario: Scenario
    controller: Controller[Any]
    seed: int = 0
    control_rate_hz: float = 50.0
    plant_rate_hz: float = 1000.0
    log_dir: Path | None = None


def slug(text: str) -> str:
    """text with every run of characters other than letters, digits, '_', '.' and '-' made one '-' (for file names)."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "-", text)


def run_scenario(spec: RunSpec) -> RunLog:
    """Fly one scenario with one controller on the simulated plant (logged if log_dir is set)."""
    s = spec.scenario
    plant = PlantParams(uncertainty=s.uncertainty, sensors=s.sensors, plant_rate_hz=spec.plant_rate_hz)
    config = SimConfig(s.duration_s, spec.control_rate_hz, spec.seed)
    if spec.log_dir is None:
        return simulate(spec.controller, s.reference, plant, config, s.initial)
    path = spec.log_dir / f"{slug(s.name)}-{slug(spec.controller.name)}.csv"
    meta = {"scenario": s.name, "maneuver": None, "aircraft": None}
    return simulate_logged(spec.controller, s.reference, plant, config, s.initial, path, meta, lambda log: {"limit_counts": log.meta["limit_counts"]}).log


def score(scenario: Scenario, controller: str, log: RunLog, weight_n: float) -> RunScore:
    split = scenario.metric_from_s if scenario.metric_from_s > 0 else min(10.0, scenario.duration_s / 2)
    return RunScore(
        scenario.name,
        controller,
        tracking_errors(log, scenario.metric_from_s),
        control_effort(log, split, weight_n),
        {a: convergence_time(log, a, CONVERGENCE_BAND[a]) for a in scenario.commanded_axes},
        {a: lag_s(log, a, scenario.metric_from_s) for a in scenario.commanded_axes},
        int(sum(log.meta["limit_counts"].values())),
        int(np.count_nonzero(log.data["limit_flags"][log.data["time_s"] >= scenario.metric_from_s])),
        torque_chatter(log, scenario.metric_from_s),
    )


def _run_and_score(spec: RunSpec) -> tuple[RunScore, RunLog]:
    log = run_scenario(spec)
    mech = PlantParams().mechanical
    return score(spec.scenario, spec.controller.name, log, mech.mass_kg * mech.gravity_m_s2), log


def run_pairs(pairs: list[tuple[Scenario, Controller[Any]]], jobs: int = 2, log_dir: Path | None = None) -> dict[tuple[str, str], tuple[RunScore, RunLog]]:
    """Run (scenario, controller) pairs in `jobs` processes; keyed by (scenario, controller) names."""
    specs = [RunSpec(s, c, log_dir=log_dir) for s, c in pairs]
    results = parallel_map(_run_and_score, specs, jobs)
    return {(sp.scenario.name, sp.controller.name): r for sp, r in zip(specs, results)}


def _score_only(spec: RunSpec) -> RunScore:
    return _run_and_score(spec)[0]


def run_seeds(pairs: list[tuple[Scenario, Controller[Any]]], seeds: list[int], jobs: int = 2) -> dict[tuple[str, str], list[RunScore]]:
    """The scores of every (scenario, controller) pair with each seed (unlogged), in `jobs`
    processes; keyed by (scenario, controller) names, in the order of `seeds`."""
    specs = [RunSpec(s, c, seed=k) for s, c in pairs for k in seeds]
    scores = parallel_map(_score_only, specs, jobs)
    out: dict[tuple[str, str], list[RunScore]] = {}
    for sp, sc in zip(specs, scores):
        out.setdefault((sp.scenario.name, sp.controller.name), []).append(sc)
    return out


def run_suite(
    scenarios: list[Scenario],
    controllers: list[Controller[Any] | str],
    jobs: int = 2,
    log_dir: Path | None = None,
) -> dict[tuple[str, str], tuple[RunScore, RunLog]]:
    """Every scenario with every controller (names or objects), in `jobs` processes."""
    ctrls = [make_controller(c) if isinstance(c, str) else c for c in controllers]
    return run_pairs([(s, c) for s in scenarios for c in ctrls], jobs, log_dir)


