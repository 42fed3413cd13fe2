"""`python -m bench.live_latency [--seconds S] [--rate HZ] [--cueing MODE]`: how late `launch.py live` is.

Starts `launch.py live` (simulated plant, DOB-SMC) in its own process on loopback and streams it,
from this process, net-FDM packets of an aircraft rolling `ROLL_AMPLITUDE_DEG` sin(2 pi
`ROLL_HZ` t) at a steady heading at HZ (default 60, JSBSim's usual rate) for S seconds, in real
time. Then, from the run's sidecar and log:
- `live_input_to_command_ms`: each packet's arrival -> the first command computed with it
  (p50, p99, max), as the live loop measured it;
- `live_motion_delay_ms`: the aircraft's motion -> the platform's: at each control period of the
  LIVE stretch where the roll rate is over half its peak, the delay tau that puts the platform's
  true roll on the aircraft's roll at the time of sending, phi(t - tau) = roll(t) (p50, p99, max;
  positive: the platform is behind). The wall times of the rows come from the clock both
  processes read (the monotonic clock; the run records its period 0 on it).
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
ROLL_AMPLITUDE_DEG = 10.0  # peak roll rate 19 deg/s: within what the rotation stage passes one to one (no cue gap)
ROLL_HZ = 0.3
START_DELAY_S = 1.0


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def measure(seconds: float = 20.0, rate_hz: float = 60.0, cueing: str = "one-to-one") -> dict[str, Any]:
    from smp_flightsim.live.run import percentiles_ms
    from smp_flightsim.live.sender import send_realtime, sine_roll_samples
    from smp_flightsim.runlog import read_run_log

    port = _free_udp_port()
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "live.csv"
        live = subprocess.Popen([sys.executable, str(ROOT / "launch.py"), "live", "--listen", f"127.0.0.1:{port}", "--log", str(log), "--cueing", cueing],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)  # fmt: skip
        try:
            assert live.stdout is not None
            for line in live.stdout:  # compiling (first run of a version) and warming up come first
                if line.startswith("live: listening"):
                    break
            else:
                raise RuntimeError(f"live did not start: {live.communicate(timeout=10)[1][-2000:]}")
            start_ns = time.monotonic_ns() + round(START_DELAY_S * 1e9)
            send_realtime(sine_roll_samples(seconds, rate_hz, ROLL_AMPLITUDE_DEG, ROLL_HZ), ("127.0.0.1", port), start_ns)
            time.sleep(0.5)
        finally:
            live.send_signal(signal.SIGINT)
            out, err = live.communicate(timeout=120)
        if live.returncode != 0:
            raise RuntimeError(f"live failed (exit {live.returncode}): {err[-2000:]}")
        run = read_run_log(log)
    s = run.meta["summary"]["live"]
    live_from = next(e["t_s"] for e in s["events"] if e["mode"] == "live")
    t = run.data["time_s"]
    wall_s = (s["clock_zero_monotonic_ns"] - start_ns) * 1e-9 + t  # rows on the sender's time axis
    w, a = 2 * math.pi * ROLL_HZ, ROLL_AMPLITUDE_DEG
    sel = (t >= live_from + 1.0) & (wall_s < seconds - 0.5) & (np.abs(np.cos(w * wall_s)) > 0.5)
    roll = run.data["roll_deg"][sel]
    # phi(t - tau) = roll: the branch of asin on the same side of the peak as t
    phase = w * wall_s[sel]
    x = np.arcsin(np.clip(roll / a, -1.0, 1.0))
    back = np.where(np.cos(phase) > 0, x, np.pi - x)
    tau = (phase - back + np.pi) % (2 * np.pi) - np.pi
    return {"live_input_to_command_ms": s["input_to_command_ms"], "live_motion_delay_ms": percentiles_ms(1e3 * tau / w),
            "packets": s["telemetry"]["accepted"], "rate_hz": rate_hz, "loop": run.meta["summary"]["loop"], "cueing_notes": len(s["cueing_notes"])}  # fmt: skip


def main() -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.live_latency")
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--rate", type=float, default=60.0, metavar="HZ")
    ap.add_argument("--cueing", default="one-to-one", choices=("one-to-one", "tilt", "perceptual"))
    a = ap.parse_args()
    print(json.dumps(measure(a.seconds, a.rate, a.cueing), indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
