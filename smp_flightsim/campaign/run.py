"""Flying a campaign's samples: the cases (JSBSim and the washout once per maneuver, in the
caller's process), one sample x case x controller per task, and the task's result.

A task is pure: its result depends only on the prepared case, the controller's name and the
sample (drawn values and plant seed), never on which process or machine flies it, so every
executor gives the same numbers bit for bit (`executors`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from cueing.chain import Cueing
from smp_flightsim import SOURCE_DIGEST, __version__
from smp_flightsim.campaign.spec import Campaign, Sample, apply, draw
from smp_flightsim.closedloop.flight import FlightSpec, euler_singularity, flight_metadata, initial_state, prepare
from smp_flightsim.closedloop.logged import simulate_logged
from smp_flightsim.closedloop.loop import SimConfig, simulate
from smp_flightsim.closedloop.metrics import ALL_AXES, tracking_errors
from smp_flightsim.closedloop.reference import ReferenceTrajectory
from smp_flightsim.closedloop.summary import run_summary
from smp_flightsim.control.registry import make_controller
from smp_flightsim.jit import compiler
from smp_flightsim.model.plant import InitialState, PlantParams
from smp_flightsim.model.rig import resolve
from smp_flightsim.model.sensors import SensorParams
from smp_flightsim.model.uncertainty import Uncertainty, preset


@dataclass(frozen=True)
class Case:
    """One maneuver or scenario, ready to fly: its reference, start, length, metric window and
    the uncertainty and sensors its samples start from."""

    name: str
    reference: ReferenceTrajectory
    initial: InitialState
    duration_s: float
    metric_from_s: float
    uncertainty: Uncertainty
    meta: dict[str, Any]  # the run log's case fields (`flight_metadata` for a maneuver)
    sensors: SensorParams = SensorParams()


@dataclass(frozen=True)
class Task:
    case: str
    controller: str
    sample: Sample


@dataclass(frozen=True)
class SampleResult:
    """What one task measured: per axis of `metrics.ALL_AXES` the RMSE and e_Max (m, deg) over
    the case's metric window, the control steps (over the whole flight) in which a limit acted,
    and the failure (the error's one line) if the flight did not finish, with NaN errors then."""

    case: str
    controller: str
    sample: int
    plant_seed: int
    values: dict[str, float]
    rmse: dict[str, float]
    emax: dict[str, float]
    limit_steps: int
    failure: str = ""


@dataclass(frozen=True)
class Prepared:
    """Everything a worker needs besides its tasks: the cases by name and the rates."""

    cases: dict[str, Case]
    control_rate_hz: float
    plant_rate_hz: float
    skipped: tuple[tuple[str, str, str], ...]  # (case, controller, why) of the pairs not flown


def prepare_cases(campaign: Campaign) -> Prepared:
    """JSBSim and the washout once per maneuver; the scenarios as they are. ValueError when a
    maneuver cannot be flown or the platform cannot start on its reference."""
    nominal = PlantParams(plant_rate_hz=campaign.plant_rate_hz)
    cases: dict[str, Case] = {}
    skipped = []
    base = resolve(campaign.uncertainty)
    for m in campaign.maneuvers:
        spec = FlightSpec(m, control_rate_hz=campaign.control_rate_hz, plant_rate_hz=campaign.plant_rate_hz, cueing=Cueing(campaign.cueing))
        tr, mode, _, _, ref, duration = prepare(spec)
        cases[m.name] = Case(m.name, ref, initial_state(ref, nominal), duration, 0.0, base.uncertainty,
                             flight_metadata(spec, tr, mode), base.sensors)  # fmt: skip
        for c in campaign.controllers:
            why = euler_singularity(make_controller(c), ref)
            if why:
                skipped.append((m.name, c, why))
    for s in campaign.scenarios:
        cases[s.name] = Case(s.name, s.reference, s.initial, s.duration_s, s.metric_from_s, s.uncertainty,
                             {"scenario": s.name, "maneuver": None, "aircraft": None})  # fmt: skip
    return Prepared(cases, campaign.control_rate_hz, campaign.plant_rate_hz, tuple(skipped))


def tasks(campaign: Campaign, prepared: Prepared) -> list[Task]:
    """Every case x controller x sample that is flown, in a fixed order."""
    samples = [draw(campaign, i) for i in range(campaign.samples)]
    out = {(case, ctrl) for case, ctrl, _ in prepared.skipped}
    return [Task(case, ctrl, s) for case in prepared.cases for ctrl in campaign.controllers if (case, ctrl) not in out for s in samples]


def simulate_sample(prepared: Prepared, task: Task, log_path: Path | None = None, campaign: dict[str, Any] | None = None) -> SampleResult:
    """Fly one task on the simulated plant (and write its run log at `log_path` if given, with
    `campaign` in its sidecar). A flight that fails is a result with its failure, not an error:
    a diverged plant or a non-finite command (FloatingPointError) as its message, anything else
    with the exception's type, so that a bug shows in the report rather than ending the campaign."""
    case = prepared.cases[task.case]
    sample = task.sample
    try:
        unc, sensors = apply(sample, case.uncertainty, case.sensors)
        plant = PlantParams(uncertainty=unc, sensors=sensors, plant_rate_hz=prepared.plant_rate_hz)
        config = SimConfig(case.duration_s, prepared.control_rate_hz, sample.plant_seed)
        controller = make_controller(task.controller)
        if log_path is None:
            log = simulate(controller, case.reference, plant, config, case.initial)
        else:
            meta = case.meta | {"campaign": (campaign or {}) | {"sample": sample.index, "values": sample.values}}
            log = simulate_logged(controller, case.reference, plant, config, case.initial, log_path, meta,
                                  lambda log: run_summary(log, case.metric_from_s)).log  # fmt: skip
        errors = tracking_errors(log, case.metric_from_s)
    except OSError:
        raise  # the run log cannot be written: the caller says so
    except Exception as exc:
        why = str(exc) if isinstance(exc, FloatingPointError) else f"{type(exc).__name__}: {exc}"
        nan = {a: float("nan") for a in ALL_AXES}
        return SampleResult(task.case, task.controller, sample.index, sample.plant_seed, sample.values, nan, nan, 0, " ".join(why.split()))
    steps = int(np.count_nonzero(log.data["limit_flags"]))
    return SampleResult(task.case, task.controller, sample.index, sample.plant_seed, sample.values,
                        {a: errors[a].rmse for a in ALL_AXES}, {a: errors[a].emax for a in ALL_AXES}, steps)  # fmt: skip


def warm(controllers: tuple[str, ...]) -> None:
    """Load every compiled kernel these controllers fly with into this process (a 0.1 s flight
    each), so that processes forked from it, or the tasks it runs next, start hot."""
    from smp_flightsim.closedloop.reference import Hold
    from smp_flightsim.closedloop.warmup import ensure_compiled

    ensure_compiled()
    for name in controllers:
        simulate(make_controller(name), Hold(), PlantParams(uncertainty=preset("rig")), SimConfig(0.1))


def installation() -> dict[str, str]:
    """What a worker must share with this process for its results to be the same bits: the
    software (smp-flightsim's source and the versions its numbers depend on), the CPU numba
    compiles for, and the numba cache it loads from."""
    import platform

    import scipy

    return {"smp_flightsim": f"{__version__} source {SOURCE_DIGEST}", "python": platform.python_version(), "numpy": np.__version__,
            "scipy": scipy.__version__} | compiler()  # fmt: skip
