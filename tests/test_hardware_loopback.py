"""The hardware path end to end on loopback: `fly --plant hardware` against `emulate-hardware`
running in its own process, in real time (about 50 s of wall time for the whole file)."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

import launch
from aircraft.maneuver import resolve
from smp_flightsim.control.registry import make_controller
from smp_flightsim.flight import FlightSpec, fly_logged
from smp_flightsim.hardware.safety import SafetyParams
from smp_flightsim.runlog import read_run_log

ROOT = Path(__file__).resolve().parents[1]
POSE = ("x_m", "y_m", "z_m", "roll_deg", "pitch_deg", "yaw_deg")


@dataclass
class Emulator:
    port: int
    proc: subprocess.Popen[str]
    stderr: str = ""


@contextmanager
def emulator(*args: str) -> Iterator[Emulator]:
    """`launch.py emulate-hardware --port 0 ARGS` in a subprocess, stopped (SIGTERM) on exit."""
    proc = subprocess.Popen([sys.executable, str(ROOT / "launch.py"), "emulate-hardware", "--port", "0", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)  # fmt: skip
    assert proc.stdout is not None
    line = proc.stdout.readline()
    emu = Emulator(int(line.split("127.0.0.1:")[1].split()[0]) if "listening on 127.0.0.1:" in line else 0, proc)
    try:
        assert emu.port, line
        yield emu
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
        emu.stderr = proc.communicate(timeout=10)[1]


def fly_hardware(tmp_path: Path, port: int, seconds: float, name: str = "hw.csv") -> tuple[int, Path, dict]:
    log = tmp_path / name
    rc = launch.main(["fly", "--maneuver", "dutch-roll", "--duration", str(seconds), "--plant", "hardware",
                      "--hardware", f"127.0.0.1:{port}", "--log", str(log)])  # fmt: skip
    return rc, log, json.loads(log.with_suffix(".json").read_text())


def emax_measured(log) -> dict[str, float]:
    """e_Max per axis of the measured pose (what a rig can measure; on the rig log it is x)."""
    return {a: float(np.max(np.abs(log.data[f"meas_{a}"] - log.data[f"ref_{a}"]))) for a in POSE}


def assert_within_limits(log) -> None:
    s = SafetyParams()
    q = log.array(["q1_m", "q2_m", "q3_m"])
    assert np.all(q >= s.soft_min_m - 1e-3) and np.all(q <= s.soft_max_m + 1e-3)
    qa = log.array([f"qa{i}_rad_s" for i in range(1, 7)])
    assert np.all(np.abs(qa) <= s.mechanical.motor_rate_factors() * s.rate_limits() * (1 + 1e-6))


def test_dutch_roll_through_the_emulator_tracks_like_the_simulation(tmp_path, capsys):
    # A shared 2-core VM now and then stalls a whole process for tens of milliseconds (missed
    # deadlines, reported as such); the tracking claim is about a run that kept its deadlines,
    # so a flight with a missed deadline is flown again, twice at most.
    attempts = []
    with emulator() as emu:
        for k in range(3):
            rc, path, meta = fly_hardware(tmp_path, emu.port, 20.0, f"hw{k}.csv")
            attempts.append(meta["summary"]["loop"]["missed_deadlines"])
            if attempts[-1] == 0:
                break
    out = capsys.readouterr().out
    assert attempts[-1] == 0, f"every flight missed deadlines: {attempts}"
    assert rc == 0 and meta["status"] == "complete" and meta["plant"] == "hardware", out
    hw = read_run_log(path)
    assert hw.rows >= 990 and np.all(np.isnan(hw.data["dk1"]))  # the true Delta_K is unknown on a rig
    np.testing.assert_array_equal(hw.array(list(POSE)), hw.array([f"meas_{a}" for a in POSE]))
    assert_within_limits(hw)
    sim = fly_logged(FlightSpec(resolve("dutch-roll").with_overrides(duration_s=20.0)), make_controller("dob-smc"), tmp_path / "sim.csv")[0].log
    e_hw, e_sim = emax_measured(hw), emax_measured(sim)
    for axes in (POSE[3:], POSE[:3]):  # the run's e_Max (largest orientation e_Max, as `runs` lists it), and position's
        worst_hw, worst_sim = max(e_hw[a] for a in axes), max(e_sim[a] for a in axes)
        assert worst_hw <= 1.5 * worst_sim, (e_hw, e_sim, meta["summary"]["loop"])
    loop, stop = meta["summary"]["loop"], meta["summary"]["stop"]
    assert loop["periods"] >= 990 and stop["reason"] is None and stop["confirmed_by_rig"]
    assert "jitter p50" in out and "missed deadlines" in out


def test_one_emulator_serves_one_flight_after_another(tmp_path):
    with emulator() as emu:
        first = fly_hardware(tmp_path, emu.port, 3.0, "first.csv")
        second = fly_hardware(tmp_path, emu.port, 3.0, "second.csv")  # from another port: taken once the first is silent
    assert first[0] == 0 and second[0] == 0 and second[2]["status"] == "complete", emu.stderr


def test_ten_percent_packet_loss_still_flies_and_is_counted(tmp_path, capsys):
    with emulator("--drop", "0.1", "--seed", "4") as emu:
        rc, path, meta = fly_hardware(tmp_path, emu.port, 8.0)
    link = meta["summary"]["link"]
    assert rc == 0 and meta["status"] == "complete", capsys.readouterr()
    assert link["lost"] > 0.05 * link["accepted"]  # about 10 % of the feedback never arrived
    assert "lost" in capsys.readouterr().out
    assert_within_limits(read_run_log(path))
    assert "injected_drops" in emu.stderr and "injected_drops 0," not in emu.stderr


def test_a_dead_emulator_brings_a_controlled_stop_and_an_aborted_log(tmp_path, capsys):
    with emulator("--die-after", "6") as emu:
        t0 = time.monotonic()
        rc, path, meta = fly_hardware(tmp_path, emu.port, 20.0)
        assert time.monotonic() - t0 < 15  # it did not fly on blind
    assert emu.proc.returncode == 0 and "died after 6 s" in emu.stderr
    assert rc == 1 and meta["status"] == "aborted" and "feedback lost" in meta["reason"]
    stop = meta["summary"]["stop"]
    assert stop["ramp_s"] <= 0.2 and not stop["confirmed_by_rig"]
    log = read_run_log(path)
    assert 0 < log.rows < 1000
    assert_within_limits(log)
    assert "ABORTED" in capsys.readouterr().err


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_sigterm_and_ctrl_c_stop_the_rig_and_mark_the_log(tmp_path, sig):
    log = tmp_path / "term.csv"
    with emulator() as emu:
        fly = subprocess.Popen([sys.executable, str(ROOT / "launch.py"), "fly", "--maneuver", "dutch-roll", "--plant", "hardware",
                                "--hardware", f"127.0.0.1:{emu.port}", "--log", str(log)], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
        deadline = time.monotonic() + 60
        while not log.exists() or log.read_text().count("\n") < 50:  # flying for a second
            assert time.monotonic() < deadline and fly.poll() is None
            time.sleep(0.2)
        fly.send_signal(sig)
        out, err = fly.communicate(timeout=10)
    meta = json.loads(log.with_suffix(".json").read_text())
    assert fly.returncode == 1, out + err
    assert meta["status"] == "aborted" and meta["reason"] == f"interrupted by {sig.name}"
    assert meta["summary"]["stop"]["confirmed_by_rig"]


def test_no_rig_is_a_clear_abort(tmp_path, capsys):
    import socket

    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))  # a port nobody answers on
    port = s.getsockname()[1]
    rc, path, meta = fly_hardware(tmp_path, port, 5.0)
    s.close()
    assert rc == 1 and meta["status"] == "aborted" and "no healthy feedback" in meta["reason"] and meta["rows"] == 0
    assert "no healthy feedback from 127.0.0.1" in capsys.readouterr().err


@pytest.mark.parametrize(
    "args, message",
    [
        (["--plant", "hardware"], "needs --hardware HOST:PORT"),
        (["--plant", "hardware", "--hardware", "nowhere"], "expected HOST:PORT"),
        (["--hardware", "127.0.0.1:9"], "needs --plant hardware"),
        (["--plant", "hardware", "--hardware", "127.0.0.1:9", "--view"], "not available with --plant hardware"),
    ],
)
def test_hardware_arguments_are_checked(tmp_path, capsys, args, message):
    assert launch.main(["fly", "--log", str(tmp_path / "x.csv"), *args]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "x.csv").exists()


def test_emulator_arguments_are_checked(capsys):
    assert launch.main(["emulate-hardware", "--port", "0", "--drop", "2"]) == 2
    assert "--drop must be a fraction" in capsys.readouterr().err
