"""`launch.py live` in real time: a real JSBSim process as the sender, the command with its
signals and its errors, and the rig through the emulator.

These read a clock: they assert liveness and safety with bounds that hold on a loaded machine.
The one accuracy check compares the live run with the offline fly of the very packets it got
(their arrival times included), so both sides see the same inputs.
"""

from __future__ import annotations

import json
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import jsbsim
import numpy as np
import pytest

from cueing.washout import WashoutParams
from smp_flightsim.closedloop.platform import smp_platform
from smp_flightsim.commands.replay import ReplayArgs
from smp_flightsim.commands.replay import run as replay
from smp_flightsim.control.registry import make_controller
from smp_flightsim.live.cueing import LiveCueing, Mode
from smp_flightsim.live.run import fly_live, warm_up, write_telemetry_csv
from smp_flightsim.live.sender import send_realtime, sine_roll_samples
from smp_flightsim.live.telemetry import UdpTelemetry
from smp_flightsim.model.plant import PlantParams
from smp_flightsim.model.uncertainty import preset
from smp_flightsim.realtime.clock import RealtimeClock
from smp_flightsim.runlog import RunLogWriter, read_run_log, sidecar_path

ROOT = Path(__file__).resolve().parents[1]
LAUNCH = [sys.executable, str(ROOT / "launch.py")]

