"""`launch.py paper` and `launch.py regress` end to end."""

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import pytest

from aircraft.maneuver import resolve
from smp_flightsim.closedloop.flight import FlightSpec
from smp_flightsim.commands import regress
from smp_flightsim.control.dob_smc import DobSmc
from smp_flightsim.control.pid import CascadePid
from smp_flightsim.control.registry import make_controller
from smp_flightsim.paper.regress import SEEDS, compare, load_baseline
from smp_flightsim.paper.scenario import suite

ROOT = Path(__file__).resolve().parents[1]


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(ROOT / "launch.py"), *args], capture_output=True, text=True, cwd=ROOT, timeout=600)


@pytest.mark.parametrize("command", ["paper", "regress"])
def test_an_unknown_scenario_is_one_line(command, tmp_path):
    r = _cli(command, "--scenarios", "loop,nope", *(("--out", str(tmp_path)) if command == "paper" else ()))
    assert r.returncode == 2
    assert "unknown scenario(s) nope" in r.stderr and len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr


def test_paper_writes_tables_figures_and_json(tmp_path):
    out = tmp_path / "paper"
    r = _cli("paper", "--scenarios", "sine-roll,friction", "--seeds", "2", "--out", str(out), "--json", str(tmp_path / "p.json"))
    assert r.returncode == 0, r.stderr
    assert "Table IV" in r.stdout and "0.65/1.54" in r.stdout  # the paper's sine DOB-SMC figures beside ours
    assert "Over 2 seeds (0-1): RMSE and e_Max as median/worst" in r.stdout and "median and worst of 2 seeds" in r.stdout
    rep = json.loads((tmp_path / "p.json").read_text())
    seeds = rep["seeds"]
    assert seeds["n"] == 2 and set(seeds["rows"]) == {"sine-roll", "friction"}
    for scen, ctrls in seeds["rows"].items():
        for ctrl, axes in ctrls.items():
            assert set(axes) == {"roll"}
            c = axes["roll"]
            assert c["rmse_median"] <= c["rmse_worst"] and c["emax_median"] <= c["emax_worst"]
    seed0 = rep["table_iv"]["sine"]["dob-smc"]["roll"]["emax_deg"]  # the worst of the seeds includes seed 0's run
    assert seed0 <= seeds["rows"]["sine-roll"]["dob-smc"]["roll"]["emax_worst"]
    assert set(seeds["ordering"]) == {"so3", "euler"}
    for ctrl in ("pid", "i-smc", "dob-smc", "pid-euler", "i-smc-euler", "dob-smc-euler", "dob-smc-printed"):
        cell = rep["table_iv"]["sine"][ctrl]["roll"]
        assert set(cell) == {"rmse_deg", "emax_deg"} and cell["rmse_deg"] < cell["emax_deg"]
    assert rep["robustness"]["friction"]["dob-smc"]["roll"]["emax_deg"] > 0
    assert set(rep["ordering"]) == {"so3", "euler"} and "sine-roll" in rep["ordering"]["euler"]
    assert (out / "fig5.png").stat().st_size > 10_000 and (out / "fig7.png").exists()
    assert len(list((out / "logs").glob("*.csv"))) == 20  # 2 scenarios x 10 controllers (both families)


def test_regress_passes_against_the_committed_baseline():
    r = _cli("regress", "--scenarios", "sine-roll,robust-kinematic")
    assert r.returncode == 0, r.stdout + r.stderr
    assert "0 failed" in r.stdout and "REGRESSED" not in r.stdout


def test_regress_fails_when_the_controller_is_weakened(capsys):
    weak = DobSmc(gains=dataclasses.replace(DobSmc().gains, c1=1.0, rho_d=0.0))  # same name, weaker surface and no robust term
    status = regress.check(None, False, 0.10, ["robust-kinematic"], [weak, make_controller("pid")], jobs=1)
    out = capsys.readouterr().out
    assert status == 1 and "REGRESSED" in out


def test_update_baseline_round_trip(tmp_path):
    path = tmp_path / "b.json"
    assert regress.check(path, True, 0.1, ["friction"], [make_controller("pid")], jobs=1) == 0
    assert regress.check(path, False, 0.0, ["friction"], [make_controller("pid")], jobs=1) == 0


@pytest.mark.parametrize(
    ("content", "message"),
    [("{not json", "not valid JSON"), ('{"format": "other"}', "not a smp-flightsim-regress-baseline"), (None, "baseline not found")],
)
def test_regress_bad_baseline_is_one_line_exit_2(tmp_path, content, message):
    path = tmp_path / "b.json"
    if content is not None:
        path.write_text(content)
    r = _cli("regress", "--baseline", str(path), "--scenarios", "friction")
    assert r.returncode == 2 and message in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_a_last_bit_change_of_a_flight_does_not_trip_regress_but_a_halved_gain_does():
    """Regress over seeds: a 1e-12 change of the airspeed (which moves a flight's e_Max by up to
    16 %, about the seeds' spread) stays in the band; halving the cascade PID's outer gain k1p
    leaves it on the sine. (Halving any one of the default DOB-SMC's gains, or all of them, is no
    loss regress can see: its errors sit at the AHRS bias's floor, within the seeds' spread;
    measured on robust-kinematic, robust-dynamic, friction and the sine.)"""
    controllers = [make_controller("pid"), make_controller("dob-smc")]
    flight = resolve("dutch-roll").with_overrides(duration_s=20.0)
    scenarios = suite(["sine-roll"])
    base = regress.measure(scenarios, [FlightSpec(flight)], controllers, jobs=2)
    nudged = dataclasses.replace(flight, airspeed_cas_m_s=flight.airspeed_cas_m_s * (1 + 1e-12))
    again = regress.measure(scenarios, [FlightSpec(nudged)], controllers, jobs=2)
    assert again != base  # the nudge reaches the results
    assert not [r for r in compare(base, again, 0.10) if r.failed]
    gains = CascadePid().gains
    weak = CascadePid(gains=dataclasses.replace(gains, k1p=dataclasses.replace(gains.k1p, position=gains.k1p.position / 2, orientation=gains.k1p.orientation / 2)))
    halved = regress.measure(scenarios, [], [weak], jobs=2)
    regressed = [r for r in compare(base, halved, 0.10) if r.verdict == "REGRESSED"]
    assert any(r.scenario == "sine-roll" and r.axis == "roll" for r in regressed)


def test_the_committed_baseline_is_version_2_over_the_seeds_and_version_1_still_reads(tmp_path):
    doc = json.loads(regress.default_baseline().read_text())
    assert doc["version"] == 2 and doc["seeds"] == list(SEEDS)
    cell = doc["emax"]["sine-roll"]["dob-smc"]["roll"]
    assert set(cell) == {"median", "spread"} and cell["spread"] > 0
    v1 = tmp_path / "v1.json"
    v1.write_text(json.dumps({"format": "smp-flightsim-regress-baseline", "version": 1, "emax": {"friction": {"pid": {"roll": 0.7}}}}))
    assert load_baseline(v1) == {"friction": {"pid": {"roll": {"median": 0.7, "spread": 0.0}}}}
