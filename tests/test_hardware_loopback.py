"""The hardware path end to end on loopback: `fly --plant hardware` against `emulate-hardware`
running in its own process, in real time. These assert liveness and safety only (the flight
completes within the limits, the controlled stop is confirmed, losses are counted, signals, a
dead or missing rig, a wrong key); tracking accuracy is asserted in lock-step
(`test_hardware_lockstep.py`), where the machine's load cannot change it. The flights run on the
authenticated link (a key file made here) but for the old rig of version 1. They read a clock
(marked `realtime`): a flight stopped by a watchdog is flown again, once, on a fresh emulator, only
when the loops' own records show a stall that explains it (`conftest.stopped_by_stall`); without
them the stop fails the test. About 55 s of wall time for the whole file."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import launch
from smp_flightsim.hardware.auth import create_key_file
from smp_flightsim.hardware.safety import SafetyParams
from smp_flightsim.runlog import read_run_log
from tests.conftest import stopped_by_stall

ROOT = Path(__file__).resolve().parents[1]
POSE = ("x_m", "y_m", "z_m", "qw", "qx", "qy", "qz", "xdot_m_s", "p_deg_s")
KEYS: dict[str, Path] = {}


@pytest.fixture(scope="module", autouse=True)
def rig_keys(tmp_path_factory: pytest.TempPathFactory) -> None:
    """The rig's key file, and another one."""
    folder = tmp_path_factory.mktemp("keys")
    for name in ("rig", "other"):
        KEYS[name] = folder / f"{name}.key"
        create_key_file(KEYS[name])


def key_args(key: str | None) -> list[str]:
    return ["--insecure-no-key"] if key is None else ["--key-file", str(KEYS[key])]


@dataclass
class Emulator:
    port: int
    proc: subprocess.Popen[str]
    stderr: str = ""


