"""`launch.py live` in real time: a real JSBSim process as the sender, the command with its
signals and its errors, and the rig through the emulator.

These read a clock (marked `realtime`): they assert liveness and safety with bounds that hold on a
loaded machine; how well a real JSBSim stream is tracked against the offline fly of the very
packets it sent is measured, not asserted: `python -m bench.live_tracking`. A run on the rig
stopped by a watchdog is flown again, once, only when the loops' own records show a stall that
explains it (`conftest.stopped_by_stall`); without them the stop fails the test.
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

import numpy as np
import pytest

import launch
from bench.live_tracking import ROLL_SCRIPT, jsbsim_sender
from cueing.washout import WashoutParams
from smp_flightsim.closedloop.platform import smp_platform
from smp_flightsim.control.registry import make_controller
from smp_flightsim.hardware.auth import create_key_file
from smp_flightsim.live.cueing import LiveCueing, Mode
from smp_flightsim.live.run import run_live, warm_up
from smp_flightsim.live.sender import send_realtime, sine_roll_samples
from smp_flightsim.live.telemetry import UdpTelemetry
from smp_flightsim.model.plant import PlantParams
from smp_flightsim.model.uncertainty import preset
from smp_flightsim.realtime.clock import RealtimeClock
from smp_flightsim.runlog import RunLogWriter, read_run_log, sidecar_path
from tests.conftest import stopped_by_stall

ROOT = Path(__file__).resolve().parents[1]
LAUNCH = [sys.executable, str(ROOT / "launch.py")]

# the bench's bank (bench.live_tracking), short: 3.5 s, the aileron moved at 1.5 s (during the blend to JSBSim's trim, live by about 2.7 s)
SHORT_END_S = 3.5
SHORT_ROLL = ROLL_SCRIPT.replace('end="12"', f'end="{SHORT_END_S:g}"').replace("ge 3.0", "ge 1.5").replace("ge 5.0", "ge 99")


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.mark.realtime
@pytest.mark.skipif(shutil.which("jsbsim") is None, reason="the jsbsim console script is not installed")
def test_a_jsbsim_process_streams_to_live_in_real_time_is_followed_and_its_end_holds_then_parks(tmp_path):
    """A real `jsbsim --realtime` process at 60 Hz: every packet taken, the platform banks with the
    aircraft, and the stream's end is a loss: hold, then park (the run is stopped once parking)."""
    assert SHORT_ROLL.count('end="3.5"') == SHORT_ROLL.count("ge 1.5") == SHORT_ROLL.count("ge 99") == 1  # the bench's script, shortened
    plant = PlantParams(uncertainty=preset("rig"))
    warm_up(make_controller("dob-smc"), plant, LiveCueing(0.02, WashoutParams(), smp_platform()))  # what `launch.py live` does first
    telemetry = UdpTelemetry(("127.0.0.1", 0))
    cueing = LiveCueing(0.02, WashoutParams(), smp_platform())
    path = tmp_path / "live.csv"
    try:
        sender = jsbsim_sender(tmp_path, telemetry.address[1], SHORT_ROLL, SHORT_END_S)
        try:
            parking = lambda: "parking" if sender.poll() is not None and cueing.events and cueing.events[-1].mode == Mode.PARKING else None
            timeout = lambda t: "timeout" if t > 60.0 else None
            with RunLogWriter(path, {"plant": "sim", "maneuver": "live", "scenario": None, "controller": {"name": "dob-smc"}}) as w:
                res = run_live(make_controller("dob-smc"), telemetry, cueing, plant, RealtimeClock(20_000_000), on_row=w.write, should_stop=timeout,
                               stop_now=parking)  # fmt: skip
                w.close("complete", reason=res.stop_reason)
            assert sender.wait(timeout=30) == 0
        finally:
            sender.kill()
            sender.wait()
    finally:
        telemetry.close()
    ev = cueing.events
    assert res.stop_reason == "parking", (res.stop_reason, ev)
    sent = 60 * SHORT_END_S + 1
    bad = sum(res.telemetry[k] for k in ("size", "version", "non-finite", "implausible"))
    assert 0.75 * sent <= res.telemetry["accepted"] and res.telemetry["accepted"] + bad <= sent + 5 and bad == 0, res.telemetry
    assert ev[0].mode == Mode.RESUMING and Mode.LIVE in [e.mode for e in ev], ev
    assert [e.mode for e in ev][-2:] == [Mode.HOLD, Mode.PARKING], ev  # the loss of the stream: hold, then park
    # the platform banked with the aircraft (to about 30 deg)
    t, roll = res.log.data["time_s"], res.log.data["roll_deg"]
    assert float(np.max(roll[t < ev[-2].t_s])) > 10.0
    log = read_run_log(path)
    assert log.rows == res.log.rows and launch.main(["replay", str(path)]) == 0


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


