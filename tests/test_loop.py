"""The closed loop and the `simulate` / `workspace` commands."""

import math
import subprocess
import sys
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest

from smp_flightsim.control.computed_torque import ComputedTorquePD
from smp_flightsim.control.dob_smc import DobSmc
from smp_flightsim.loop import SimConfig, simulate, substeps
from smp_flightsim.metrics import tracking_errors
from smp_flightsim.model.plant import InitialState, PlantParams
from smp_flightsim.model.sensors import SensorParams
from smp_flightsim.reference import Hold, Sinusoid
from smp_flightsim.runlog import RunLogWriter, read_run_log
from smp_flightsim.scenario import builtin_scenarios

ROOT = Path(__file__).resolve().parents[1]


def test_tracking_without_uncertainty_is_tight():
    ref = Sinusoid(amplitude=(0.05, 0, 0, math.radians(20), 0, 0), frequency_hz=0.1)
    log = simulate(ComputedTorquePD(), ref, PlantParams(sensors=SensorParams.ideal()), SimConfig(10.0))
    err = tracking_errors(log, t_from_s=5.0)
    assert err["roll"].emax < 0.2 and err["x"].emax < 2e-3


def test_step_converges():
    log = simulate(ComputedTorquePD(), Hold((0, 0, 0, math.radians(30), 0, 0)), PlantParams(), SimConfig(8.0))
    err = tracking_errors(log, t_from_s=6.0)
    assert err["roll"].emax < 0.2
    assert tracking_errors(log)["roll"].emax == pytest.approx(30.0, abs=0.5)


def test_rates_must_be_commensurate():
    with pytest.raises(ValueError, match="whole multiple"):
        substeps(1000.0, 30.0)
    assert substeps(1000.0, 50.0) == 20


def test_log_row_is_consistent():
    log = simulate(ComputedTorquePD(), Hold(), PlantParams(), SimConfig(1.0))
    assert log.rows == 50
    np.testing.assert_allclose(np.diff(log.data["time_s"]), 0.02)
    assert np.all(np.isnan(log.data["dk_hat1"]))  # no observer in this controller


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(ROOT / "launch.py"), *args], capture_output=True, text=True, cwd=ROOT, timeout=300)


def test_simulate_command_end_to_end(tmp_path):
    log = tmp_path / "cli.csv"
    r = _cli("simulate", "--duration", "3", "--log", str(log))
    assert r.returncode == 0, r.stderr
    assert "roll" in r.stdout and "real time" in r.stdout and log.exists() and log.with_suffix(".json").exists()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("simulate", "--duration", "-1"), "--duration must exceed"),
        (("simulate", "--scenario", "nope"), "unknown scenario"),
        (("simulate", "--scenario", "missing.toml"), "cannot read"),
        (("simulate", "--control-rate", "30", "--duration", "1"), "whole multiple"),
        (("simulate", "--log", "/proc/nope/x.csv", "--duration", "1"), "cannot write the log"),
    ],
)
def test_simulate_bad_input_is_one_line(args, message):
    r = _cli(*args)
    assert r.returncode == 2
    assert message in r.stderr and len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr


def test_workspace_command():
    r = _cli("workspace")
    assert r.returncode == 0 and "-0.360 .. +0.267" in r.stdout and "+/-0.43" in r.stdout


class _PythonDobSmc(DobSmc):
    """DOB-SMC through the generic Python loop (the compiled loop serves DobSmc itself only)."""


def _both_loops(controller: DobSmc, reference, plant: PlantParams, config: SimConfig, initial=InitialState()):
    """(compiled, Python) runs of the same DOB-SMC, each with the rows its on_row saw."""
    out = []
    for c in (controller, _PythonDobSmc(**{f.name: getattr(controller, f.name) for f in fields(DobSmc)})):
        rows: list[np.ndarray] = []
        try:
            log = simulate(c, reference, plant, config, initial, on_row=lambda r: rows.append(r.copy()))
        except FloatingPointError as exc:
            log = exc
        out.append((log, rows))
    return out


def _assert_same(fast, slow) -> None:
    (a, rows_a), (b, rows_b) = fast, slow
    assert np.array_equal(np.array(rows_a), np.array(rows_b), equal_nan=True)
    if isinstance(b, FloatingPointError):
        assert isinstance(a, FloatingPointError) and str(a) == str(b)
        return
    for name, column in b.data.items():
        assert np.array_equal(column, a.data[name], equal_nan=True), name
    assert a.meta["limit_counts"] == b.meta["limit_counts"]


@pytest.mark.parametrize(
    "scenario, controller, plant_hz, control_hz, seconds",
    [
        ("step-roll", DobSmc(), 1000.0, 50.0, 6.0),
        ("robust-kinematic", DobSmc(), 1000.0, 50.0, 6.0),  # random slip: the noise rows reserved in blocks
        ("circle", DobSmc.printed(), 1000.0, 100.0, 4.0),
        ("sine-roll", DobSmc(init_sigma_zero=False), 500.0, 125.0, 3.0),
        ("step-roll", DobSmc(), 1000.0, 50.0, 0.5),  # shorter than one compiled block
        ("step-roll", DobSmc(), 1000.0, 50.0, 0.02),  # one step: no compiled block at all
    ],
)
def test_compiled_dob_smc_loop_is_the_python_loop(scenario, controller, plant_hz, control_hz, seconds):
    s = builtin_scenarios()[scenario]
    plant = PlantParams(uncertainty=s.uncertainty, plant_rate_hz=plant_hz)
    _assert_same(*_both_loops(controller, s.reference, plant, SimConfig(seconds, control_hz, seed=3), s.initial))


def test_the_compiled_loop_writes_the_log_rows_it_flies(tmp_path):
    s = builtin_scenarios()["sine-roll"]
    with RunLogWriter(tmp_path / "c.csv", {}) as writer:
        log = simulate(DobSmc(), s.reference, PlantParams(), SimConfig(3.0), s.initial, log=writer)
    back = read_run_log(tmp_path / "c.csv")
    assert back.rows == log.rows == 150
    for name in ("u4", "roll_deg", "sigma1", "dk_hat6", "limit_flags"):
        assert np.array_equal(back.data[name], log.data[name]), name


def test_limit_hits_take_the_same_path_in_the_compiled_loop():
    step = Hold((0, 0, 0, math.radians(60), 0, 0))  # a big step saturates the drives
    fast, slow = _both_loops(DobSmc(), step, PlantParams(), SimConfig(2.0))
    assert any(fast[0].meta["limit_counts"].values()) and np.any(fast[0].data["limit_flags"] > 0)
    _assert_same(fast, slow)


def test_a_non_finite_command_in_the_compiled_loop_is_the_python_loops_error():
    wild = DobSmc().with_gains(rho_d=1e308)  # u overflows once sigma leaves 0 (it starts there)
    fast, slow = _both_loops(wild, Sinusoid(amplitude=(0, 0, 0, 0.3, 0.3, 0.3), frequency_hz=0.5), PlantParams(), SimConfig(2.0))
    assert isinstance(fast[0], FloatingPointError) and "dob-smc returned a non-finite command at t = 0.0" in str(fast[0])
    assert len(fast[1]) >= 1  # the rows before it reached on_row, as in the Python loop
    _assert_same(fast, slow)
