"""`python -m bench.perceptual_speed [--seconds S]`: what the perceptual cueing mode costs.

- `perceptual_step_ms_p99`: one 50 Hz step of the stage in its live form (`CueChain.step` with
  `--cueing perceptual`: the washout, the receding horizon's steer, polling for and asking plans,
  the rotation stage), paced at 50 Hz in real time over the first S s (default 30) of the built-in
  `turn` (a c172x rolled into a 30 deg bank: the plans change) while the worker process
  (`live.planner`) solves the plans beside it; p50 / p99 / max, and the plans asked, late and
  failed.
- `perceptual_over_one_to_one`: the wall time of `launch.py fly` on the 120 s phugoid with
  `--cueing perceptual` over the same with one-to-one, one run each, in this run (after a warm run
  that compiles).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DT_S = 0.02


def step_times(seconds: float = 30.0) -> dict[str, Any]:
    from aircraft.maneuver import resolve
    from cueing.chain import Cueing
    from cueing.washout import CueSample, WashoutParams
    from smp_flightsim.closedloop.flight import FlightSpec, cue_series, prepare
    from smp_flightsim.closedloop.platform import platform_chain
    from smp_flightsim.live.planner import WorkerPlanner

    prep = prepare(FlightSpec(resolve("turn")))
    series = cue_series(prep.trajectory, np.arange(0.0, min(seconds, prep.duration_s), DT_S))
    cueing = Cueing("perceptual")
    chain = platform_chain(WashoutParams(), DT_S, cueing=cueing)
    planner = WorkerPlanner(cueing.perceptual)

    def sample(k: int) -> CueSample:
        return CueSample(series.body_to_ned[k], series.specific_force_body_m_s2[k], float(series.gravity_m_s2[k]), series.body_rates_rad_s[k],
                         series.body_accel_rad_s2[k])  # fmt: skip

    state = chain.initial_state(sample(0))
    took, asked, notes = [], 0, []
    try:
        due = time.perf_counter()
        for k in range(len(series)):
            t0 = time.perf_counter()
            out, state = chain.step(state, sample(k), plan=planner.poll())
            if out.request is not None:
                planner.submit(out.request)
                asked += 1
            took.append(time.perf_counter() - t0)
            if out.note is not None:
                notes.append(out.note)
            due += DT_S
            time.sleep(max(0.0, due - time.perf_counter()))
    finally:
        planner.close()
    ms = 1e3 * np.array(took)
    return {"p50": float(np.percentile(ms, 50)), "p99": float(np.percentile(ms, 99)), "max": float(ms.max()), "steps": len(ms),
            "plans_asked": asked, "late": sum("late" in n for n in notes), "failed": sum("failed" in n for n in notes)}  # fmt: skip


def fly_ratio() -> dict[str, float]:
    """`launch.py fly` on the 120 s phugoid, perceptual over one-to-one (module docstring)."""
    times: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for mode in ("one-to-one", "one-to-one", "perceptual"):  # the first compiles (a new version) and warms the caches
            t0 = time.perf_counter()
            subprocess.run([sys.executable, str(ROOT / "launch.py"), "fly", "--maneuver", "phugoid", "--cueing", mode, "--no-view",
                            "--log", str(Path(tmp) / f"{mode}.csv")], cwd=ROOT, check=True, capture_output=True)  # fmt: skip
            times[mode] = time.perf_counter() - t0
    return {"perceptual_over_one_to_one": times["perceptual"] / times["one-to-one"], "one_to_one_s": times["one-to-one"], "perceptual_s": times["perceptual"]}


def main() -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.perceptual_speed")
    ap.add_argument("--seconds", type=float, default=30.0)
    a = ap.parse_args()
    print(json.dumps({"perceptual_step_ms": step_times(a.seconds)} | fly_ratio(), indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
