"""The motion at the pilot's head and the perception report (`launch.py report`), and the viewer's
"Motion fidelity" folder."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import launch
from smp_flightsim.fidelity.motion import HeadMotion, head_motion, specific_force_at_head
from smp_flightsim.fidelity.report import FAA_DELAY_S, analyse, delay, headline
from smp_flightsim.model.params import GRAVITY_M_S2 as G
from smp_flightsim.runlog import read_run_log
from smp_flightsim.runlog.columns import CUE_FORCE
from tests.conftest import run_to_file

DT = 0.02


@pytest.fixture(scope="module")
def flights(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The three suite flights flown with the defaults (the phugoid and the dutch roll cut to 30 s),
    and a roll faster than the rig can follow."""
    folder = tmp_path_factory.mktemp("flights")
    out = {}
    for name, extra in (("phugoid", ["--duration", "30"]), ("dutch-roll", ["--duration", "30"]), ("loop", []), ("fighter-roll", [])):
        out[name] = folder / f"{name}.csv"
        assert launch.main(["fly", "--maneuver", name, "--log", str(out[name]), *extra]) == 0
    return out


def test_the_specific_force_at_the_head_is_gravity_tilted_plus_the_head_s_own_acceleration():
    s = math.sin(math.radians(30.0))
    c = math.cos(math.radians(30.0))
    still = specific_force_at_head(np.array([[1.0, 0, 0, 0]]), np.zeros((1, 3)), np.zeros((1, 3)), np.zeros((1, 3)))
    np.testing.assert_allclose(still, [[0.0, 0.0, G]], atol=1e-12)
    # 30 deg about body y (left): nose down, so gravity pulls forward along the body x axis
    nose_down = np.array([[math.cos(math.radians(15)), 0.0, math.sin(math.radians(15)), 0.0]])
    np.testing.assert_allclose(specific_force_at_head(nose_down, np.zeros((1, 3)), np.zeros((1, 3)), np.zeros((1, 3))), [[-s * G, 0.0, c * G]], atol=1e-12)
    # the head 0.5 m forward, spinning at 2 rad/s about z and speeding up at 3 rad/s^2, the centre accelerating 1 m/s^2 up
    f = specific_force_at_head(np.array([[1.0, 0, 0, 0]]), np.array([[0.0, 0.0, 1.0]]), np.array([[0.0, 0.0, 2.0]]), np.array([[0.0, 0.0, 3.0]]),
                               np.array([0.5, 0.0, 0.0]))  # fmt: skip
    np.testing.assert_allclose(f, [[-2.0, 1.5, G + 1.0]], atol=1e-12)  # centripetal -w^2 r, tangential alpha r


def test_the_platform_s_specific_force_follows_its_reference_on_a_flight(flights):
    """From the true velocity (differenced) against the reference's exact acceleration: apart only by
    the tracking error (measured 0.05-0.4 m/s^2 on these flights; a gravity sign or frame error is 20)."""
    for name in ("phugoid", "dutch-roll", "loop"):
        m = head_motion(read_run_log(flights[name]))
        assert np.max(np.abs(m.platform_force_m_s2 - m.reference_force_m_s2)) < 0.6
        np.testing.assert_allclose(np.median(np.linalg.norm(m.platform_force_m_s2, axis=1)), G, rtol=0.02)  # gravity, however tilted
        assert m.aircraft_force_m_s2 is not None and np.median(m.aircraft_force_m_s2[:, 2]) > 0.9 * G  # the aircraft's, turned forward-left-up


@pytest.mark.parametrize("shift_s", [0.0, 0.04, 0.15, 0.3])
def test_the_motion_delay_is_found_on_slow_and_fast_motion(shift_s):
    t = np.arange(0.0, 120.0, DT)
    rng = np.random.default_rng(1)
    for x in (np.sin(0.2 * t), np.sin(1.3 * t) + 0.5 * np.sin(4.0 * t + 1.0)):  # a phugoid's pace, and a dutch roll's
        y = np.interp(t - shift_s, t, x) + rng.normal(0.0, 0.02, len(t))
        assert delay(x, y, DT, 0.5) == pytest.approx(shift_s, abs=0.01)


