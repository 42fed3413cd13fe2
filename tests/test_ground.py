"""A flight that ends in the ground is not cued as flight (`aircraft.ground`): the rules, a JSBSim spiral
into the ground flown and replayed from JSBSim's own CSV, and a taxi that stays a flight."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import numpy as np
import pytest

import launch
from aircraft.flightlog import read_jsbsim_csv
from aircraft.ground import SINK_LIMIT_M_S, find_impact
from aircraft.jsbsim_source import jsbsim_trajectory, load_aircraft, quiet_stdout
from aircraft.maneuver import load_maneuver

_HEAD = """name = "{name}"
description = "test"
aircraft = "c172x"
duration_s = {duration}
rate_hz = 120.0

[initial]
altitude_ft = {altitude}
airspeed_kcas = {kcas}
heading_deg = 0.0
latitude_deg = 0.0
longitude_deg = 0.0

[trim]
mode = "{trim}"
"""
_TAIL = '\n[mode]\nname = "none"\nsignal = "phi"\nfit_from_s = 2.0\n'
_INPUT = '\n[[inputs]]\ncontrol = "{c}"\nstart_s = 1.0\nstop_s = {stop}\nvalue = {v}\n'


def _maneuver(path: Path, name: str, duration: float, altitude: float, kcas: float, trim: str, inputs: dict[str, float]) -> Path:
    text = _HEAD.format(name=name, duration=duration, altitude=altitude, kcas=kcas, trim=trim)
    text += "".join(_INPUT.format(c=c, stop=duration, v=v) for c, v in inputs.items()) + _TAIL
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def spiral(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A c172x at 4000 ft with aileron and rudder held: it spirals into the ground at about 22 s."""
    return _maneuver(tmp_path_factory.mktemp("ground") / "spiral.toml", "spiral", 45.0, 4000.0, 100.0, "full", {"aileron": 0.3, "rudder": 0.3})


def test_the_rules() -> None:
    t = np.arange(10) * 0.1
    calm = np.zeros(10)
    gear = np.zeros(10, dtype=bool)
    gear[4:] = True
    landing = np.full(10, 0.5 * SINK_LIMIT_M_S)
    assert find_impact(t, landing, gear, None, np.full(10, 1.2)) is None  # a landing within the gear's limit
    assert find_impact(t, calm, np.ones(10, dtype=bool), np.zeros((10, 3), dtype=bool), np.full(10, 1.2)) is None  # taxiing
    hard = np.full(10, SINK_LIMIT_M_S + 0.5)
    hit = find_impact(t, hard, gear)
    assert hit is not None and hit.at_s == pytest.approx(0.4) and "on its gear descending at 3.5 m/s" in hit.reason
    structure = np.zeros((10, 2), dtype=bool)
    structure[3, 1] = True
    hit = find_impact(t, hard, gear, structure, None, ("left tip", "right tip"))
    assert hit is not None and hit.at_s == pytest.approx(0.3) and "right tip" in hit.reason  # the earliest rule
    below = np.full(10, 1.0)
    below[6] = -0.2
    hit = find_impact(t, calm, None, None, below)
    assert hit is not None and hit.at_s == pytest.approx(0.6) and "0.2 m below it" in hit.reason


def test_jsbsim_spirals_into_the_ground_and_the_flight_ends_there(spiral: Path) -> None:
    tr = jsbsim_trajectory(load_maneuver(spiral))
    impact = tr.meta["impact"]
    assert impact is not None and 15.0 < impact["at_s"] < 30.0
    assert tr.time_s[-1] == pytest.approx(impact["at_s"])
    assert "descending at" in impact["reason"]


def test_a_taxi_is_not_an_impact(tmp_path: Path) -> None:
    taxi = _maneuver(tmp_path / "taxi.toml", "taxi", 20.0, 4.0, 10.0, "none", {"throttle": 0.3})
    tr = jsbsim_trajectory(load_maneuver(taxi))
    assert tr.meta["impact"] is None and tr.time_s[-1] == pytest.approx(20.0, abs=0.01)
    assert np.linalg.norm(tr.position_ned_m[-1, 0:2]) > 50.0  # it rolled along the runway


def test_fly_ends_the_cued_flight_at_the_impact(spiral: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.chdir(tmp_path)
    log = tmp_path / "spiral.csv"
    assert launch.main(["fly", "--maneuver", str(spiral), "--log", str(log)]) == 0
    err = [line for line in capsys.readouterr().err.splitlines() if "hit the ground" in line]
    assert len(err) == 1 and "the cued flight ends there" in err[0]
    meta = json.loads(log.with_suffix(".json").read_text())
    at = meta["summary"]["impact"]["at_s"]
    assert meta["flight"]["impact"]["at_s"] == at
    last = float(log.read_text().splitlines()[-1].split(",")[0])
    assert at - 0.05 <= last <= at + 1e-9  # the closed loop flew to the impact, not the maneuver's 45 s


def test_a_jsbsim_csv_that_ends_in_the_ground_is_replayed_to_the_impact(spiral: Path, tmp_path: Path) -> None:
    """JSBSim's own CSV output of the spiral (ground reactions and position on), as another program writes it."""
    out = tmp_path / "spiral-jsbsim.csv"
    directive = tmp_path / "output.xml"
    directive.write_text(f'<?xml version="1.0"?>\n<output name="{out}" type="CSV" rate="40">\n<rates> ON </rates>\n<position> ON </position>\n'
                         "<velocities> ON </velocities>\n<ground_reactions> ON </ground_reactions>\n"
                         "<property> accelerations/a-pilot-x-ft_sec2 </property>\n<property> accelerations/a-pilot-y-ft_sec2 </property>\n"
                         "<property> accelerations/a-pilot-z-ft_sec2 </property>\n</output>\n")  # fmt: skip
    with tempfile.TemporaryDirectory() as own, quiet_stdout():
        fdm = load_aircraft("c172x", own)
        fdm.set_output_directive(str(directive))
        fdm.enable_output()  # (load_aircraft disabled the outputs; the aircraft's own go into `own`)
        for k, v in {"ic/h-sl-ft": 4000.0, "ic/vc-kts": 100.0, "ic/lat-geod-deg": 0.0, "ic/long-gc-deg": 0.0, "propulsion/set-running": -1}.items():
            fdm[k] = v
        fdm.run_ic()
        fdm["simulation/do_simple_trim"] = 1
        aileron, rudder = fdm["fcs/aileron-cmd-norm"], fdm["fcs/rudder-cmd-norm"]
        for k in range(40 * 120):
            if k >= 120:
                fdm["fcs/aileron-cmd-norm"], fdm["fcs/rudder-cmd-norm"] = aileron + 0.3, rudder + 0.3
            fdm.run()
        del fdm
    tr = read_jsbsim_csv(out)
    impact = tr.meta["impact"]
    assert impact is not None and 15.0 < impact["at_s"] < 30.0 and tr.time_s[-1] == pytest.approx(impact["at_s"])
    assert any("hit the ground" in n for n in tr.meta["notes"])
