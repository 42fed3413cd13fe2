"""`launch.py fly` and the flight pipeline, end to end."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from aircraft.maneuver import resolve
from smp_flightsim.closedloop.flight import FlightSpec, prepare, simulate_flight
from smp_flightsim.closedloop.metrics import tracking_errors
from smp_flightsim.closedloop.platform import platform_limits
from smp_flightsim.control.registry import make_controller
from smp_flightsim.model.workspace import compute_workspace
from smp_flightsim.runlog import read_run_log

ROOT = Path(__file__).resolve().parents[1]


def _cli(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(ROOT / "launch.py"), *args], capture_output=True, text=True, cwd=cwd, timeout=600)


@pytest.fixture(scope="module")
def prepared_flights():
    return {n: (FlightSpec(resolve(n)), prepare(FlightSpec(resolve(n)))) for n in ("phugoid", "dutch-roll")}


def test_dob_smc_meets_the_papers_flight_results(prepared_flights):
    spec, prep = prepared_flights["phugoid"]
    log = simulate_flight(spec, make_controller("dob-smc"), prepared=prep).log
    e = tracking_errors(log)
    assert max(e[a].emax for a in ("roll", "pitch", "yaw", "attitude")) <= 1.3
    spec, prep = prepared_flights["dutch-roll"]
    log = simulate_flight(spec, make_controller("dob-smc"), prepared=prep).log
    first, after = tracking_errors(log, 0.0, 50.0), tracking_errors(log, 50.0)
    assert max(first[a].emax for a in ("roll", "pitch", "yaw")) <= 6.0
    assert max(after[a].emax for a in ("roll", "pitch", "yaw")) <= 1.0


@pytest.mark.parametrize("controller", ["pid", "i-smc", "dob-smc", "dob-smc-printed"])
@pytest.mark.parametrize("maneuver", ["phugoid", "dutch-roll"])
def test_every_controller_flies_inside_the_workspace(prepared_flights, controller, maneuver):
    spec, (tr, mode, err, res, ref, _) = prepared_flights[maneuver]
    short = FlightSpec(spec.maneuver.with_overrides(duration_s=20.0))
    n = int(20.0 * 50)
    from smp_flightsim.closedloop.flight import TabulatedReference

    cut = prepared_flights[maneuver][1]._replace(reference=TabulatedReference(ref.time_s[:n], ref.pose[:n], ref.rate[:n], ref.accel[:n]))
    log = simulate_flight(short, make_controller(controller), prepared=cut).log
    assert not any(log.meta["limit_counts"].values())
    box = platform_limits().position_m
    assert np.all(np.abs(ref.pose[:, 0:3]) < np.array(box))
    ws = compute_workspace()
    for k in range(0, len(ref.time_s), 50):
        p = ref.pose[k, 0:3] + np.array(ws.neutral_m)
        assert ws.contains(p)
    assert np.all(np.isfinite(log.data["u4"]))


def test_fly_command_writes_a_log_and_a_summary(tmp_path):
    log, cwd = tmp_path / "f.csv", tmp_path / "cwd"
    cwd.mkdir()
    r = _cli("fly", "--maneuver", "dutch-roll", "--duration", "15", "--log", str(log), cwd=cwd)
    assert r.returncode == 0, r.stderr
    assert not list(cwd.iterdir())  # nothing in the working directory: the c172x's own <output> (JSBout172B.csv) is pointed nowhere
    assert "measured dutch roll mode" in r.stdout and "e_Max" in r.stdout and "wall time" in r.stdout
    back = read_run_log(log)
    assert back.meta["status"] == "complete" and back.meta["maneuver"] == "dutch-roll" and back.meta["aircraft"] == "c172x"
    assert back.rows == 750 and back.meta["mode"]["period_s"] == pytest.approx(2.83, rel=0.15)
    assert json.loads(log.with_suffix(".json").read_text())["summary"]["emax"]["roll"] < 6


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("--aircraft", "nope"), "unknown aircraft 'nope'"),
        (("--altitude", "25000", "--duration", "5"), "does not trim"),
        (("--maneuver", "missing.toml"), "cannot read"),
        (("--maneuver", "barrel-roll"), "unknown maneuver"),
        (("--washout-scale", "1,x,1"), "--washout-scale"),
        (("--airspeed", "5000"), "--airspeed"),
    ],
)
def test_fly_bad_input_is_one_line_exit_2_and_writes_nothing(tmp_path, args, message):
    r = _cli("fly", *args, cwd=tmp_path)
    assert r.returncode == 2, r.stdout + r.stderr
    assert message in r.stderr and len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    assert not (tmp_path / "runs").exists()


def test_bad_maneuver_file_names_its_line(tmp_path):
    p = tmp_path / "m.toml"
    p.write_text('name = "m"\naircraft = "c172x"\nrate_hz = 5000\n[initial]\n[mode]\nsignal = "beta"\n')
    r = _cli("fly", "--maneuver", str(p), cwd=tmp_path)
    assert r.returncode == 2 and f"{p}:3: rate_hz" in r.stderr


def _pitch_deg(quat: np.ndarray) -> np.ndarray:
    return Rotation.from_quat(quat, scalar_first=True).as_euler("ZYX", degrees=True)[:, 1]


@pytest.mark.parametrize(
    "overrides",
    [{}, {"aircraft": "A4", "altitude_ft": 5000.0, "airspeed_kcas": 300.0}, {"altitude_ft": 15000.0}, {"airspeed_kcas": 350.0}],
)
def test_loops_through_the_vertical_track_within_a_degree(overrides):
    """The built-in loop (f16, 10000 ft, 400 KCAS) and loops on another aircraft and at other
    heights and speeds within the rig's rates: the reference's pitch passes +/-90 deg and the
    default controller keeps the attitude within 1 deg of it on the rig preset; the reference and the
    platform's attitude are continuous all the way (consecutive samples a small rotation apart)."""
    spec = FlightSpec(resolve("loop").with_overrides(**overrides))
    run = simulate_flight(spec, make_controller("dob-smc"))
    pitch = _pitch_deg(run.reference.pose[:, 3:7])
    assert pitch.max() > 89.0 and pitch.min() < -89.0
    e = tracking_errors(run.log)["attitude"]
    assert e.emax <= 1.0, e
    for cols in (["ref_qw", "ref_qx", "ref_qy", "ref_qz"], ["qw", "qx", "qy", "qz"], ["meas_qw", "meas_qx", "meas_qy", "meas_qz"]):
        q = run.log.array(cols)
        steps = np.degrees(2 * np.arccos(np.clip(np.abs(np.einsum("ij,ij->i", q[1:], q[:-1])), 0, 1)))
        assert steps.max() < 1.0, cols  # at most 50 deg/s between 20 ms samples: no flips anywhere


@pytest.mark.parametrize("maneuver", ["split-s", "slow-roll"])
def test_split_s_and_slow_roll_through_inverted(maneuver):
    run = simulate_flight(FlightSpec(resolve(maneuver)), make_controller("dob-smc"))
    up = Rotation.from_quat(run.reference.pose[:, 3:7], scalar_first=True).apply([0.0, 0.0, 1.0])
    assert up[:, 2].min() < -0.95  # the cockpit is upside down at some point
    assert tracking_errors(run.log)["attitude"].emax <= 1.0


def test_an_euler_form_is_warned_off_the_vertical(tmp_path):
    log = tmp_path / "euler.csv"
    r = _cli("fly", "--maneuver", "loop", "--controller", "dob-smc-euler", "--duration", "12", "--log", str(log))
    assert r.returncode == 0 and "warning: dob-smc-euler is one of the paper's forms on ZYX Euler angles" in r.stderr
    assert read_run_log(log).meta["status"] == "complete"

