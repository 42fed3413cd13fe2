"""`python -m bench.identify_rigs [--campaign FILE] [--first I] [--rigs N] [--json FILE]`: how well
`identify` finds rigs it was not written against, and what it costs.

Rigs are samples `I .. I+N-1` (default 200..219) of a campaign's table (default
campaigns/robustness-200.toml), each flown through the identification excitation on the simulated
plant and identified from its log alone (`campaign.identified.study`). Printed per catalogue
column: how many rigs made it observable, how many of those hold the truth inside their 95 %
interval and within tolerance; then the share inside over all observable ones (the issue asks
for 90 %), and `identify`'s wall time per 120 s log (median and largest; the issue allows 60 s).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from smp_flightsim.campaign import identified
from smp_flightsim.campaign.spec import load_campaign
from smp_flightsim.closedloop.warmup import ensure_compiled
from smp_flightsim.identify.result import identify

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(prog="python -m bench.identify_rigs")
    ap.add_argument("--campaign", type=Path, default=ROOT / "campaigns" / "robustness-200.toml")
    ap.add_argument("--first", type=int, default=200)
    ap.add_argument("--rigs", type=int, default=20)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    campaign = load_campaign(args.campaign)
    ensure_compiled()
    walls: list[float] = []
    rows: list[identified.Judged] = []
    with tempfile.TemporaryDirectory() as folder:
        for i in range(args.first, args.first + args.rigs):
            sample, log = identified.fly_sample(campaign, i, Path(folder))
            start = time.perf_counter()
            found, _ = identify([log])
            walls.append(time.perf_counter() - start)
            rows += identified.judge(sample, found)
    summary = identified.coverage(rows)
    print(f"{args.rigs} rigs of {args.campaign.name} (samples {args.first}-{args.first + args.rigs - 1})")
    print(f"{'column':<28} {'observable':>10} {'in interval':>12} {'in tolerance':>13}")
    columns: dict[str, dict[str, int]] = summary["columns"]  # type: ignore[assignment]
    for c, d in columns.items():
        print(f"{c:<28} {d['observable']:>6} / {d['rigs']:<3} {d['in_interval']:>12} {d['in_tolerance']:>13}")
    share = float(summary["in_interval_share"])  # type: ignore[arg-type]
    print(f"observable {summary['observable']}: inside their interval {share:.1%}, within tolerance {summary['in_tolerance']}")
    print(f"identify per 120 s log: median {np.median(walls):.1f} s, largest {max(walls):.1f} s")
    if args.json is not None:
        args.json.write_text(json.dumps(summary | {"identify_s_median": float(np.median(walls)), "identify_s_max": max(walls)}, indent=1) + "\n")


if __name__ == "__main__":
    main()
