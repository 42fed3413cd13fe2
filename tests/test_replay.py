"""`launch.py replay` and `runs`: run logs, JSBSim CSV, simple flight CSV, crash safety, bad input."""

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

import launch
from smp_flightsim.runlog import read_run_log, sidecar_path

ROOT = Path(__file__).resolve().parents[1]


def _cli(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(ROOT / "launch.py"), *args], capture_output=True, text=True, cwd=cwd, timeout=600)


def _summary_block(stdout: str) -> list[str]:
    lines = stdout.splitlines()
    i = next(k for k, ln in enumerate(lines) if ln.startswith("errors over"))
    j = next(k for k, ln in enumerate(lines) if ln.startswith("limit hits"))
    return lines[i : j + 1]


OUTPUT_XML = """<?xml version="1.0"?>
<output name="{csv}" type="CSV" rate="40">
  <rates> ON </rates>
  <position> ON </position>
  <property> accelerations/a-pilot-x-ft_sec2 </property>
  <property> accelerations/a-pilot-y-ft_sec2 </property>
  <property> accelerations/a-pilot-z-ft_sec2 </property>
</output>
"""


@pytest.fixture(scope="module")
def jsbsim_csv(tmp_path_factory) -> Path:
    """A CSV written by JSBSim's own <output type="CSV"> directive (a rudder doublet on the c172x)."""
    import jsbsim

    folder = tmp_path_factory.mktemp("jsbsim")
    csv = folder / "flight.csv"
    (folder / "output.xml").write_text(OUTPUT_XML.format(csv=csv))
    script = f"""
import jsbsim, os
jsbsim.FGJSBBase().debug_lvl = 0
fdm = jsbsim.FGFDMExec(None)
fdm.load_model("c172x")
fdm.set_output_filename(0, os.devnull)
assert fdm.set_output_directive({str(folder / 'output.xml')!r})
fdm["ic/h-sl-ft"] = 4000; fdm["ic/vc-kts"] = 100; fdm["propulsion/set-running"] = -1
fdm.run_ic(); fdm["simulation/do_simple_trim"] = 1
while fdm["simulation/sim-time-sec"] < 12:
    t = fdm["simulation/sim-time-sec"]
    fdm["fcs/rudder-cmd-norm"] = 0.1 if 1 <= t < 1.5 else (-0.1 if 1.5 <= t < 2 else 0.0)
    fdm.run()
"""
    subprocess.run([sys.executable, "-c", script], cwd=folder, check=True, capture_output=True, timeout=120)
    del jsbsim
    return csv


def test_replay_jsbsim_csv_made_by_jsbsim(jsbsim_csv, tmp_path):
    assert jsbsim_csv.read_text().startswith("Time,")
    out = tmp_path / "replayed.csv"
    r = _cli("replay", str(jsbsim_csv), "--log", str(out))
    assert r.returncode == 0, r.stderr
    assert "jsbsim-csv" in r.stdout and "40 Hz" in r.stdout
    log = read_run_log(out)
    assert log.meta["status"] == "complete" and log.meta["flight_log_format"] == "jsbsim-csv"
    assert np.ptp(log.data["ref_yaw_deg"]) > 0.5  # the doublet's yaw motion reached the platform
    assert log.data["time_s"][-1] > 11.0


def test_replay_simple_flight_csv(tmp_path):
    t = np.arange(0, 20, 0.05)
    roll, pitch, yaw = 10 * np.sin(0.5 * t), 3 * np.sin(0.3 * t), (180 + 5 * t) % 360
    p = tmp_path / "simple.csv"
    rows = "\n".join(f"{a:.3f},{b:.5f},{c:.5f},{d:.5f}" for a, b, c, d in zip(t, roll, pitch, yaw))
    p.write_text("time_s,roll_deg,pitch_deg,yaw_deg\n" + rows + "\n")
    out = tmp_path / "o.csv"
    r = _cli("replay", str(p), "--controller", "i-smc", "--log", str(out))
    assert r.returncode == 0, r.stderr
    assert "rotation only" in r.stdout and "body rates in the log: from the attitude" in r.stdout
    log = read_run_log(out)
    assert np.ptp(log.data["ref_yaw_deg"]) == pytest.approx(5 * 19.95, rel=0.02)  # continuous through 360
    np.testing.assert_allclose(log.data["ref_r_deg_s"][40:-40], -5.0 * np.cos(np.radians(log.data["ref_pitch_deg"][40:-40])) * np.cos(np.radians(log.data["ref_roll_deg"][40:-40])), atol=0.4)