# a c172x trimmed at altitude banking right (to about 45 deg) for the last 9 s of 12, the aileron moved as a hand moves it
# (JSBSim's FG_RAMP over 0.3 s; instantaneous steps of the aircraft's roll acceleration reach a causal reference up to a
# packet late, which the offline fly, interpolating between samples, does not see: with them the ratio below measured
# 1.11-1.48 over three runs, see the README)
ROLL_SCRIPT = """<?xml version="1.0" encoding="UTF-8"?>
<runscript name="smp-flightsim live test: a bank to the right">
  <use aircraft="c172x" initialize="reset01"/>
  <run start="0.0" end="12" dt="0.00833333">
    <event name="Engine start">
      <condition>simulation/sim-time-sec ge 0.25</condition>
      <set name="fcs/throttle-cmd-norm" value="0.65"/>
      <set name="fcs/mixture-cmd-norm" value="0.87"/>
      <set name="propulsion/magneto_cmd" value="3"/>
      <set name="propulsion/starter_cmd" value="1"/>
    </event>
    <event name="Trim">
      <condition>simulation/sim-time-sec ge 0.5</condition>
      <set name="simulation/do_simple_trim" value="0"/>
    </event>
    <event name="Roll right">
      <condition>simulation/sim-time-sec ge 3.0</condition>
      <set name="fcs/aileron-cmd-norm" value="0.15" action="FG_RAMP" tc="0.3"/>
    </event>
    <event name="Ease off">
      <condition>simulation/sim-time-sec ge 5.0</condition>
      <set name="fcs/aileron-cmd-norm" value="-0.15" action="FG_RAMP" tc="0.3"/>
    </event>
  </run>
</runscript>
"""


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _jsbsim_sender(tmp_path: Path, port: int) -> subprocess.Popen[bytes]:
    script, directive = tmp_path / "roll.xml", tmp_path / "out.xml"
    script.write_text(ROLL_SCRIPT)
    directive.write_text(f'<output name="127.0.0.1" type="FLIGHTGEAR" protocol="UDP" port="{port}" rate="60">'
                         '<time type="simulation" resolution="1e-3"/></output>\n')  # fmt: skip
    return subprocess.Popen(["jsbsim", "--root", jsbsim.get_default_root_dir(), "--realtime", f"--logdirectivefile={directive}", "--end=12",
                             str(script)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip


@pytest.mark.skipif(shutil.which("jsbsim") is None, reason="the jsbsim console script is not installed")
def test_a_jsbsim_process_streams_to_live_the_log_replays_and_tracks_within_1_5x_of_the_offline_fly(tmp_path):
    plant = PlantParams(uncertainty=preset("rig"))
    warm_up(make_controller("dob-smc"), plant, LiveCueing(0.02, WashoutParams(), smp_platform()))  # what `launch.py live` does first
    telemetry = UdpTelemetry(("127.0.0.1", 0))
    cueing = LiveCueing(0.02, WashoutParams(), smp_platform())
    path = tmp_path / "live.csv"
    try:
        sender = _jsbsim_sender(tmp_path, telemetry.address[1])
        try:
            ended = lambda t: "the sender ended" if sender.poll() is not None and t > 3.0 else ("timeout" if t > 60.0 else None)  # noqa: E731
            with RunLogWriter(path, {"plant": "sim", "maneuver": "live", "scenario": None, "controller": {"name": "dob-smc"}}) as w:
                res = fly_live(make_controller("dob-smc"), telemetry, cueing, plant, RealtimeClock(20_000_000), on_row=w.write, should_stop=ended)
                w.close("complete", reason=res.stop_reason)
        finally:
            sender.kill()
            sender.wait()
    finally:
        telemetry.close()
    assert res.stop_reason == "the sender ended", res.stop_reason
    assert res.telemetry["accepted"] >= 600, res.telemetry
    ev = cueing.events
    live_at = next(i for i, e in enumerate(ev) if e.mode == Mode.LIVE)
    # JSBSim's trim at 0.5 s of its flight steps the attitude: the supervisor blends to it (a second resume) before it is live
    assert ev[0].mode == Mode.RESUMING and all(e.mode == Mode.RESUMING and "jumped" in e.reason for e in ev[1:live_at]), ev
    assert [e.mode for e in ev[live_at:]][-2:] == [Mode.PARKING, Mode.PARKED], ev  # the sender's end: hold, park
    assert res.telemetry["accepted"] >= 600 and res.telemetry["accepted"] + sum(res.telemetry[k] for k in ("size", "version", "non-finite")) <= 725
    # the platform banked with the aircraft
    live = (res.log.data["time_s"] > ev[live_at].t_s) & (res.log.data["time_s"] < ev[live_at + 1].t_s)
    assert float(np.max(res.log.data["roll_deg"][live])) > 30.0
    log = read_run_log(path)
    assert log.rows == res.log.rows and replay(ReplayArgs(path)) == 0
    # the offline fly of the same packets (`launch.py replay` of the telemetry CSV)
    tel = tmp_path / "live.telemetry.csv"
    write_telemetry_csv(tel, res.packets)
    assert replay(ReplayArgs(tel, log=tmp_path / "offline.csv", uncertainty="rig")) == 0
    # over the same stretch: the live run's following (after JSBSim's trim and the blend) on the offline run's time axis
    od = read_run_log(tmp_path / "offline.csv").data
    t_off = od["time_s"] + float(res.packets[0, 0])  # the offline run starts at the first packet
    offline = float(od["att_err_deg"][(t_off > ev[live_at].t_s) & (t_off < ev[live_at + 1].t_s)].max())
    online = float(res.log.data["att_err_deg"][live].max())
    assert online <= 1.5 * offline, f"live e_Max {online:.4f} deg, offline {offline:.4f} deg"


def _start_live(tmp_path: Path, *extra: str) -> tuple[subprocess.Popen[str], int, Path]:
    port = _free_udp_port()
    log = tmp_path / "live.csv"
    proc = subprocess.Popen([*LAUNCH, "live", "--listen", f"127.0.0.1:{port}", "--log", str(log), *extra], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=ROOT)  # fmt: skip
    assert proc.stdout is not None
    for line in proc.stdout:
        if line.startswith("live: listening"):
            return proc, port, log
    pytest.fail(f"live did not start: {proc.communicate(timeout=30)}")


def test_the_command_follows_a_stream_and_sigterm_parks_and_closes_the_log_as_complete(tmp_path):
    proc, port, log = _start_live(tmp_path)
    try:
        send_realtime(sine_roll_samples(5.0, 60.0, 10.0, 0.3), ("127.0.0.1", port), time.monotonic_ns() + 200_000_000)
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert "ended: interrupted by SIGTERM" in out and "parked" in out
    meta = json.loads(sidecar_path(log).read_text())
    assert meta["status"] == "complete" and meta["reason"] == "interrupted by SIGTERM"
    live = meta["summary"]["live"]
    assert live["telemetry"]["accepted"] >= 250 and [e["mode"] for e in live["events"]][-2:] == ["parking", "parked"]
    lat = live["input_to_command_ms"]
    assert 0 < lat["n"] <= live["telemetry"]["accepted"] and 0.0 < lat["p50"] <= lat["p99"] <= lat["max"]  # not those that waited for period 0
    assert np.loadtxt(log.with_name("live.telemetry.csv"), delimiter=",", skiprows=1).shape == (live["telemetry"]["accepted"], 11)
    assert read_run_log(log).rows > 250


def test_bad_input_is_one_line_and_exit_2(tmp_path):
    bad = subprocess.run([*LAUNCH, "live", "--listen", "nowhere"], capture_output=True, text=True, cwd=ROOT)
    assert bad.returncode == 2 and bad.stderr.strip().count("\n") == 0 and "--listen" in bad.stderr
    hw = subprocess.run([*LAUNCH, "live", "--plant", "hardware"], capture_output=True, text=True, cwd=ROOT)
    assert hw.returncode == 2 and "--hardware HOST:PORT" in hw.stderr
    nokey = subprocess.run([*LAUNCH, "live", "--plant", "hardware", "--hardware", "127.0.0.1:9"], capture_output=True, text=True, cwd=ROOT)
    assert nokey.returncode == 2 and "the rig link needs the rig's key" in nokey.stderr
    euler = subprocess.run([*LAUNCH, "live", "--plant", "hardware", "--hardware", "127.0.0.1:9", "--insecure-no-key", "--controller", "dob-smc-euler"],
                           capture_output=True, text=True, cwd=ROOT)  # fmt: skip
    assert euler.returncode == 2 and "refused" in euler.stderr and euler.stderr.strip().count("\n") == 0
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as busy:
        busy.bind(("127.0.0.1", 0))
        taken = subprocess.run([*LAUNCH, "live", "--listen", f"127.0.0.1:{busy.getsockname()[1]}", "--log", str(tmp_path / "x.csv")],
                               capture_output=True, text=True, cwd=ROOT, timeout=300)  # fmt: skip
    # after the first run's compile notice (on a fresh machine), one line, no traceback
    assert taken.returncode == 2 and taken.stderr.strip().splitlines()[-1].startswith("error: cannot listen on") and "Traceback" not in taken.stderr


def test_live_on_the_rig_through_the_emulator_parks_then_stops_the_drives(tmp_path):
    """A stall of this shared 2-core VM that holds the loop past the rig's 100 ms watchdog (seen
    once: 86 ms late, 4 missed deadlines) rightly stops the run; such a run must have stopped safely
    (asserted) and is flown again, once; the claim is that an unstalled run parks and completes."""
    key = tmp_path / "rig.key"
    assert subprocess.run([*LAUNCH, "key-file", str(key)], capture_output=True, cwd=ROOT).returncode == 0
    emu = subprocess.Popen([*LAUNCH, "emulate-hardware", "--port", "0", "--key-file", str(key)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                           text=True, cwd=ROOT)  # fmt: skip
    try:
        assert emu.stdout is not None
        line = emu.stdout.readline()
        rig = line.split("listening on ")[1].split()[0]
        for attempt in range(2):
            folder = tmp_path / f"run{attempt}"
            folder.mkdir()
            proc, port, log = _start_live(folder, "--plant", "hardware", "--hardware", rig, "--key-file", str(key))
            try:
                send_realtime(sine_roll_samples(4.0, 60.0, 10.0, 0.3), ("127.0.0.1", port), time.monotonic_ns() + 3_000_000_000)  # after the approach
                proc.send_signal(signal.SIGINT)
                out, err = proc.communicate(timeout=60)
            finally:
                if proc.poll() is None:
                    proc.kill()
            stalled = proc.returncode == 1 and ("watchdog tripped" in err or "feedback lost" in err)
            if not stalled:
                break
            stop = json.loads(sidecar_path(log).read_text())["summary"]["stop"]
            assert stop["ramp_s"] <= 0.2, stop  # stopped safely all the same
            time.sleep(1.5)  # the emulator takes the next flight once this one has been silent for 1 s
    finally:
        emu.send_signal(signal.SIGTERM)
        emu.communicate(timeout=10)
    assert proc.returncode == 0, err + out
    meta = json.loads(sidecar_path(log).read_text())
    s = meta["summary"]
    assert meta["status"] == "complete" and meta["plant"] == "hardware"
    assert s["stop"]["reason"] is None and s["stop"]["confirmed_by_rig"]
    assert [e["mode"] for e in s["live"]["events"]][-2:] == ["parking", "parked"] and s["live"]["ended"] == "interrupted by SIGINT"
    assert s["live"]["telemetry"]["accepted"] >= 150
    assert read_run_log(log).rows > 100
