"""Server-side cost of one viewer frame update with a real browser connected.

    python -m bench.viewer_frame [--frames N]

Opens a flight log (flies a 20 s dutch roll first), connects headless Chromium, then times
`Viewer.set_frame` (scene nodes, trails and status for one row) over N frames: median and p99 (ms).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=500)
    args = ap.parse_args()
    from playwright.sync_api import sync_playwright

    from aircraft.maneuver import resolve
    from smp_flightsim.closedloop.flight import FlightSpec, simulate_flight_logged
    from smp_flightsim.control.registry import make_controller
    from smp_flightsim.viewer.server import Viewer

    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "dutch.csv"
        simulate_flight_logged(FlightSpec(resolve("dutch-roll").with_overrides(duration_s=20.0)), make_controller("dob-smc"), log)
        viewer = Viewer(port=0, runs_dir=Path(tmp))
        viewer.load_log(log)
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path="/usr/bin/chromium", args=FLAGS)
            page = browser.new_page()
            page.goto(viewer.url)
            page.get_by_role("button", name="Fly").wait_for(timeout=60000)
            time.sleep(1.0)
            times = []
            for k in range(args.frames):
                t0 = time.perf_counter()
                viewer.set_frame(k % 1000)
                times.append(time.perf_counter() - t0)
            browser.close()
        viewer.stop()
    ms = np.array(times) * 1000
    print(f"viewer frame update, {args.frames} frames, browser connected: median {np.median(ms):.2f} ms, p99 {np.percentile(ms, 99):.2f} ms")


if __name__ == "__main__":
    main()
