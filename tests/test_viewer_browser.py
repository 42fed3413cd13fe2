"""The viewer in a real headless Chromium (Debian's chromium driven by playwright).

Skipped only outside CI when /usr/bin/chromium is missing; in CI (CI=true) a missing browser fails.
The screenshot is written to runs/test-artifacts/viewer.png.
"""

import io
import os
import shutil
import time
from pathlib import Path

import numpy as np
import pytest

from smp_flightsim.runlog import INDEX, read_run_log
from smp_flightsim.viewer.server import Viewer
from smp_flightsim.viewer.transfer import simulate_maneuver_to_log

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = "/usr/bin/chromium"
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]  # fmt: skip
ARTIFACTS = ROOT / "runs" / "test-artifacts"

if not os.path.exists(CHROMIUM) and not os.environ.get("CI"):
    pytest.skip("Debian's chromium is not installed (.ci/run installs it)", allow_module_level=True)


def _wait(predicate, timeout=60.0, what="condition"):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.05)
    pytest.fail(f"timed out waiting for {what}")


@pytest.fixture(scope="module")
def viewer(tmp_path_factory):
    v = Viewer(host="127.0.0.1", port=0, runs_dir=tmp_path_factory.mktemp("runs"), fly_runner=simulate_maneuver_to_log)
    yield v
    v.stop()


@pytest.fixture(scope="module")
def page(viewer, tmp_path_factory):
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=FLAGS)  # playwright gives it a fresh profile
        pg = browser.new_page(viewport={"width": 1280, "height": 800})
        pg.goto(viewer.url)
        pg.get_by_role("button", name="Fly").wait_for(timeout=60000)
        yield pg
        browser.close()


def test_page_loads_and_the_canvas_is_not_blank(page):
    from PIL import Image

    time.sleep(1.0)  # let WebGL draw the first frames
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    png = page.screenshot(path=str(ARTIFACTS / "viewer.png"))
    img = np.asarray(Image.open(io.BytesIO(png)).convert("L"), dtype=float)
    scene = img[100:700, 300:850]  # the 3D view, left of the control panel
    assert scene.std() > 10.0, f"the 3D view looks blank (pixel std {scene.std():.1f})"


def _choose_maneuver(page, viewer, name):
    page.get_by_role("combobox").first.click()
    page.get_by_role("option", name=name, exact=True).click()
    _wait(lambda: viewer.fly.fly_status.content.startswith(f"**{name}**"), 10, f"the choice of {name} to reach the server")


def test_maneuver_list_has_the_builtins_and_picks_their_aircraft(page, viewer):
    page.get_by_role("combobox").first.click()
    for name in ("phugoid", "dutch-roll", "loop", "split-s", "slow-roll"):
        page.get_by_role("option", name=name, exact=True).wait_for(timeout=10000)
    page.keyboard.press("Escape")
    _choose_maneuver(page, viewer, "loop")
    assert viewer.fly.aircraft.value == "f16"
    page.get_by_text("f16 inside loop").wait_for(timeout=10000)  # its description
    _choose_maneuver(page, viewer, "phugoid")
    assert viewer.fly.aircraft.value == "c172x"


def test_fly_dutch_roll_from_the_browser(page, viewer):
    _choose_maneuver(page, viewer, "dutch-roll")
    page.get_by_role("button", name="Fly").click()
    page.get_by_text("done:").wait_for(timeout=120000)
    assert viewer.run.log_path is not None and viewer.run.log_path.exists()
    log = read_run_log(viewer.run.log_path)
    assert log.meta["maneuver"] == "dutch-roll" and log.meta["status"] == "complete"
    assert "e_Max" in viewer.fly.fly_status.content
    page.get_by_role("button", name="Pause").wait_for(timeout=10000)  # it plays the new flight
    _wait(lambda: viewer.run.frame > 0, 10, "playback of the new flight")


def test_time_slider_moves_the_cockpit(page, viewer):
    if viewer.run.log_path is None:
        viewer.load_log(viewer.runs_dir / next(p.name for p in viewer.runs_dir.glob("*.csv")))
    pause = page.get_by_role("button", name="Pause")
    if pause.count():
        pause.click()
        _wait(lambda: not viewer.playback.playing, 10, "the pause to reach the server")
    viewer.set_frame(0)
    before = np.array(viewer.nodes.cockpit.wxyz, dtype=float)
    slider = page.get_by_role("slider")
    slider.focus()
    for _ in range(3):  # three steps of 0.02 s (each key press costs the software renderer about 0.5 s)
        slider.press("ArrowRight")
    _wait(lambda: viewer.run.frame > 0, 20, "the arrow keys to move the playback on the server")
    slider.press("End")
    _wait(lambda: viewer.run.frame > 100, 20, "the slider to move the playback on the server")
    after = np.array(viewer.nodes.cockpit.wxyz, dtype=float)
    assert not np.allclose(before, after, atol=1e-6)


def test_attitude_error_readout_shows(page, viewer):
    if viewer.run.log_path is None:
        viewer.load_log(viewer.runs_dir / next(p.name for p in viewer.runs_dir.glob("*.csv")))
    pause = page.get_by_role("button", name="Pause")
    if pause.count():
        pause.click()
        _wait(lambda: not viewer.playback.playing, 10, "the pause to reach the server")
    k = viewer.run.rows // 2
    viewer.set_frame(k)
    now, emax = viewer.run.table[k, INDEX["att_err_deg"]], viewer.run.emax[k, 0]
    assert emax == pytest.approx(np.abs(viewer.run.table[: k + 1, INDEX["att_err_deg"]]).max())
    row = page.get_by_role("row").filter(has_text="attitude").filter(has_text=f"{emax:.3f} deg")
    row.wait_for(timeout=10000)
    assert f"{now:.3f} deg" in row.inner_text()
    page.get_by_text("Attitude error (deg)").first.wait_for(state="attached", timeout=10000)  # the plot of it
    page.get_by_text("derived ZYX Euler").first.wait_for(state="attached", timeout=10000)
    page.get_by_text("Cue gap (deg)").first.wait_for(state="attached", timeout=10000)


def test_a_bad_log_is_reported_not_fatal(viewer, tmp_path, page):
    bad = tmp_path / "bad.csv"
    bad.write_text("time_s\n1\n")
    shutil.copy(bad, tmp_path / "bad.json")
    assert viewer.load_log(bad) is False
    assert "cannot open" in viewer.logs.last_message
    page.get_by_text("cannot open").wait_for(timeout=10000)
    assert page.get_by_role("button", name="Fly").is_visible()