@pytest.mark.realtime
def test_the_command_follows_a_stream_and_sigterm_parks_and_closes_the_log_as_complete(tmp_path):
    proc, port, log = _start_live(tmp_path)
    try:
        send_realtime(sine_roll_samples(3.0, 60.0, 10.0, 0.3), ("127.0.0.1", port), time.monotonic_ns() + 200_000_000)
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
    assert live["telemetry"]["accepted"] >= 150 and [e["mode"] for e in live["events"]][-2:] == ["parking", "parked"]  # of 180 sent
    lat = live["input_to_command_ms"]
    assert 0 < lat["n"] <= live["telemetry"]["accepted"] and 0.0 < lat["p50"] <= lat["p99"] <= lat["max"]  # not those that waited for period 0
    assert np.loadtxt(log.with_name("live.telemetry.csv"), delimiter=",", skiprows=1).shape == (live["telemetry"]["accepted"], 11)
    assert read_run_log(log).rows > 150


def test_bad_input_is_one_line_and_exit_2(tmp_path):
    def live(*args: str) -> subprocess.Popen[str]:
        return subprocess.Popen([*LAUNCH, "live", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as busy:
        busy.bind(("127.0.0.1", 0))
        procs = [live("--listen", "nowhere"), live("--plant", "hardware"), live("--plant", "hardware", "--hardware", "127.0.0.1:9"),
                 live("--plant", "hardware", "--hardware", "127.0.0.1:9", "--insecure-no-key", "--controller", "dob-smc-euler"),
                 live("--listen", f"127.0.0.1:{busy.getsockname()[1]}", "--log", str(tmp_path / "x.csv"))]  # all at once
        outputs = [p.communicate(timeout=300) for p in procs]
    bad, hw, nokey, euler, taken = (subprocess.CompletedProcess(p.args, p.returncode, *o) for p, o in zip(procs, outputs, strict=True))
    assert bad.returncode == 2 and bad.stderr.strip().count("\n") == 0 and "--listen" in bad.stderr
    assert hw.returncode == 2 and "--hardware HOST:PORT" in hw.stderr
    assert nokey.returncode == 2 and "the rig link needs the rig's key" in nokey.stderr
    assert euler.returncode == 2 and "refused" in euler.stderr and euler.stderr.strip().count("\n") == 0
    # after the first run's compile notice (on a fresh machine), one line, no traceback
    assert taken.returncode == 2 and taken.stderr.strip().splitlines()[-1].startswith("error: cannot listen on") and "Traceback" not in taken.stderr


@pytest.mark.realtime
def test_live_on_the_rig_through_the_emulator_parks_then_stops_the_drives(tmp_path):
    """A run stopped by a watchdog is flown again, once, against a fresh emulator, only when a
    stall that explains it was recorded (`conftest.stopped_by_stall`: a stall of this shared 2-core
    VM that held the loop past the rig's 100 ms watchdog was seen once, 86 ms late with 4 missed
    deadlines); the claim is that an unstalled run parks and completes."""
    key = tmp_path / "rig.key"
    create_key_file(key)
    for attempt in range(2):
        folder = tmp_path / f"run{attempt}"
        folder.mkdir()
        emu = subprocess.Popen([*LAUNCH, "emulate-hardware", "--port", "0", "--key-file", str(key)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True, cwd=ROOT)  # fmt: skip
        try:
            assert emu.stdout is not None
            line = emu.stdout.readline()
            rig = line.split("listening on ")[1].split()[0]
            proc, port, log = _start_live(folder, "--plant", "hardware", "--hardware", rig, "--key-file", str(key))
            try:
                send_realtime(sine_roll_samples(2.5, 60.0, 10.0, 0.3), ("127.0.0.1", port), time.monotonic_ns() + 1_000_000_000)  # once flying
                proc.send_signal(signal.SIGINT)
                out, err = proc.communicate(timeout=60)
            finally:
                if proc.poll() is None:
                    proc.kill()
        finally:
            emu.send_signal(signal.SIGTERM)
            emu_err = emu.communicate(timeout=10)[1]
        assert sidecar_path(log).exists(), err + out
        meta = json.loads(sidecar_path(log).read_text())
        if not stopped_by_stall(meta["summary"], emu_err, again=attempt == 1):
            break
    assert proc.returncode == 0, err + out
    s = meta["summary"]
    assert meta["status"] == "complete" and meta["plant"] == "hardware"
    assert s["stop"]["reason"] is None and s["stop"]["confirmed_by_rig"] and s["stop"]["ramp_s"] <= 0.2
    assert [e["mode"] for e in s["live"]["events"]][-2:] == ["parking", "parked"] and s["live"]["ended"] == "interrupted by SIGINT"
    assert s["live"]["telemetry"]["accepted"] >= 100  # of 150 sent
    assert read_run_log(log).rows > 100
    assert "drive_enables 1," in emu_err
