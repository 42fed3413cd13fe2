"""`python -m bench.live_cueing [--maneuver NAME] [--modes M,...] [--seeds N] [--replan S]`: the
cueing modes live, judged by what is perceived.

A built-in maneuver (default `turn`) flown in JSBSim, streamed as 60 Hz net-FDM packets into the
live loop (`live.run.run_live`: the supervisor, the streaming chain, dob-smc on the rig preset) on
simulated time, so that the run is what `launch.py live` flies without its wall clock; the
perceptual mode's plans solved inline (each there before its start: the numbers are the stream's,
not the planner's timing). Each run judged by the report (`fidelity.report`) over its live stretch;
per mode the mean over the seeds of the perceived sway and surge error RMS and spurious seconds,
heave RMS, the vector RMS, the largest perceived rate errors (deg/s) and the largest tilt (deg).
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import replace

import numpy as np

FIGURES = ("sway_rms", "sway_spurious_s", "surge_rms", "surge_spurious_s", "heave_rms", "vector_rms", "roll_max_deg_s", "pitch_max_deg_s",
           "yaw_max_deg_s", "tilt_max_deg", "notes")  # fmt: skip


def fly(maneuver: str, mode: str, seed: int, replan_s: float | None = None) -> dict[str, float]:
    from aircraft.maneuver import resolve
    from cueing.chain import Cueing
    from cueing.washout import WashoutParams
    from smp_flightsim.closedloop.flight import FlightSpec, prepare
    from smp_flightsim.closedloop.platform import smp_platform
    from smp_flightsim.control.registry import make_controller
    from smp_flightsim.fidelity.motion import head_motion
    from smp_flightsim.fidelity.report import analyse, force_error_rms
    from smp_flightsim.live.cueing import LiveCueing
    from smp_flightsim.live.netfdm import encode
    from smp_flightsim.live.run import run_live
    from smp_flightsim.live.sender import netfdm_samples
    from smp_flightsim.live.telemetry import ScriptedTelemetry
    from smp_flightsim.model.plant import PlantParams
    from smp_flightsim.model.uncertainty import preset
    from smp_flightsim.realtime.clock import SteppedClock

    tr = prepare(FlightSpec(resolve(maneuver))).trajectory
    stream = [(round((t + 0.1) * 1e9), encode(s), ("127.0.0.1", 1)) for t, s in netfdm_samples(tr, 60.0)]
    end_s = stream[-1][0] * 1e-9
    cueing = Cueing(mode)
    if replan_s is not None:
        cueing = replace(cueing, perceptual=replace(cueing.perceptual, replan_s=replan_s))
    live = LiveCueing(0.02, WashoutParams(), smp_platform(), cueing=cueing)
    clock = SteppedClock(20_000_000)
    res = run_live(make_controller("dob-smc"), ScriptedTelemetry(stream, clock.now_ns), live, PlantParams(uncertainty=preset("rig")), clock,
                   seed=seed, should_stop=lambda t: "the stream's end" if t >= end_s else None)  # fmt: skip
    r = analyse(head_motion(res.log))
    ch = r.channels
    return {"sway_rms": ch["sway"].perceived_error_rms, "sway_spurious_s": ch["sway"].spurious_cue_s, "surge_rms": ch["surge"].perceived_error_rms,
            "surge_spurious_s": ch["surge"].spurious_cue_s, "heave_rms": ch["heave"].perceived_error_rms, "vector_rms": force_error_rms(r) or math.nan,
            **{f"{a}_max_deg_s": math.degrees(ch[a].perceived_error_max) for a in ("roll", "pitch", "yaw")},
            "tilt_max_deg": float(np.nanmax(res.log.data["cue_tilt_deg"])), "notes": len(live.notes)}  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m bench.live_cueing", description=__doc__.split("\n\n")[0])
    p.add_argument("--maneuver", default="turn")
    p.add_argument("--modes", default="one-to-one,tilt,perceptual")
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--replan", type=float, default=None, metavar="S", help="the perceptual mode's replan_s (default its own, 0.5 s)")
    a = p.parse_args(argv)
    print(f"| {a.maneuver} live | " + " | ".join(FIGURES) + " |")
    print("|" + "---|" * (len(FIGURES) + 1))
    for mode in a.modes.split(","):
        runs = [fly(a.maneuver, mode, seed, a.replan) for seed in range(a.seeds)]
        print(f"| {mode} | " + " | ".join(f"{np.mean([r[k] for r in runs]):.3g}" for k in FIGURES) + " |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