LOOP_SCRIPT = """
import jsbsim, os, sys
jsbsim.FGJSBBase().debug_lvl = 0
fdm = jsbsim.FGFDMExec(None)
fdm.load_model("f16")
fdm.set_output_filename(0, os.devnull)
assert fdm.set_output_directive(sys.argv[1])
fdm.set_dt(1 / 120)
fdm["ic/h-sl-ft"] = 10000; fdm["ic/vc-kts"] = 400; fdm["propulsion/set-running"] = -1
fdm.run_ic(); fdm["simulation/do_simple_trim"] = 1
base, throttle = fdm["fcs/elevator-cmd-norm"], fdm["fcs/throttle-cmd-norm"]
while fdm["simulation/sim-time-sec"] < 32:
    t = fdm["simulation/sim-time-sec"]
    pull = sum(0.125 for k in range(8) if 1.0 + 0.4 * k <= t < 27.6 - 0.25 * k)  # the built-in loop's inputs
    fdm["fcs/elevator-cmd-norm"] = base - pull
    fdm["fcs/throttle-cmd-norm"] = throttle + (0.55 if 1.0 <= t < 25.85 else 0.0)
    fdm.run()
"""


@pytest.mark.parametrize("attitude", ["quaternion", "euler"])
def test_replay_a_jsbsim_csv_of_a_loop_through_the_vertical(tmp_path, attitude):
    """JSBSim writes an f16 loop (pitch through +/-90 deg) as CSV; replay flies it end to end, from
    JSBSim's quaternion columns or, without them, from its Euler angles."""
    csv = tmp_path / "loop.csv"
    (tmp_path / "out.xml").write_text(OUTPUT_XML.format(csv=csv).replace('rate="40"', 'rate="60"'))
    subprocess.run([sys.executable, "-c", LOOP_SCRIPT, str(tmp_path / "out.xml")], cwd=tmp_path, check=True, capture_output=True, timeout=300)
    if attitude == "euler":
        lines = csv.read_text().splitlines()
        keep = [j for j, h in enumerate(lines[0].split(",")) if not h.startswith("Q(")]
        csv.write_text("\n".join(",".join(c for j, c in enumerate(ln.split(",")) if j in keep) for ln in lines) + "\n")
    out = tmp_path / "replayed.csv"
    r = _cli("replay", str(csv), "--log", str(out))
    assert r.returncode == 0, r.stderr
    assert ("attitude from the Euler angles" in r.stdout) == (attitude == "euler")
    log = read_run_log(out)
    assert log.data["ref_pitch_deg"].max() > 89 and log.data["ref_pitch_deg"].min() < -89
    assert log.data["att_err_deg"].max() < 1.0


def test_replay_a_flight_csv_with_quaternions_through_inverted(tmp_path):
    t = np.arange(0, 30, 0.02)
    rot = Rotation.from_rotvec(np.outer(np.radians(15.0) * t, [1.0, 0.0, 0.0]))  # a roll at 15 deg/s: more than a turn
    q = rot.as_quat(scalar_first=True)
    p = tmp_path / "q.csv"
    p.write_text("time_s,qw,qx,qy,qz,p_deg_s,q_deg_s,r_deg_s\n" + "".join(f"{a:.2f},{w:.17g},{x:.17g},{y:.17g},{z:.17g},15.0,0,0\n" for a, (w, x, y, z) in zip(t, q)))
    out = tmp_path / "o.csv"
    r = _cli("replay", str(p), "--log", str(out))
    assert r.returncode == 0, r.stderr
    log = read_run_log(out)
    np.testing.assert_allclose(log.data["ref_p_deg_s"], 15.0)
    assert np.ptp(np.unwrap(np.radians(log.data["ref_roll_deg"]))) > math.radians(400)
    assert log.data["att_err_deg"].max() < 1.0


def test_replay_of_a_run_log_prints_what_fly_printed(tmp_path):
    log = tmp_path / "fly.csv"
    fly = _cli("fly", "--maneuver", "dutch-roll", "--duration", "12", "--log", str(log))
    assert fly.returncode == 0, fly.stderr
    rep = _cli("replay", str(log))
    assert rep.returncode == 0, rep.stderr
    assert _summary_block(rep.stdout) == _summary_block(fly.stdout)


def test_refly_side_by_side(tmp_path):
    log = tmp_path / "run.csv"
    assert _cli("simulate", "--scenario", "friction", "--duration", "12", "--log", str(log)).returncode == 0
    out = tmp_path / "again.csv"
    r = _cli("replay", str(log), "--refly", "--log", str(out))
    assert r.returncode == 0, r.stderr
    assert "dob-smc (log)" in r.stdout and "dob-smc (re-flown)" in r.stdout
    a, b = read_run_log(log), read_run_log(out)
    np.testing.assert_allclose(a.data["roll_deg"], b.data["roll_deg"], atol=1e-6)  # same reference, plant and seed