def _synthetic(aircraft_rate: np.ndarray, platform_rate: np.ndarray, aircraft_force: np.ndarray, platform_force: np.ndarray) -> HeadMotion:
    t = np.arange(len(aircraft_rate)) * DT
    return HeadMotion(t, (0.0, 0.0, 0.0), aircraft_rate, aircraft_force, platform_rate, platform_force, aircraft_rate, platform_force)


def _pulses(n: int, amplitude: float) -> np.ndarray:
    t = np.arange(n) * DT
    return amplitude * (np.sin(2 * math.pi * t / 8.0) > 0.7) * np.sign(np.sin(2 * math.pi * t / 24.0))


def test_a_perfect_platform_has_no_error_a_reversed_one_only_false_cues_and_a_lone_one_spurious_cues():
    n = 3000
    rate = np.zeros((n, 3))
    rate[:, 0] = _pulses(n, math.radians(20.0))
    rest = np.tile([0.0, 0.0, G], (n, 1))
    force = rest.copy()
    force[:, 0] += _pulses(n, 1.5)
    same = analyse(_synthetic(rate, rate, force, force))
    for c in same.channels.values():
        assert c is not None and c.perceived_error_max == 0.0 and c.false_cue_s == 0.0 and c.spurious_cue_s == 0.0
    assert same.channels["roll"].delay_s == pytest.approx(0.0, abs=1e-9) and same.channels["yaw"].delay_s is None
    assert headline(same) == ["No delay above 150 ms, no reversed or spurious cue, and the specific force within 0.1 g."]

    reversed_rate = rate * np.array([-1.0, 1.0, 1.0])
    reversed_force = rest - (force - rest)
    rev = analyse(_synthetic(rate, reversed_rate, force, reversed_force))
    felt_roll = np.count_nonzero(np.abs(rev.series["roll"].aircraft_perceived) > math.radians(3.0)) * DT
    felt_surge = np.count_nonzero(np.abs(rev.series["surge"].aircraft_perceived) > 0.17) * DT
    assert felt_roll > 5.0 and felt_surge > 5.0
    assert rev.channels["roll"].false_cue_s == pytest.approx(felt_roll) and rev.channels["surge"].false_cue_s == pytest.approx(felt_surge)
    assert rev.channels["roll"].spurious_cue_s == 0.0 and rev.channels["heave"].false_cue_s == 0.0  # 1 g sitting still is no cue
    assert any(line.startswith("False (reversed) cues on roll") for line in headline(rev))

    lone = force.copy()
    lone[:, 1] += _pulses(n, 1.0)  # the platform sways, the aircraft does not
    spur = analyse(_synthetic(rate, rate, force, lone))
    assert spur.channels["sway"].spurious_cue_s > 1.0 and spur.channels["sway"].false_cue_s == 0.0
    assert any("Spurious cues" in line and "sway" in line for line in headline(spur))


def test_a_late_platform_is_over_the_faa_limit():
    n = 3000
    rate = np.zeros((n, 3))
    rate[:, 1] = math.radians(10.0) * np.sin(1.5 * np.arange(n) * DT)
    late = np.roll(rate, 10, axis=0)  # 200 ms
    force = np.tile([0.0, 0.0, G], (n, 1))
    r = analyse(_synthetic(rate, late, force, force))
    assert r.channels["pitch"].delay_s == pytest.approx(0.2, abs=0.01) and FAA_DELAY_S < 0.19
    assert headline(r)[0].startswith("Motion delay above FAA Part 60's 150 ms on pitch (200 ms)")


