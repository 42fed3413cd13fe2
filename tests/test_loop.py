"""The closed loop and the `simulate` / `workspace` commands."""

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from smp_flightsim.closedloop.flight import TabulatedReference
from smp_flightsim.closedloop.logged import simulate_logged
from smp_flightsim.closedloop.loop import SimConfig, simulate, substeps
from smp_flightsim.closedloop.metrics import tracking_errors
from smp_flightsim.closedloop.reference import Hold, Sinusoid, sample
from smp_flightsim.control.computed_torque import ComputedTorquePD
from smp_flightsim.control.dob_smc import DobSmc
from smp_flightsim.control.interface import Measurement
from smp_flightsim.control.registry import make_controller
from smp_flightsim.model.plant import InitialState, PlantParams, SimulatedPlant, neutral_pose
from smp_flightsim.model.sensors import SensorParams
from smp_flightsim.paper.scenario import builtin_scenarios
from smp_flightsim.runlog import read_run_log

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


def _stepped_by_hand(controller, reference, plant_params: PlantParams, config: SimConfig, initial=InitialState()) -> np.ndarray:
    """The commands of the same run flown with the public pieces: the plant's `measure` and
    `advance` and the controller's Python `step` (what the rig link calls)."""
    n_sub = substeps(plant_params.plant_rate_hz, config.control_rate_hz)
    dt = n_sub / plant_params.plant_rate_hz
    n = int(math.floor(config.duration_s / dt + 1e-9))
    ref = sample(reference, np.arange(n) * dt, neutral_pose(plant_params.mechanical))
    plant = SimulatedPlant(plant_params, seed=config.seed)
    plant.reset(initial)
    b = plant.buffers
    pose, rate, flags, state, us = np.empty(7), np.empty(6), 0, None, []
    for k in range(n):
        plant.measure(pose, rate)
        meas = Measurement(k * dt, pose.copy(), rate.copy(), b.enc_pos.copy(), b.enc_vel.copy(), flags)
        state = state or controller.initial_state(meas, ref.at(0))
        cmd, state = controller.step(state, meas, ref.at(k), dt)
        us.append(cmd.u)
        flags = plant.advance(cmd.u, n_sub)
    return np.array(us)


@pytest.mark.parametrize(
    "scenario, name, plant_hz, control_hz, seconds",
    [
        ("step-roll", "dob-smc", 1000.0, 50.0, 6.0),
        ("robust-kinematic", "dob-smc", 1000.0, 50.0, 3.0),  # random slip: the noise rows reserved in blocks
        ("circle", "dob-smc-printed", 1000.0, 100.0, 2.0),
        ("sine-roll", "i-smc", 500.0, 125.0, 2.0),
        ("step-roll", "pid-euler", 1000.0, 50.0, 0.5),  # shorter than one compiled block
    ],
)
def test_the_compiled_loop_is_the_plant_and_the_controller_stepped_in_turn(scenario, name, plant_hz, control_hz, seconds):
    s = builtin_scenarios()[scenario]
    plant = PlantParams(uncertainty=s.uncertainty, plant_rate_hz=plant_hz)
    config = SimConfig(seconds, control_hz, seed=3)
    log = simulate(make_controller(name), s.reference, plant, config, s.initial)
    by_hand = _stepped_by_hand(make_controller(name), s.reference, plant, config, s.initial)
    assert log.array([f"u{i}" for i in range(1, 7)]).tobytes() == by_hand.tobytes()


def test_the_compiled_loop_writes_the_log_rows_it_flies(tmp_path):
    s = builtin_scenarios()["sine-roll"]
    rows: list[np.ndarray] = []
    log = simulate_logged(DobSmc(), s.reference, PlantParams(), SimConfig(3.0), s.initial, tmp_path / "c.csv", {}, on_row=lambda r: rows.append(r.copy())).log
    back = read_run_log(tmp_path / "c.csv")
    assert back.rows == log.rows == len(rows) == 150
    for name in ("u4", "roll_deg", "qw", "meas_qz", "att_err_deg", "sigma1", "dk_hat6", "limit_flags", "p_deg_s"):
        assert np.array_equal(back.data[name], log.data[name]), name


def test_the_log_rows_are_consistent_attitudes():
    """Unit quaternions; the Euler columns are the quaternions' ZYX angles; the error columns are
    the rotation from the platform to the reference."""
    s = builtin_scenarios()["circle"]
    log = simulate(DobSmc(), s.reference, PlantParams(), SimConfig(2.0), s.initial)
    for prefix in ("ref_", "", "meas_"):
        q = log.array([f"{prefix}q{c}" for c in "wxyz"])
        np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
        ypr = Rotation.from_quat(q, scalar_first=True).as_euler("ZYX", degrees=True)
        np.testing.assert_allclose(log.array([f"{prefix}roll_deg", f"{prefix}pitch_deg", f"{prefix}yaw_deg"]), ypr[:, ::-1], atol=1e-9)
    r, r_ref = (Rotation.from_quat(log.array([f"{p}q{c}" for c in "wxyz"]), scalar_first=True) for p in ("", "ref_"))
    err = (r.inv() * r_ref).as_rotvec(degrees=True)
    np.testing.assert_allclose(log.array(["err_roll_deg", "err_pitch_deg", "err_yaw_deg"]), err, atol=1e-9)
    np.testing.assert_allclose(log.data["att_err_deg"], np.linalg.norm(err, axis=1), atol=1e-9)


def test_limit_hits_are_logged_and_counted():
    log = simulate(DobSmc(), Hold((0, 0, 0, math.radians(60), 0, 0)), PlantParams(), SimConfig(2.0))  # a big step saturates the drives
    assert any(log.meta["limit_counts"].values()) and np.any(log.data["limit_flags"] > 0)


def test_a_non_finite_command_stops_the_loop_with_a_clear_error():
    t = np.arange(100) * 0.02
    pose = np.tile([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0], (100, 1))
    pose[50:, 0] = 1e308  # a reference 1e308 m away from t = 1 s: the force overflows
    ref = TabulatedReference(t, pose, np.zeros((100, 6)), np.zeros((100, 6)))
    rows: list[np.ndarray] = []
    with pytest.raises(FloatingPointError, match="dob-smc returned a non-finite command at t = 1.000 s"):
        simulate(DobSmc(), ref, PlantParams(), SimConfig(2.0), on_row=rows.append)
    assert len(rows) == 50  # the rows before it reached on_row


def test_a_controller_without_a_kernel_is_refused():
    class Python:
        name = "python"

    with pytest.raises(TypeError, match="compiled controllers"):
        simulate(Python(), Hold(), PlantParams(), SimConfig(1.0))  # type: ignore[arg-type]