def test_refly_with_an_euler_form_through_the_vertical_is_warned(tmp_path):
    log = tmp_path / "loop.csv"
    fly = _cli("fly", "--maneuver", "loop", "--duration", "12", "--log", str(log))
    assert fly.returncode == 0 and "warning" not in fly.stderr and "warnings" not in read_run_log(log).meta
    out = tmp_path / "again.csv"
    r = _cli("replay", str(log), "--refly", "--controller", "i-smc-euler", "--log", str(out))
    assert r.returncode == 0, r.stderr
    assert "warning: i-smc-euler is one of the paper's forms on ZYX Euler angles" in r.stderr
    assert "cannot track there" in read_run_log(out).meta["warnings"][0]


def test_runs_lists_the_folder(tmp_path):
    runs = tmp_path / "runs"
    assert _cli("simulate", "--duration", "2", "--log", str(runs / "a.csv")).returncode == 0
    (runs / "stray.csv").write_text("x\n1\n")
    r = _cli("runs", str(runs))
    assert r.returncode == 0
    assert "sine-roll" in r.stdout and "dob-smc" in r.stdout and "complete" in r.stdout and "no sidecar" in r.stdout


def test_a_killed_fly_leaves_a_replayable_log(tmp_path):
    log = tmp_path / "killed.csv"
    proc = subprocess.Popen([sys.executable, str(ROOT / "launch.py"), "fly", "--duration", "600", "--log", str(log)], cwd=tmp_path,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            if log.exists() and log.read_bytes().count(b"\n") > 400:
                break
            time.sleep(0.05)
        else:
            pytest.fail("the run did not write 400 rows in time")
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    assert json.loads(sidecar_path(log).read_text())["status"] == "running"
    back = read_run_log(log)
    assert back.rows >= 399 and np.all(np.isfinite(back.data["roll_deg"]))
    r = _cli("replay", str(log))
    assert r.returncode == 0 and "did not complete" in r.stderr and "roll" in r.stdout


# --- bad input ---------------------------------------------------------------------------------

GOOD_SIMPLE = "time_s,roll_deg,pitch_deg,yaw_deg,fx_m_s2,fy_m_s2,fz_m_s2\n" + "".join(
    f"{0.05 * k:.2f},{math.sin(0.1 * k):.4f},0.5,10.0,0.1,0.0,-9.81\n" for k in range(80)
)


def _replay_in_process(path: Path, out: Path, capsys) -> tuple[int, str]:
    code = launch.main(["replay", str(path), "--log", str(out)])
    err = capsys.readouterr().err
    return code, err


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (b"", "empty file"),
        (b"time_s,roll_deg,pitch_deg,yaw_deg\n", "header only"),
        (b"time_s,roll_deg,roll_deg,yaw_deg\n0,1,2,3\n", "unrecognised format"),
        (b"time_s,roll_deg,pitch_deg,yaw_deg,yaw_deg\n0,1,2,3,4\n", "duplicated column"),
        (GOOD_SIMPLE.replace("0.5,10.0", "abc,10.0", 1).encode(), ":2: column pitch_deg: not a number"),
        (GOOD_SIMPLE.replace("0.5,10.0", "nan,10.0", 1).encode(), "not finite"),
        (GOOD_SIMPLE.replace("0.5,10.0", "inf,10.0", 1).encode(), "not finite"),
        (GOOD_SIMPLE.replace("0.10,", "0.00,", 1).encode(), "time_s does not increase"),
        (GOOD_SIMPLE.replace("-9.81", "-9.81e9", 1).encode(), "beyond any plausible value"),
        (b"\x00\x01\x02\xff\xfe garbage", "binary"),
        (GOOD_SIMPLE.replace(",-9.81\n", "\n", 1).encode(), "cells, expected 7"),
        (b"time_s,qw,qx,qy,qz\n0,1,0,0,0\n0.1,0.5,0,0,0\n0.2,1,0,0,0\n", ":3: the attitude quaternion has norm 0.5"),
        (b"time_s,roll_deg\n0,1\n", "unrecognised format"),
    ],
)
def test_bad_flight_files(tmp_path, capsys, content, message):
    p = tmp_path / "bad.csv"
    p.write_bytes(content)
    out = tmp_path / "out.csv"
    code, err = _replay_in_process(p, out, capsys)
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1 and str(p) in err
    assert not out.exists() and not sidecar_path(out).exists()


def test_bad_sidecars(tmp_path, capsys):
    log = tmp_path / "run.csv"
    assert launch.main(["simulate", "--duration", "1", "--log", str(log)]) == 0
    capsys.readouterr()
    side = sidecar_path(log)
    meta = json.loads(side.read_text())
    for text, message in [("{broken", "not valid JSON"), (json.dumps(meta | {"format": "other"}), "not an smp-flightsim-log"),
                          (json.dumps(meta | {"version": 7}), "unsupported log version 7")]:  # fmt: skip
        side.write_text(text)
        code, err = _replay_in_process(log, tmp_path / "o.csv", capsys)
        assert code == 2 and message in err and len(err.strip().splitlines()) == 1