@contextmanager
def emulator(*args: str, key: str | None = "rig") -> Iterator[Emulator]:
    """`launch.py emulate-hardware --port 0 ARGS` with the key (None: --insecure-no-key) in a
    subprocess, stopped (SIGTERM) on exit."""
    cmd = [str(ROOT / "launch.py"), "emulate-hardware", "--port", "0", *args, *key_args(key)]
    proc = subprocess.Popen([sys.executable, *cmd], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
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


def fly_args(port: int, seconds: float, log: Path, key: str | None) -> list[str]:
    return ["fly", "--maneuver", "dutch-roll", "--duration", str(seconds), "--plant", "hardware", "--hardware", f"127.0.0.1:{port}",
            "--log", str(log), *key_args(key)]  # fmt: skip


def cli_fly_on_rig(tmp_path: Path, port: int, seconds: float, name: str = "hw.csv", key: str | None = "rig") -> tuple[int, Path, dict]:
    log = tmp_path / name
    rc = launch.main(fly_args(port, seconds, log, key))
    return rc, log, json.loads(log.with_suffix(".json").read_text())


def fly_in_a_process(tmp_path: Path, port: int, seconds: float, name: str, key: str | None) -> subprocess.Popen[str]:
    """`launch.py fly` as `cli_fly_on_rig` flies it, in its own process (flown meanwhile)."""
    return subprocess.Popen([sys.executable, str(ROOT / "launch.py"), *fly_args(port, seconds, tmp_path / name, key)], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip


def assert_within_limits(log) -> None:
    s = SafetyParams()
    q = log.array(["q1_m", "q2_m", "q3_m"])
    assert np.all(q >= s.soft_min_m - 1e-3) and np.all(q <= s.soft_max_m + 1e-3)
    qa = log.array([f"qa{i}_rad_s" for i in range(1, 7)])  # the motor set-points sent
    assert np.all(np.abs(qa) <= s.mechanical.motor_rate_factors() * s.rate_limits() * (1 + 1e-6))


def on_fresh_emulators(fly: Callable[[Emulator, str], list[Any]], *args: str, key: str | None = "rig") -> tuple[list[Any], Emulator]:
    """`fly(emulator, tag)` against a fresh `emulate-hardware ARGS`: its flights, each a tuple whose
    last item is the flight's sidecar, and the emulator (stopped, its stats line in `stderr`).
    Flown once more, against another fresh emulator, only when a flight was stopped by a stall of
    the machine that the loops' own records explain (`conftest.stopped_by_stall`, which fails the
    test on a watchdog's stop without them, and on a stall of the flights flown again). Every
    flight stopped safely: the set-points at zero within 0.2 s, the drives' stop confirmed by the
    rig (a stalled one's is not asked: its rig may have stopped itself)."""
    for attempt in range(2):
        with emulator(*args, key=key) as emu:
            flights = fly(emu, f"a{attempt}-")
        stalled = [stopped_by_stall(f[-1]["summary"], emu.stderr, again=attempt == 1) for f in flights]  # every one judged
        if not any(stalled):
            for f in flights:
                stop = f[-1]["summary"]["stop"]
                assert stop["ramp_s"] <= 0.2 and stop["confirmed_by_rig"], stop
            return flights, emu
    raise AssertionError("unreachable: the flights flown again were judged above")


@pytest.mark.realtime
def test_dutch_roll_through_the_emulator_completes_safely(tmp_path, capsys):
    [(rc, path, meta)], emu = on_fresh_emulators(lambda emu, tag: [cli_fly_on_rig(tmp_path, emu.port, 4.0, f"{tag}hw.csv")])
    loop, stop = meta["summary"]["loop"], meta["summary"]["stop"]
    out = capsys.readouterr().out
    assert rc == 0 and meta["status"] == "complete" and meta["plant"] == "hardware" and meta["summary"]["protocol_version"] == 3, out
    hw = read_run_log(path)
    assert 200 - loop["missed_deadlines"] - 1 <= hw.rows <= 200 and np.all(np.isnan(hw.data["dk1"]))  # Delta_K is unknown on a rig
    np.testing.assert_array_equal(hw.array(list(POSE)), hw.array([f"meas_{a}" for a in POSE]))
    assert_within_limits(hw)
    assert loop["periods"] >= 200 and stop["reason"] is None and stop["confirmed_by_rig"] and stop["ramp_s"] <= 0.2
    assert "jitter p50" in out and "missed deadlines" in out
    assert "drive_enables 1," in emu.stderr and "protocol 3," in emu.stderr
    assert meta["hardware"]["authenticated"] and meta["hardware"]["key_id"] and KEYS["rig"].read_text().split()[1] not in path.with_suffix(".json").read_text()


@pytest.mark.realtime
def test_simulate_flies_the_identification_excitation_on_the_rig(tmp_path, capsys):
    """The bring-up's first flight: `simulate --scenario identification --plant hardware` (its first seconds)."""

    def fly(emu: Emulator, tag: str) -> list[Any]:
        log = tmp_path / f"{tag}ex.csv"
        rc = launch.main(["simulate", "--scenario", "identification", "--duration", "3", "--plant", "hardware", "--hardware",
                          f"127.0.0.1:{emu.port}", "--log", str(log), *key_args("rig")])  # fmt: skip
        return [(rc, log, json.loads(log.with_suffix(".json").read_text()))]

    [(rc, path, meta)], _ = on_fresh_emulators(fly)
    assert rc == 0 and meta["status"] == "complete" and meta["plant"] == "hardware" and meta["scenario"] == "identification"
    hw = read_run_log(path)
    assert hw.rows >= 150 - meta["summary"]["loop"]["missed_deadlines"] - 1
    assert_within_limits(hw)
    assert "on the rig at" in capsys.readouterr().out


@pytest.mark.realtime
def test_an_old_rig_of_protocol_version_1_is_flown_in_its_version(tmp_path):
    [(rc, path, meta)], emu = on_fresh_emulators(lambda emu, tag: [cli_fly_on_rig(tmp_path, emu.port, 2.0, f"{tag}hw.csv", key=None)],
                                                 "--protocol", "1", key=None)  # fmt: skip
    assert rc == 0 and meta["status"] == "complete" and meta["summary"]["protocol_version"] == 1, emu.stderr
    assert "protocol 1," in emu.stderr and "commands_dropped_version" in emu.stderr  # the first STOP went out in version 2
    assert_within_limits(read_run_log(path))


@pytest.mark.realtime
def test_one_emulator_serves_one_flight_after_another(tmp_path):
    def two(emu: Emulator, tag: str) -> list[Any]:  # the second from another port: taken once the first is silent
        return [cli_fly_on_rig(tmp_path, emu.port, 1.0, f"{tag}{name}.csv") for name in ("first", "second")]

    (first, second), emu = on_fresh_emulators(two)
    assert first[0] == 0 and second[0] == 0 and first[2]["status"] == second[2]["status"] == "complete", emu.stderr
    assert "drive_enables 2," in emu.stderr and "hellos_welcomed 2," in emu.stderr


@pytest.mark.realtime
def test_ten_percent_packet_loss_still_flies_and_is_counted(tmp_path, capsys):
    # a stall under load, not the losses, can trip a watchdog: 3 periods of feedback (15 packets) or 5 commands lost in a row
    [(rc, path, meta)], emu = on_fresh_emulators(lambda emu, tag: [cli_fly_on_rig(tmp_path, emu.port, 3.0, f"{tag}hw.csv")], "--drop", "0.1",
                                                 "--seed", "4")  # fmt: skip
    link = meta["summary"]["link"]
    assert rc == 0 and meta["status"] == "complete", capsys.readouterr()
    assert link["lost"] > 0.05 * link["accepted"]  # about 10 % of the feedback never arrived
    assert "lost" in capsys.readouterr().out
    assert_within_limits(read_run_log(path))
    assert "injected_drops" in emu.stderr and "injected_drops 0," not in emu.stderr


@pytest.mark.realtime
def test_a_dead_emulator_brings_a_controlled_stop_and_an_aborted_log(tmp_path, capsys):
    for attempt in range(2):
        with emulator("--die-after", "5") as emu:  # 5 s after its line: after the connect and the approach (1.5 s)
            t0 = time.monotonic()
            rc, path, meta = cli_fly_on_rig(tmp_path, emu.port, 20.0, f"a{attempt}-hw.csv")
            flown_s = time.monotonic() - t0
        # the death is the stop asked for (feedback lost once it died); a watchdog's stop before it only a stall may explain
        died_first = "feedback lost" in str(meta["reason"]) and flown_s >= 4.5
        if died_first or not stopped_by_stall(meta["summary"], emu.stderr, again=attempt == 1):
            break
    assert 4.5 <= flown_s < 15  # it flew until the emulator died, and not on blind
    assert emu.proc.returncode == 0 and "died after 5 s" in emu.stderr
    assert rc == 1 and meta["status"] == "aborted" and "feedback lost" in meta["reason"]
    stop = meta["summary"]["stop"]
    assert stop["ramp_s"] <= 0.2 and not stop["confirmed_by_rig"]
    log = read_run_log(path)
    assert 0 < log.rows < 1000
    assert_within_limits(log)
    assert "ABORTED" in capsys.readouterr().err


@pytest.mark.realtime
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_sigterm_and_ctrl_c_stop_the_rig_and_mark_the_log(tmp_path, sig):
    def signalled(emu: Emulator, tag: str) -> list[Any]:
        log = tmp_path / f"{tag}term.csv"
        fly = fly_in_a_process(tmp_path, emu.port, 10.0, log.name, "rig")
        deadline = time.monotonic() + 60
        while (not log.exists() or log.read_text().count("\n") < 50) and fly.poll() is None:  # flying for a second (or stopped: judged below)
            assert time.monotonic() < deadline
            time.sleep(0.2)
        if fly.poll() is None:
            fly.send_signal(sig)
        out, err = fly.communicate(timeout=10)
        return [(fly.returncode, out + err, json.loads(log.with_suffix(".json").read_text()))]

    [(rc, output, meta)], _ = on_fresh_emulators(signalled)
    assert rc == 1, output
    assert meta["status"] == "aborted" and meta["reason"] == f"interrupted by {sig.name}"
    assert meta["summary"]["stop"]["confirmed_by_rig"]


@pytest.mark.realtime
def test_no_rig_is_a_clear_abort(tmp_path, capsys):
    import socket

    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))  # a port nobody answers on
    port = s.getsockname()[1]
    keyed = fly_in_a_process(tmp_path, port, 5.0, "keyed.csv", "rig")  # both wait out their connect timeout (3 s) at once
    rc, path, meta = cli_fly_on_rig(tmp_path, port, 5.0, key=None)
    keyed.communicate(timeout=60)
    rc_key, meta_key = keyed.returncode, json.loads((tmp_path / "keyed.json").read_text())
    s.close()
    assert rc == 1 and meta["status"] == "aborted" and "no healthy feedback" in meta["reason"] and meta["rows"] == 0
    assert "protocol versions 2 and 1 tried" in meta["reason"]
    assert rc_key == 1 and meta_key["status"] == "aborted" and "no authenticated answer from 127.0.0.1" in meta_key["reason"]
    assert "no healthy feedback from 127.0.0.1" in capsys.readouterr().err


