"""`launch.py fly` and the flight pipeline, end to end."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from aircraft.maneuver import resolve
from smp_flightsim.control.registry import make_controller
from smp_flightsim.flight import FlightSpec, fly, platform_limits, prepare
from smp_flightsim.metrics import tracking_errors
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
    log = fly(spec, make_controller("dob-smc"), prepared=prep).log
    e = tracking_errors(log)
    assert max(e[a].emax for a in ("roll", "pitch", "yaw")) <= 1.3
    spec, prep = prepared_flights["dutch-roll"]
    log = fly(spec, make_controller("dob-smc"), prepared=prep).log
    first, after = tracking_errors(log, 0.0, 50.0), tracking_errors(log, 50.0)
    assert max(first[a].emax for a in ("roll", "pitch", "yaw")) <= 6.0
    assert max(after[a].emax for a in ("roll", "pitch", "yaw")) <= 1.0


@pytest.mark.parametrize("controller", ["pid", "i-smc", "dob-smc", "dob-smc-printed"])
@pytest.mark.parametrize("maneuver", ["phugoid", "dutch-roll"])
def test_every_controller_flies_inside_the_workspace(prepared_flights, controller, maneuver):
    spec, (tr, mode, err, res, ref) = prepared_flights[maneuver]
    short = FlightSpec(spec.maneuver.with_overrides(duration_s=20.0))
    n = int(20.0 * 50)
    from smp_flightsim.flight import TabulatedReference

    cut = (tr, mode, err, res, TabulatedReference(ref.time_s[:n], ref.pose[:n], ref.rate[:n], ref.accel[:n]))
    log = fly(short, make_controller(controller), prepared=cut).log
    assert not any(log.meta["limit_counts"].values())
    box = platform_limits().position_m
    assert np.all(np.abs(ref.pose[:, 0:3]) < np.array(box))
    ws = compute_workspace()
    for k in range(0, len(ref.time_s), 50):
        p = ref.pose[k, 0:3] + np.array(ws.neutral_m)
        assert ws.contains(p)
    assert np.all(np.isfinite(log.data["u4"]))


def test_fly_command_writes_a_log_and_a_summary(tmp_path):
    log = tmp_path / "f.csv"
    r = _cli("fly", "--maneuver", "dutch-roll", "--duration", "15", "--log", str(log))
    assert r.returncode == 0, r.stderr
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
        (("--maneuver", "loop"), "unknown maneuver"),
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
