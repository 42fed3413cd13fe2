"""`python -m bench.campaign_throughput [--samples N]`: campaign throughput on this machine.

A campaign of N (default 100) samples of a 60 s phugoid with DOB-SMC and the draws of
campaigns/small.toml, JSBSim and the washout once beforehand (not timed), every kernel loaded:
  campaign_sim_min_per_wall_min   simulated minutes per wall minute, local pool on every core
  campaign_scaling_2_over_1       wall time with 1 process / with 2, the same tasks, in one run (the medians of
                                  three of each, alternated)
  campaign_dask_sim_min_per_wall_min   the same tasks on a two-worker dask LocalCluster on loopback
                                  (single-threaded workers; their start-up and first warm-up not timed;
                                  the timed run includes its own warm-up check and scatter of the cases)
"""

from __future__ import annotations

import argparse
import json
import time
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def measure(samples: int = 100, dask: bool = True, repeats: int = 3) -> dict[str, Any]:
    from smp_flightsim.campaign.executors import DaskCluster, run_local
    from smp_flightsim.campaign.run import prepare_cases, tasks, warm
    from smp_flightsim.campaign.spec import campaign_from_dict
    from smp_flightsim.pool import usable_cores

    small = tomllib.loads((ROOT / "campaigns" / "small.toml").read_text())
    spec = {"name": "bench", "seed": 1, "samples": samples, "controllers": ["dob-smc"], "maneuvers": ["phugoid"], "duration_s": 60.0,
            "parameters": small["parameters"]}  # fmt: skip
    campaign = campaign_from_dict(spec, "<bench>")
    prepared = prepare_cases(campaign)
    todo = tasks(campaign, prepared)
    warm(campaign.controllers)
    sim_min = sum(prepared.cases[t.case].duration_s for t in todo) / 60.0

    def wall(jobs: int) -> float:
        t0 = time.perf_counter()
        assert len(list(run_local(prepared, todo, jobs))) == len(todo)
        return time.perf_counter() - t0

    cores = usable_cores()
    all_cores = wall(cores)
    ones, twos = [], []
    for _ in range(repeats):  # alternated: this VM's speed drifts within a minute
        ones.append(wall(1))
        twos.append(wall(2))
    out: dict[str, Any] = {
        "campaign_sim_min_per_wall_min": sim_min / (all_cores / 60.0),
        "campaign_wall_s": all_cores,
        "campaign_scaling_2_over_1": float(np.median(ones) / np.median(twos)),
        "campaign_cores": cores,
        "campaign_dask_sim_min_per_wall_min": None,
    }
    if dask:
        from distributed import LocalCluster

        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address="127.0.0.1:0") as lc, \
                DaskCluster(lc.scheduler_address, lambda _: None) as cluster:  # fmt: skip
            list(cluster.run(prepared, todo[:2], campaign.controllers))  # the workers warm, the cases scattered once before
            t0 = time.perf_counter()
            assert len(list(cluster.run(prepared, todo, campaign.controllers))) == len(todo)
            out["campaign_dask_sim_min_per_wall_min"] = sim_min / ((time.perf_counter() - t0) / 60.0)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(prog="python -m bench.campaign_throughput")
    ap.add_argument("--samples", type=int, default=100)
    ap.add_argument("--no-dask", action="store_true")
    args = ap.parse_args()
    print(json.dumps(measure(args.samples, not args.no_dask), indent=2))


if __name__ == "__main__":
    main()
