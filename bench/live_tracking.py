"""`python -m bench.live_tracking [--runs N]`: how well `live` tracks a real JSBSim stream, against
the offline fly of the very packets it got.

Per run (default 3): a `jsbsim --realtime` process flies `ROLL_SCRIPT` (a c172x trimmed at
altitude, banking right to about 45 deg for the last 9 s of 12, the aileron moved over 0.3 s as a
hand moves it: JSBSim's FG_RAMP) and streams it as net-FDM at 60 Hz on loopback to `run_live`
(DOB-SMC, the simulated rig-preset plant, a real-time 50 Hz clock), in this process. When the
sender has ended and the platform has parked, the packets it accepted (their arrival times
included) are flown offline (`launch.py replay` of the run's telemetry CSV). Printed:
- `live_tracking_ratio`: the live run's e_Max (attitude error) over the LIVE stretch (after
  JSBSim's trim and the blend to it) / the offline run's over the same stretch on its time axis,
  per run (the README's target, once a test's: <= 1.5);
- per run: both e_Max (deg), the packets accepted, and the live loop's timing (lateness p99 and
  max, missed deadlines).
Instantaneous steps of the aircraft's roll acceleration would reach a causal reference up to a
packet late, which the offline fly, interpolating between samples, does not see: with the aileron
stepped the ratio measured 1.11-1.48 (docs/live.md).
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
ROLL_SCRIPT = """<?xml version="1.0" encoding="UTF-8"?>
<runscript name="smp-flightsim live bench: a bank to the right">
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
END_S = 12.0
RATE_HZ = 60


def jsbsim_sender(folder: Path, port: int, script: str = ROLL_SCRIPT, end_s: float = END_S, rate_hz: int = RATE_HZ) -> subprocess.Popen[bytes]:
    """`jsbsim --realtime` flying `script` for `end_s`, its net-FDM (FLIGHTGEAR output) at `rate_hz` to 127.0.0.1:port."""
    import jsbsim

    path, directive = folder / "roll.xml", folder / "out.xml"
    path.write_text(script)
    directive.write_text(f'<output name="127.0.0.1" type="FLIGHTGEAR" protocol="UDP" port="{port}" rate="{rate_hz}">'
                         '<time type="simulation" resolution="1e-3"/></output>\n')  # fmt: skip
    return subprocess.Popen(["jsbsim", "--root", jsbsim.get_default_root_dir(), "--realtime", f"--logdirectivefile={directive}", f"--end={end_s:g}",
                             str(path)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip


def measure_once(folder: Path) -> dict[str, Any]:
    """One run (module docstring): the e_Max live and offline, their ratio, packets, loop timing."""
    from cueing.washout import WashoutParams
    from smp_flightsim.closedloop.platform import smp_platform
    from smp_flightsim.control.registry import make_controller
    from smp_flightsim.live.cueing import LiveCueing, Mode
    from smp_flightsim.live.run import run_live, warm_up, write_telemetry_csv
    from smp_flightsim.live.telemetry import UdpTelemetry
    from smp_flightsim.model.plant import PlantParams
    from smp_flightsim.model.uncertainty import preset
    from smp_flightsim.realtime.clock import RealtimeClock
    from smp_flightsim.runlog import read_run_log

    plant = PlantParams(uncertainty=preset("rig"))
    warm_up(make_controller("dob-smc"), plant, LiveCueing(0.02, WashoutParams(), smp_platform()))  # what `launch.py live` does first
    telemetry = UdpTelemetry(("127.0.0.1", 0))
    cueing = LiveCueing(0.02, WashoutParams(), smp_platform())
    try:
        sender = jsbsim_sender(folder, telemetry.address[1])
        try:
            ended = lambda t: "the sender ended" if sender.poll() is not None and t > 3.0 else ("timeout" if t > 60.0 else None)
            res = run_live(make_controller("dob-smc"), telemetry, cueing, plant, RealtimeClock(20_000_000), should_stop=ended)
        finally:
            sender.kill()
            sender.wait()
    finally:
        telemetry.close()
    if res.stop_reason != "the sender ended":
        raise RuntimeError(f"the live run ended with {res.stop_reason!r}")
    ev = cueing.events
    live_at = next(i for i, e in enumerate(ev) if e.mode == Mode.LIVE)
    live = (res.log.data["time_s"] > ev[live_at].t_s) & (res.log.data["time_s"] < ev[live_at + 1].t_s)
    tel, offline_log = folder / "live.telemetry.csv", folder / "offline.csv"
    write_telemetry_csv(tel, res.packets)
    offline_fly = subprocess.run([sys.executable, str(ROOT / "launch.py"), "replay", str(tel), "--log", str(offline_log), "--uncertainty", "rig"],
                                 capture_output=True, text=True, cwd=ROOT, check=False)  # fmt: skip
    if offline_fly.returncode != 0:
        raise RuntimeError(f"the offline fly of the telemetry failed: {offline_fly.stderr.strip()[-2000:]}")
    od = read_run_log(offline_log).data
    t_off = od["time_s"] + float(res.packets[0, 0])  # the offline run starts at the first packet
    offline = float(od["att_err_deg"][(t_off > ev[live_at].t_s) & (t_off < ev[live_at + 1].t_s)].max())
    online = float(res.log.data["att_err_deg"][live].max())
    loop = res.loop
    return {"ratio": online / offline, "e_max_live_deg": online, "e_max_offline_deg": offline, "packets": res.telemetry["accepted"],
            "loop_jitter_p99_ms": loop["jitter_p99_ms"], "loop_jitter_max_ms": loop["jitter_max_ms"], "missed_deadlines": loop["missed_deadlines"]}  # fmt: skip


def measure(runs: int = 3) -> dict[str, Any]:
    """`live_tracking_ratio` (per run, and its max) and each run's figures."""
    if shutil.which("jsbsim") is None:
        raise RuntimeError("the jsbsim console script is not installed")
    each = []
    for k in range(runs):
        with tempfile.TemporaryDirectory() as tmp:
            each.append(measure_once(Path(tmp)))
            print(f"run {k + 1}: ratio {each[-1]['ratio']:.3f}", file=sys.stderr, flush=True)
    ratios = [r["ratio"] for r in each]
    return {"live_tracking_ratio": ratios, "live_tracking_ratio_max": max(ratios), "live_tracking_ratio_median": float(np.median(ratios)), "runs": each}


def main() -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.live_tracking")
    ap.add_argument("--runs", type=int, default=3)
    print(json.dumps(measure(ap.parse_args().runs), indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
