"""Shared fixtures: short closed-loop runs written to temporary folders."""

from __future__ import annotations

from pathlib import Path

import pytest

from smp_flightsim.closedloop.loop import SimConfig, run_metadata, simulate
from smp_flightsim.closedloop.reference import Sinusoid
from smp_flightsim.control.computed_torque import ComputedTorquePD
from smp_flightsim.model.plant import PlantParams
from smp_flightsim.model.uncertainty import preset
from smp_flightsim.runlog import RunLog, RunLogWriter

SINE_ROLL = Sinusoid(amplitude=(0, 0, 0, 0.5, 0, 0), frequency_hz=0.05)


def run_to_file(path: Path, seed: int = 3, duration_s: float = 4.0, uncertainty: str = "rig") -> RunLog:
    controller = ComputedTorquePD()
    plant = PlantParams(uncertainty=preset(uncertainty))
    config = SimConfig(duration_s, seed=seed)
    with RunLogWriter(path, {"scenario": "test"} | run_metadata(controller, plant, config)) as writer:
        return simulate(controller, SINE_ROLL, plant, config, log=writer)


@pytest.fixture
def logged_run(tmp_path: Path) -> tuple[Path, RunLog]:
    path = tmp_path / "run.csv"
    return path, run_to_file(path)
