"""The closed loop and the `simulate` / `workspace` commands."""

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from smp_flightsim.control.computed_torque import ComputedTorquePD
from smp_flightsim.control.dob_smc import DobSmc
from smp_flightsim.loop import SimConfig, simulate, substeps
from smp_flightsim.metrics import tracking_errors
from smp_flightsim.model.plant import PlantParams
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


@pytest.mark.parametrize("scenario, control_hz", [("step-roll", 50.0), ("robust-kinematic", 50.0), ("circle", 100.0)])
def test_compiled_dob_smc_loop_is_the_python_loop(scenario, control_hz, tmp_path):
    s = builtin_scenarios()[scenario]
    plant, config = PlantParams(uncertainty=s.uncertainty), SimConfig(min(s.duration_s, 6.0), control_hz, seed=3)
    rows = []
    with RunLogWriter(tmp_path / "c.csv", {}) as writer:
        fast = simulate(DobSmc(), s.reference, plant, config, s.initial, log=writer, on_row=lambda r: rows.append(r.copy()))
    slow = simulate(_PythonDobSmc(), s.reference, plant, config, s.initial)
    for name, column in slow.data.items():
        assert np.array_equal(column, fast.data[name], equal_nan=True), name
    assert fast.meta["limit_counts"] == slow.meta["limit_counts"]
    assert np.array_equal(np.array(rows), np.column_stack(list(fast.data.values())), equal_nan=True)
    back = read_run_log(tmp_path / "c.csv")
    assert back.rows == fast.rows and np.array_equal(back.data["u4"], fast.data["u4"])


def test_limit_hits_take_the_same_path_in_the_compiled_loop():
    step = Hold((0, 0, 0, math.radians(60), 0, 0))  # a big step saturates the drives
    fast = simulate(DobSmc(), step, PlantParams(), SimConfig(2.0))
    slow = simulate(_PythonDobSmc(), step, PlantParams(), SimConfig(2.0))
    assert any(fast.meta["limit_counts"].values()) and np.any(fast.data["limit_flags"] > 0)
    for name, column in slow.data.items():
        assert np.array_equal(column, fast.data[name], equal_nan=True), name


def test_a_non_finite_command_in_the_compiled_loop_is_an_error_with_its_time():
    wild = DobSmc().with_gains(rho_d=1e308)  # u overflows once sigma leaves 0 (it starts there)
    with pytest.raises(FloatingPointError, match=r"dob-smc returned a non-finite command at t = ") as info:
        simulate(wild, Sinusoid(amplitude=(0, 0, 0, 0.3, 0.3, 0.3), frequency_hz=0.5), PlantParams(), SimConfig(2.0))
    assert float(str(info.value).rsplit("= ", 1)[1].split()[0]) > 0  # a step of the compiled loop
