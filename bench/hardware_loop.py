"""`python -m bench.hardware_loop [--seconds S]`: the real-time outer loop's timing against the emulator.

Starts `launch.py emulate-hardware --port 0` and `launch.py fly --plant hardware` (phugoid,
DOB-SMC, S seconds, default 60) in their own processes on loopback, on the authenticated link
with a fresh key, and prints the loop's
timing from the run log's sidecar: lateness of each 50 Hz period after its deadline (p50, p99,
max) and missed deadlines, with the link's counts, the stop and the protocol version spoken.
"""

from __future__ import annotations

import argparse
import json
import signal
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]


def measure(seconds: float = 60.0) -> dict[str, Any]:
    """The loop summary (`periods`, `jitter_p50_ms`, `jitter_p99_ms`, `jitter_max_ms`,
    `missed_deadlines`), the link counts, the stop and the protocol version of one hardware flight
    against the emulator."""
    keys = tempfile.TemporaryDirectory()
    key = Path(keys.name) / "rig.key"
    subprocess.run([sys.executable, str(ROOT / "launch.py"), "key-file", str(key)], check=True, capture_output=True, cwd=ROOT)
    emu = subprocess.Popen([sys.executable, str(ROOT / "launch.py"), "emulate-hardware", "--port", "0", "--key-file", str(key)],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)  # fmt: skip
    try:
        assert emu.stdout is not None
        line = emu.stdout.readline()
        if "listening on 127.0.0.1:" not in line:
            raise RuntimeError(f"the emulator did not start: {line}")
        port = int(line.split("127.0.0.1:")[1].split()[0])
        with tempfile.TemporaryDirectory() as tmp:
            log = Path(tmp) / "hw.csv"
            fly = subprocess.run([sys.executable, str(ROOT / "launch.py"), "fly", "--plant", "hardware", "--hardware", f"127.0.0.1:{port}",
                                  "--duration", str(seconds), "--log", str(log), "--key-file", str(key)], capture_output=True, text=True, cwd=ROOT)  # fmt: skip
            if fly.returncode != 0:
                emu.send_signal(signal.SIGTERM)
                raise RuntimeError(f"the hardware flight failed (exit {fly.returncode}): {fly.stderr.strip()[-2000:]}\n"
                                   f"{fly.stdout.strip()[-1500:]}\nemulator: {emu.communicate(timeout=10)[1].strip()}")  # fmt: skip
            summary = json.loads(log.with_suffix(".json").read_text())["summary"]
    finally:
        if emu.poll() is None:
            emu.send_signal(signal.SIGTERM)
            emu.communicate(timeout=10)
        keys.cleanup()
    return summary["loop"] | {"link": summary["link"], "stop": summary["stop"], "protocol_version": summary["protocol_version"]}


def main() -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.hardware_loop")
    ap.add_argument("--seconds", type=float, default=60.0)
    res = measure(ap.parse_args().seconds)
    print(json.dumps(res, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