def test_a_log_without_the_aircraft_s_specific_force_reports_rotation_only_and_says_so(flights):
    log = read_run_log(flights["phugoid"])
    old = replace(log, data={k: v for k, v in log.data.items() if k not in CUE_FORCE})
    r = analyse(head_motion(old))
    assert r.channels["surge"] is None and r.channels["roll"] is not None
    assert "no aircraft specific force" in r.notes[0]


def test_a_live_log_is_reported_over_the_stretch_in_which_the_aircraft_is_known(flights):
    log = read_run_log(flights["dutch-roll"])
    data = dict(log.data)
    for c in [k for k in data if k.startswith("aircraft_")]:
        data[c] = data[c].copy()
        data[c][:100] = np.nan  # no telemetry yet
        data[c][1000:1010] = np.nan  # lost for a moment
    m = head_motion(replace(log, data=data))
    assert len(m.time_s) == 900 and m.time_s[0] == pytest.approx(2.0) and m.aircraft_force_m_s2 is not None
    r = analyse(m)
    assert "unknown in 110 rows" in r.notes[0] and "t = 2.00..19.98 s (900 of 1500 rows)" in r.notes[0]


@pytest.mark.parametrize("name", ["phugoid", "dutch-roll", "loop"])
def test_the_report_writes_one_static_page_its_figures_and_their_json(flights, name, capsys):
    out = flights[name].with_name(f"{name}.report")
    assert launch.main(["report", str(flights[name])]) == 0
    printed = capsys.readouterr().out
    assert "motion delay ms" in printed and str(out / "report.html") in printed
    page = (out / "report.html").read_text()
    assert "<table>" in page and page.count("data:image/png;base64,") == 4 and "<script" not in page and "src='http" not in page and "href" not in page
    doc = json.loads((out / "report.json").read_text())
    assert doc["format"] == "smp-flightsim-report" and set(doc["channels"]) == {"roll", "pitch", "yaw", "surge", "sway", "heave"}
    assert [f["name"] for f in doc["figures"]] == ["rates", "perceived-rates", "specific-force", "perceived-specific-force"]
    for f in doc["figures"]:
        assert (out / f"{f['name']}.png").stat().st_size > 10000
        assert all(len(s["y"]) == len(f["time_s"]) for p in f["panels"] for s in p["series"])
    heave = doc["channels"]["heave"]
    if name == "loop":  # ~8 g in the aircraft against gravity tilted on the platform
        assert heave["aircraft_peak"] > 3 * G and heave["raw_error_max"] > 3 * G
        assert any(s.startswith("Specific-force mismatch: on heave") for s in doc["headline"])
        assert doc["channels"]["pitch"]["delay_s"] is not None and abs(doc["channels"]["pitch"]["delay_s"]) < FAA_DELAY_S
    else:
        assert heave["raw_error_max"] < 0.1 * G
    assert launch.main(["report", str(flights[name])]) == 0  # an earlier report is rewritten


def test_bad_input_is_one_line_and_exit_2(tmp_path, flights, capsys):
    run_to_file(tmp_path / "scenario.csv")
    cases = [
        (["report", str(tmp_path / "scenario.csv")], "no aircraft motion"),
        (["report", str(tmp_path / "missing.csv")], "file not found"),
        (["report", str(flights["loop"]), "--head", "0,0"], "--head must be three numbers"),
        (["report", str(flights["loop"]), "--head", "0,0,2"], "within the 0.88 m sphere"),
        (["report", str(flights["loop"]), "--out", str(tmp_path)], "holds other files"),
    ]
    for argv, message in cases:
        assert launch.main(argv) == 2
        err = capsys.readouterr().err
        assert message in err and err.count("\n") == 1


