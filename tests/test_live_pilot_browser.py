"""`launch.py live --pilot` end to end in a real headless Chromium: the command runs JSBSim in
its own process, the browser moves the viewer's stick, the aircraft banks and the platform
follows; SIGTERM parks it and closes the log as complete.

Skipped only outside CI when /usr/bin/chromium is missing; in CI (CI=true) a missing browser fails.
The live loop runs in real time (marked `realtime`); wall time only bounds the waits; what is
asserted is read from the run log afterwards.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from smp_flightsim.runlog import read_run_log, sidecar_path

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = "/usr/bin/chromium"
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]  # fmt: skip

if not os.path.exists(CHROMIUM) and not os.environ.get("CI"):
    pytest.skip("Debian's chromium is not installed (.ci/run installs it)", allow_module_level=True)


def _slider(page, label):
    """The slider thumb labelled `label` (viser's sliders have no accessible name)."""
    return page.locator("div").filter(has=page.get_by_text(label, exact=True)).filter(has=page.get_by_role("slider")).last.get_by_role("slider")


def _rows_so_far(log: Path) -> np.ndarray:
    """The platform's roll (deg) of the rows written so far (the log is flushed every 50 rows)."""
    lines = log.read_text().splitlines()
    if len(lines) < 2:
        return np.zeros(0)
    at = lines[0].split(",").index("roll_deg")
    return np.array([float(x.split(",")[at]) for x in lines[1:] if x.count(",") == lines[0].count(",")])


@pytest.mark.realtime
def test_the_stick_in_the_browser_banks_the_aircraft_and_the_platform_follows(tmp_path):
    from playwright.sync_api import sync_playwright

    log = tmp_path / "pilot.csv"
    proc = subprocess.Popen([sys.executable, str(ROOT / "launch.py"), "live", "--pilot", "--listen", "127.0.0.1:0", "--port", "0", "--log", str(log),
                             "--runs", str(tmp_path)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)  # fmt: skip
    try:
        assert proc.stdout is not None
        url = None
        for line in proc.stdout:
            if line.startswith("viewer: http"):
                url = line.split()[1]
            if line.startswith("live: listening"):
                break
        assert url is not None, proc.communicate(timeout=30)
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=FLAGS)
            page = browser.new_page(viewport={"width": 960, "height": 640})  # a smaller page renders faster in software: the keys are taken sooner
            page.goto(url)
            page.get_by_role("button", name="Reset").wait_for(timeout=60000)
            time.sleep(1.0)  # the platform takes the aircraft on (the resume ramp, 2 s from the first packets) as the stick moves
            _slider(page, "Stick roll").focus()
            for _ in range(20):  # 0.01 a press: stick 0.2 right (to the focused slider: its locator is not resolved again for each)
                page.keyboard.press("ArrowRight")
            deadline = time.monotonic() + 60.0
            while time.monotonic() < deadline and not (_rows_so_far(log) > 10.0).any():
                time.sleep(0.5)
            browser.close()
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=90)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err
    meta = json.loads(sidecar_path(log).read_text())
    assert meta["status"] == "complete" and meta["reason"] == "interrupted by SIGTERM" and meta["live"]["pilot"]
    modes = [e["mode"] for e in meta["summary"]["live"]["events"]]
    assert modes[0] == "resuming" and "live" in modes and modes[-2:] == ["parking", "parked"]
    run = read_run_log(log)
    known = np.isfinite(run.data["aircraft_qw"])
    cue = Rotation.from_quat(run.array(["aircraft_qw", "aircraft_qx", "aircraft_qy", "aircraft_qz"])[known], scalar_first=True)
    assert np.degrees(cue.as_euler("ZYX")[:, 2]).max() > 10.0, "the aircraft did not bank right"  # the platform's roll is the aircraft's bank
    assert float(np.max(run.data["roll_deg"])) > 10.0, "the platform did not follow the bank"
    assert abs(float(run.data["roll_deg"][-1])) < 0.5  # parked level
    assert "ended: interrupted by SIGTERM" in out  # (a stall of the loaded machine may have parked it already: no "park requested" then)