def _mutations() -> st.SearchStrategy[bytes]:
    lines = GOOD_SIMPLE.splitlines()

    def cell(k: int, j: int, token: str) -> bytes:
        rows = [ln.split(",") for ln in lines]
        rows[k][j] = token
        return ("\n".join(",".join(r) for r in rows) + "\n").encode()

    bad_token = st.sampled_from(["abc", "nan", "inf", "-inf", "", "1e400", "0x1", "1,2", "9e99", "--1"])
    return st.one_of(
        st.builds(cell, st.integers(1, len(lines) - 1), st.integers(0, 6), bad_token),
        st.builds(lambda k: ("\n".join(lines[:1] + lines[1:k][::-1]) + "\n").encode(), st.integers(3, len(lines))),  # time reversed
        st.builds(lambda n: "\n".join(lines[:1] + lines[1:n]).encode() if n < 2 else b"", st.integers(0, 1)),
        st.builds(lambda drop: ("\n".join(",".join(c for i, c in enumerate(ln.split(",")) if i != drop) for ln in lines[:1]) + "\n" + "\n".join(lines[1:]) + "\n").encode(), st.integers(0, 6)),
        st.binary(min_size=1, max_size=200).map(lambda b: b"\x00" + b),
        st.builds(lambda k: ("\n".join(lines[:k] + [lines[k] + ",7"] + lines[k + 1 :]) + "\n").encode(), st.integers(1, len(lines) - 1)),
    )


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(content=_mutations())
def test_fuzzed_flight_files_are_rejected_cleanly(tmp_path, capsys, content):
    p = tmp_path / "fuzz.csv"
    p.write_bytes(content)
    out = tmp_path / "fuzz-out.csv"
    code, err = _replay_in_process(p, out, capsys)
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1 and err.startswith("error: ") and "Traceback" not in err
    assert not out.exists() and not sidecar_path(out).exists()


def test_an_outside_log_rolling_at_200_deg_s_replays_within_the_limits(tmp_path):
    """An outside flight log far beyond the rig's rates: the feasible reference keeps every drive
    within its limits, the cue gap is reported and warned about, and replaying the run log (and
    re-flying it) says the same and keeps the aircraft's columns."""
    t = np.arange(0, 12, 0.02)
    p_deg_s = np.interp(t, [0, 1, 1.3, 4, 4.3, 12], [0, 0, 200, 200, 0, 0])
    rot = Rotation.from_rotvec(np.outer(np.radians(np.cumsum(p_deg_s) * 0.02), [1.0, 0.0, 0.0]))
    q = rot.as_quat(scalar_first=True)
    src = tmp_path / "aerobatic.csv"
    src.write_text("time_s,qw,qx,qy,qz,p_deg_s,q_deg_s,r_deg_s\n"
                   + "".join(f"{a:.2f},{w:.17g},{x:.17g},{y:.17g},{z:.17g},{pd:.6g},0,0\n" for a, (w, x, y, z), pd in zip(t, q, p_deg_s)))  # fmt: skip
    out = tmp_path / "o.csv"
    r = _cli("replay", str(src), "--uncertainty", "none", "--log", str(out))
    assert r.returncode == 0, r.stderr
    assert "warning: the aircraft outran the platform (roll 200 deg/s against" in r.stderr
    assert "cue gap (aircraft -> platform reference): max" in r.stdout and "limit hits (control steps): none" in r.stdout
    log = read_run_log(out)
    summary = log.meta["summary"]
    assert summary["limit_rows"] == {} and summary["cue_gap"]["max_deg"] > 90.0 and summary["cue_gap"]["closed_in_s"] is not None
    assert summary["aircraft_rates"]["roll"]["peak_deg_s"] == pytest.approx(200.0, rel=0.01)
    assert np.nanmax(log.data["cue_gap_deg"]) == pytest.approx(summary["cue_gap"]["max_deg"], rel=1e-9)
    assert np.nanmax(np.abs(log.data["aircraft_p_deg_s"])) == pytest.approx(200.0, rel=0.01)
    assert np.nanmax(np.abs(log.data["ref_p_deg_s"])) < 40.0 and log.data["att_err_deg"].max() < 1.0
    again = _cli("replay", str(out))
    assert again.returncode == 0 and "warning: the aircraft outran the platform" in again.stderr
    assert _summary_block(again.stdout) == _summary_block(r.stdout)
    refly = tmp_path / "refly.csv"
    assert _cli("replay", str(out), "--refly", "--log", str(refly)).returncode == 0
    np.testing.assert_allclose(read_run_log(refly).data["cue_gap_deg"], log.data["cue_gap_deg"], atol=1e-9)