@pytest.mark.realtime
def test_a_wrong_key_is_one_line_exit_2_and_the_rig_never_enables(tmp_path, capsys):
    """The issue's done-when: a different key ends with one authentication error line and exit 2,
    the emulator never having enabled its drives; an unauthenticated outer loop gets nothing."""
    with emulator() as emu:
        rc, path, meta = cli_fly_on_rig(tmp_path, emu.port, 5.0, "wrong.csv", key="other")
        err = capsys.readouterr().err
        rc_none, _, meta_none = cli_fly_on_rig(tmp_path, emu.port, 2.0, "none.csv", key=None)
    assert rc == 2 and meta["status"] == "aborted" and meta["rows"] == 0
    assert err.count("\n") == 1 and err.startswith("error: authentication failed: the rig at 127.0.0.1") and "refused key" in err
    assert rc_none == 1 and "no healthy feedback" in meta_none["reason"]
    assert "drive_enables 0," in emu.stderr and "commands_accepted 0," in emu.stderr
    assert int(emu.stderr.split("hellos_rejected ")[1].split(",")[0]) >= 2  # the HELLO, sent again once at least
    assert "commands_dropped_unauthenticated" in emu.stderr  # the unauthenticated loop's STOPs, counted, taking nothing


@pytest.mark.parametrize(
    "args, message",
    [
        (["--plant", "hardware"], "needs --hardware HOST:PORT"),
        (["--plant", "hardware", "--hardware", "nowhere"], "expected HOST:PORT"),
        (["--hardware", "127.0.0.1:9"], "needs --plant hardware"),
        (["--plant", "hardware", "--hardware", "127.0.0.1:9", "--view"], "not available with --plant hardware"),
        (["--plant", "hardware", "--hardware", "127.0.0.1:9"], "the rig link needs the rig's key: --key-file PATH"),
        (["--plant", "hardware", "--hardware", "127.0.0.1:9", "--insecure-no-key", "--key-file", "k"], "exclude each other"),
        (["--key-file", "k"], "--key-file needs --plant hardware"),
        (["--insecure-no-key"], "--insecure-no-key needs --plant hardware"),
        (["--plant", "hardware", "--hardware", "127.0.0.1:9", "--key-file", "/nonexistent/k"], "cannot read key file /nonexistent/k"),
    ],
)
def test_hardware_arguments_are_checked(tmp_path, capsys, args, message):
    assert launch.main(["fly", "--log", str(tmp_path / "x.csv"), *args]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "x.csv").exists()


def test_emulator_arguments_are_checked(capsys):
    assert launch.main(["emulate-hardware", "--port", "0", "--drop", "2", "--insecure-no-key"]) == 2
    assert "--drop must be a fraction" in capsys.readouterr().err
    assert launch.main(["emulate-hardware", "--port", "0"]) == 2
    assert "the rig link needs the rig's key" in capsys.readouterr().err
    assert launch.main(["emulate-hardware", "--port", "0", "--protocol", "1", "--key-file", str(KEYS["rig"])]) == 2
    assert "takes no --key-file" in capsys.readouterr().err
