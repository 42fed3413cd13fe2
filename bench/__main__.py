"""`python -m bench [--json FILE] [--quick]`: the speed table of issue 8.

Keys (more may be added):
  fly_realtime_factor       simulated s per wall s of `fly` (60 s phugoid, DOB-SMC, 1 kHz plant, log written), median of 5
  pipeline_over_jsbsim      that wall time / JSBSim's own time for the same 60 s flight (c172x at 120 Hz, bare fdm.run())
  controller_step_p50_us    estimator + DOB-SMC, one control step, over 10000 calls (and p99)
  plant_step_us             one 1 kHz plant step (rig preset), median over blocks of 1000 steps
  transport_delay_ms        per controller, reference -> platform response on sine-roll and the dutch roll (cross-correlation)
  paper_suite_s             wall time of `launch.py paper`
  solve_ivp_ratio           the same closed loop with scipy's solve_ivp between control steps, wall time / ours, same accuracy
  loop_jitter_p99_ms, missed_deadlines   the 50 Hz hardware loop over 60 s of phugoid against the emulator (bench.hardware_loop;
                            lateness after each deadline, p50/max too); None with --quick
  live_input_to_command_ms  `launch.py live` fed 60 Hz net-FDM for 20 s (10 with --quick): packet arrival -> the first command
                            computed with it, p50 / p99 / max (bench.live_latency)
  live_motion_delay_ms      the same run: the aircraft's roll as sent -> the platform's true roll, p50 / p99 / max
  live_perceptual_input_to_command_ms   the same with `live --cueing perceptual` (its plans solved beside the loop)
  perceptual_step_ms_p99    one 50 Hz step of the perceptual stage, live form, paced in real time over 30 s of the turn while
                            the worker solves its plans (bench.perceptual_speed; p50 / max too)
  perceptual_over_one_to_one   `fly` on the 120 s phugoid, perceptual over one-to-one wall time, one run each
  link_auth_us              the extra time per 50 Hz period of the authenticated link (version 3, HMAC-SHA-256) over version 2
                            on the outer loop: one command encoded, five feedback packets decoded (bench.link_auth)
  campaign_sim_min_per_wall_min   a 100-sample campaign of 60 s phugoid flights on every core (bench.campaign_throughput;
                            30 samples with --quick), and campaign_scaling_2_over_1: 1 process / 2 processes, the same tasks;
                            campaign_dask_sim_min_per_wall_min: the same on a 2-worker LocalCluster (None with --quick)
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _median_wall(fn: Any, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def realtime_factor(repeats: int) -> tuple[float, float]:
    from aircraft.maneuver import resolve
    from smp_flightsim.closedloop.flight import FlightSpec, simulate_flight_logged
    from smp_flightsim.control.registry import make_controller

    spec = FlightSpec(resolve("phugoid").with_overrides(duration_s=60.0))
    with tempfile.TemporaryDirectory() as tmp:
        simulate_flight_logged(spec, make_controller("dob-smc"), Path(tmp) / "warm.csv")  # compile and cache
        k = [0]

        def once() -> None:
            k[0] += 1
            simulate_flight_logged(spec, make_controller("dob-smc"), Path(tmp) / f"run{k[0]}.csv")

        wall = _median_wall(once, repeats)
    return 60.0 / wall, wall


def jsbsim_alone(repeats: int) -> float:
    """Bare JSBSim: load (the product's `load_aircraft`), trim and run the same 60 s at 120 Hz (no property reads)."""
    from aircraft.jsbsim_source import load_aircraft, quiet_stdout

    def once() -> None:
        with tempfile.TemporaryDirectory(prefix="smp-jsbsim-") as outputs:
            fdm = load_aircraft("c172x", outputs)
            fdm.set_dt(1 / 120)
            fdm["ic/h-sl-ft"] = 4000
            fdm["ic/vc-kts"] = 100
            fdm["propulsion/set-running"] = -1
            fdm.run_ic()
            fdm["simulation/do_simple_trim"] = 1
            for _ in range(7200):
                fdm.run()

    with quiet_stdout():
        return _median_wall(once, repeats)


def controller_step(calls: int) -> tuple[float, float]:
    from smp_flightsim.control.dob_smc import DobSmc
    from smp_flightsim.control.interface import Measurement, ReferenceSample
    from smp_flightsim.model.plant import neutral_pose

    c = DobSmc()
    pose = neutral_pose(c.mechanical)
    q = np.array([0.515] * 3 + [0.0] * 3)
    rng = np.random.default_rng(0)
    def jiggled() -> np.ndarray:
        p = pose.copy()
        p[0:3] += 1e-3 * rng.standard_normal(3)
        p[3:7] += 1e-3 * rng.standard_normal(4)
        p[3:7] /= np.linalg.norm(p[3:7])
        return p

    metas = [Measurement(0.02 * k, jiggled(), 1e-3 * rng.standard_normal(6), q + 1e-4 * rng.standard_normal(6), 1e-3 * rng.standard_normal(6), 0) for k in range(calls)]
    ref = ReferenceSample(pose, np.zeros(6), np.zeros(6))
    state = c.initial_state(metas[0], ref)
    c.step(state, metas[0], ref, 0.02)
    times = np.empty(calls)
    for k in range(calls):
        t0 = time.perf_counter()
        _, state = c.step(state, metas[k], ref, 0.02)
        times[k] = time.perf_counter() - t0
    us = times * 1e6
    return float(np.percentile(us, 50)), float(np.percentile(us, 99))


def plant_step(blocks: int) -> float:
    from smp_flightsim.model.plant import PlantParams, SimulatedPlant
    from smp_flightsim.model.uncertainty import preset

    p = SimulatedPlant(PlantParams(uncertainty=preset("rig")), seed=1)
    u = np.array([0, 0, 150 * 9.81, 0.5, 0.2, -0.3])
    p.advance(u, 1000)
    return 1e6 * _median_wall(lambda: p.advance(u, 1000), blocks) / 1000


def transport_delays() -> dict[str, dict[str, float | None]]:
    from aircraft.maneuver import resolve
    from smp_flightsim.closedloop.flight import FlightSpec, prepare, simulate_flight
    from smp_flightsim.closedloop.metrics import lag_s
    from smp_flightsim.control.registry import PAPER_CONTROLLERS, make_controller
    from smp_flightsim.paper.experiments import RunSpec, run_scenario
    from smp_flightsim.paper.scenario import builtin_scenarios

    sine = builtin_scenarios()["sine-roll"]
    spec = FlightSpec(resolve("dutch-roll"))
    prepared = prepare(spec)
    out: dict[str, dict[str, float | None]] = {}
    for name in PAPER_CONTROLLERS:
        c = make_controller(name)
        s = lag_s(run_scenario(RunSpec(sine, c)), "roll")
        d = lag_s(simulate_flight(spec, c, prepared=prepared).log, "yaw")
        out[name] = {"sine-roll": None if s is None else 1000 * s, "dutch-roll": None if d is None else 1000 * d}
    return out


def paper_suite() -> float:
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        subprocess.run([sys.executable, str(ROOT / "launch.py"), "paper", "--out", tmp], check=True, capture_output=True, cwd=ROOT)
        return time.perf_counter() - t0


def main() -> int:
    ap = argparse.ArgumentParser(prog="python -m bench")
    ap.add_argument("--json", type=Path, default=None, metavar="FILE")
    ap.add_argument("--quick", action="store_true", help="fewer repeats and no paper suite (for a look, not for the record)")
    args = ap.parse_args()
    from bench import campaign_throughput, hardware_loop, link_auth, live_latency, perceptual_speed
    from bench.scipy_loop import solve_ivp_ratio

    repeats = 2 if args.quick else 5
    # first, on a quiet machine: right after the paper suite's parallel burst of runs and writes,
    # this VM stalls whole processes for tens of milliseconds now and then
    loop = None if args.quick else hardware_loop.measure(60.0)
    live = live_latency.measure(10.0 if args.quick else 20.0)
    live_perceptual = live_latency.measure(10.0 if args.quick else 20.0, cueing="perceptual")
    perceptual_step = perceptual_speed.step_times(10.0 if args.quick else 30.0)
    factor, fly_wall = realtime_factor(repeats)
    jsb = jsbsim_alone(repeats)
    p50, p99 = controller_step(2000 if args.quick else 10000)
    campaign = campaign_throughput.measure(30 if args.quick else 100, dask=not args.quick)
    res: dict[str, Any] = {
        "fly_realtime_factor": factor,
        "fly_wall_s": fly_wall,
        "jsbsim_60s_wall_s": jsb,
        "pipeline_over_jsbsim": fly_wall / jsb,
        "controller_step_p50_us": p50,
        "controller_step_p99_us": p99,
        "plant_step_us": plant_step(repeats * 4),
        "transport_delay_ms": transport_delays(),
        "campaign_sim_min_per_wall_min": campaign["campaign_sim_min_per_wall_min"],
        "campaign_scaling_2_over_1": campaign["campaign_scaling_2_over_1"],
        "campaign_dask_sim_min_per_wall_min": campaign["campaign_dask_sim_min_per_wall_min"],
        "paper_suite_s": None if args.quick else paper_suite(),
        "solve_ivp_ratio": solve_ivp_ratio(),
        "loop_jitter_p99_ms": None if loop is None else loop["jitter_p99_ms"],
        "missed_deadlines": None if loop is None else loop["missed_deadlines"],
        "loop_jitter_p50_ms": None if loop is None else loop["jitter_p50_ms"],
        "loop_jitter_max_ms": None if loop is None else loop["jitter_max_ms"],
        "link_auth_us": link_auth.measure()["link_auth_us"],
        "live_input_to_command_ms": {k: live["live_input_to_command_ms"][k] for k in ("p50", "p99", "max")},
        "live_motion_delay_ms": {k: live["live_motion_delay_ms"][k] for k in ("p50", "p99", "max")},
        "live_perceptual_input_to_command_ms": {k: live_perceptual["live_input_to_command_ms"][k] for k in ("p50", "p99", "max")},
        "perceptual_step_ms_p99": perceptual_step["p99"],
        "perceptual_step_ms_p50": perceptual_step["p50"],
        "perceptual_step_ms_max": perceptual_step["max"],
        "perceptual_over_one_to_one": perceptual_speed.fly_ratio()["perceptual_over_one_to_one"],
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}",
    }
    targets = {"fly_realtime_factor": (">=", 200), "pipeline_over_jsbsim": ("<=", 5), "controller_step_p99_us": ("<=", 100),
               "loop_jitter_p99_ms": ("<=", 1), "missed_deadlines": ("<=", 0), "live_input_to_command_ms.p99": ("<=", 20),
               "live_motion_delay_ms.p99": ("<=", 50), "campaign_sim_min_per_wall_min": (">=", 1000),
               "campaign_scaling_2_over_1": (">=", 1.8), "live_perceptual_input_to_command_ms.p99": ("<=", 25),
               "perceptual_step_ms_p99": ("<=", 5)}  # fmt: skip
    print(f"{'key':<26} {'value':>14}  target")
    for key, value in res.items():
        if isinstance(value, dict):
            for sub, v in value.items():
                t = targets.get(f"{key}.{sub}")
                mark = "<= 50 (dob-smc)" if sub == "dob-smc" else ("" if t is None else f"{t[0]} {t[1]}")
                print(f"{key + '.' + sub:<26} {(f'{v:.3f}' if isinstance(v, float) else json.dumps(v)):>14}  {mark}")
            continue
        shown = f"{value:.3f}" if isinstance(value, float) else str(value)
        t = targets.get(key)
        print(f"{key:<26} {shown:>14}  {'' if t is None else f'{t[0]} {t[1]}'}")
    if args.json:
        args.json.write_text(json.dumps(res, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