def test_the_viewer_shows_the_open_log_s_report(flights, tmp_path):
    from smp_flightsim.viewer.server import Viewer

    flight = read_run_log(flights["loop"])
    viewer = Viewer(port=0, runs_dir=tmp_path)
    try:
        viewer.show_log(flight)
        panel = viewer.fidelity
        assert "Specific-force mismatch" in panel.summary.content and "| heave |" in panel.summary.content
        heave = panel.plots["heave"].data
        assert len(heave) == 5 and len(heave[0]) == flight.rows
        np.testing.assert_allclose(heave[1], flight.data["aircraft_fz_m_s2"])
        viewer.show_log(run_to_file(tmp_path / "scenario.csv"))
        assert panel.summary.content.startswith("No perception report for this log: the log has no aircraft motion")
        assert all(len(p.data[0]) == 0 for p in panel.plots.values())
    finally:
        viewer.stop()


def test_a_roll_the_rig_cannot_follow_is_a_cue_gap_not_a_motion_delay(flights):
    """The fighter roll (174 deg/s against the rig's 38): the platform lags the aircraft by far more
    than 150 ms, but that is the rotation stage's cut, which the report names; against its
    reference the platform is not late."""
    r = analyse(head_motion(read_run_log(flights["fighter-roll"])))
    roll = r.channels["roll"]
    assert roll is not None and roll.aircraft_peak > math.radians(150) and roll.platform_peak < math.radians(45)
    assert roll.delay_s is not None and abs(roll.delay_s) < 0.05
    assert delay(r.series["roll"].aircraft, r.series["roll"].platform, r.dt_s, 0.5) > FAA_DELAY_S  # what comparing with the aircraft would say
    assert any(n.startswith("the aircraft outran the platform (cue gap up to") for n in r.notes)
    assert not any(line.startswith("Motion delay above") for line in headline(r))


def test_a_flight_log_without_accelerations_reports_no_made_up_specific_force(tmp_path, capsys):
    t = np.arange(0.0, 30.0, 0.02)
    roll = 60.0 * np.sin(2 * math.pi * t / 10.0)
    src = tmp_path / "rolls.csv"
    src.write_text("time_s,roll_deg,pitch_deg,yaw_deg\n" + "".join(f"{a:.2f},{r:.6f},0,0\n" for a, r in zip(t, roll)))
    assert launch.main(["replay", str(src), "--log", str(tmp_path / "rolls-run.csv"), "--uncertainty", "none"]) == 0
    log = read_run_log(tmp_path / "rolls-run.csv")
    assert np.all(np.isnan(log.data["aircraft_fy_m_s2"])) and np.all(np.isfinite(log.data["aircraft_p_deg_s"]))
    assert launch.main(["report", str(tmp_path / "rolls-run.csv")]) == 0
    doc = json.loads((tmp_path / "rolls-run.report" / "report.json").read_text())
    assert doc["channels"]["sway"] is None and doc["channels"]["roll"] is not None
    assert any("no aircraft specific force (from a flight log without accelerations" in n for n in doc["notes"])
    assert sorted(p.name for p in (tmp_path / "rolls-run.report").iterdir()) == ["perceived-rates.png", "rates.png", "report.html", "report.json"]


def test_the_viewer_compares_two_open_logs_of_one_flight(flights, tmp_path):
    """The phugoid tilted, opened after the phugoid one to one: both side by side under the table;
    the loop opened next is another flight, and is not compared."""
    from smp_flightsim.viewer.server import Viewer

    tilted = tmp_path / "phugoid-tilt.csv"
    assert launch.main(["fly", "--maneuver", "phugoid", "--duration", "30", "--cueing", "tilt", "--log", str(tilted)]) == 0
    viewer = Viewer(port=0, runs_dir=tmp_path)
    try:
        viewer.show_log(read_run_log(flights["phugoid"]))
        assert "Against" not in viewer.fidelity.summary.content
        viewer.show_log(read_run_log(tilted))
        text = viewer.fidelity.summary.content
        assert f"**Against {flights['phugoid'].name}** (opened before: tilt / one-to-one)" in text
        assert "| surge | m/s^2 |" in text and "| specific force (vector) |" in text
        viewer.show_log(read_run_log(flights["loop"]))
        assert "Against" not in viewer.fidelity.summary.content
    finally:
        viewer.stop()
