"""The pilot panel in a real headless Chromium (Debian's chromium driven by playwright): a real
`Pilot` flown in real time by a background thread, its "Stick roll" slider moved from the keyboard
banks it right, Trim levels it where it is, Centre stick centres it and Reset takes it back to the
start, the slider following in the browser.

Skipped only outside CI when /usr/bin/chromium is missing; in CI (CI=true) a missing browser fails.
The assertions are on simulated time and the pilot's state; wall time only bounds the waits.
"""

import math
import os
import threading
import time

import pytest
import viser

from smp_flightsim.live.netfdm import NetFdmSample
from smp_flightsim.live.pilot import Pilot, PilotControls
from smp_flightsim.viewer.pilot_panel import add_pilot_panel

CHROMIUM = "/usr/bin/chromium"
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]  # fmt: skip
STEP_S = 0.02

if not os.path.exists(CHROMIUM) and not os.environ.get("CI"):
    pytest.skip("Debian's chromium is not installed (.ci/run installs it)", allow_module_level=True)


def _wait(predicate, timeout, what):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.05)
    pytest.fail(f"timed out waiting for {what}")


class Flight:
    """The pilot advanced by STEP_S every STEP_S of wall time (slower under load: only simulated
    time is asserted on); every sample kept with its sim time, trims and resets noted at theirs."""

    def __init__(self) -> None:
        self.pilot = Pilot()
        self.samples: list[tuple[float, NetFdmSample]] = []
        self.restarts: dict[str, list[float]] = {"trim": [], "reset": []}
        self.error: Exception | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="pilot-flight", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        try:
            while not self._stop.wait(STEP_S):
                self.samples += [(self.pilot.sim_time_s, s) for s in self.pilot.advance(STEP_S)]
        except Exception as exc:  # shown by the test
            self.error = exc

    def restart(self, what: str) -> PilotControls:
        controls = getattr(self.pilot, what)()
        self.restarts[what].append(self.pilot.sim_time_s)
        return controls

    def first_bank_deg(self) -> float | None:
        """phi (deg) of the first sample banked more than 10 deg either way."""
        return next((math.degrees(s.euler_rad[0]) for _, s in self.samples if abs(s.euler_rad[0]) > math.radians(10.0)), None)

    def after(self, t: float) -> list[NetFdmSample]:
        return [s for ts, s in self.samples if ts > t]

    def stop(self) -> None:
        self._stop.set()
        self._thread.join()


@pytest.fixture(scope="module")
def flight():
    f = Flight()
    yield f
    f.stop()
    assert f.error is None, f"the flight thread failed: {f.error}"


@pytest.fixture(scope="module")
def server():
    s = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    yield s
    s.stop()


@pytest.fixture(scope="module")
def panel(server, flight):
    return add_pilot_panel(server.gui, flight.pilot.set_controls, lambda: flight.restart("trim"), lambda: flight.restart("reset"),
                           flight.pilot.controls)  # fmt: skip


@pytest.fixture(scope="module")
def page(server, panel):
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=FLAGS)  # playwright gives it a fresh profile
        pg = browser.new_page(viewport={"width": 1280, "height": 800})
        pg.goto(f"http://127.0.0.1:{server.get_port()}")
        pg.get_by_role("button", name="Reset").wait_for(timeout=60000)
        yield pg
        browser.close()


def _slider(page, label):
    """The slider thumb labelled `label` (viser's sliders have no accessible name: the innermost
    element holding both the label and a slider)."""
    return page.locator("div").filter(has=page.get_by_text(label, exact=True)).filter(has=page.get_by_role("slider")).last.get_by_role("slider")


def test_the_panel_shows_the_pilots_controls_and_the_status_line(page, panel, flight):
    assert panel.controls == flight.pilot.controls
    assert float(_slider(page, "Throttle").get_attribute("aria-valuenow")) == pytest.approx(flight.pilot.controls.throttle)
    for name in ("Trim", "Centre stick"):
        assert page.get_by_role("button", name=name).is_visible()
    panel.set_status("**flying** the c172x")
    page.get_by_text("flying").wait_for(timeout=10000)


def _press(page, flight, button, roll):
    """Press `button` ("Trim" or "Reset"), see the slider centre in the browser and the wings level for
    a simulated second; the samples since."""
    what = button.lower()
    page.get_by_role("button", name=button).click()
    _wait(lambda: flight.restarts[what] and roll.get_attribute("aria-valuenow") == "0", 20, f"{what} to centre the slider in the browser")
    assert flight.pilot.controls.aileron == 0.0
    t = flight.restarts[what][-1]
    _wait(lambda: flight.pilot.sim_time_s > t + 1.0, 20, f"one simulated second after {what}")
    after = flight.after(t)
    assert len(after) >= 60 and max(abs(math.degrees(s.euler_rad[0])) for s in after) < 1.0, f"the wings are not level after {what}"
    return after


def test_stick_right_banks_right_trim_levels_and_reset_goes_back_to_the_start(page, flight):
    throttle = flight.pilot.controls.throttle
    roll = _slider(page, "Stick roll")
    roll.focus()
    for _ in range(15):  # 0.01 a press
        roll.press("ArrowRight")
    _wait(lambda: flight.pilot.controls.aileron == pytest.approx(0.15), 20, "the stick to reach the pilot")
    assert flight.pilot.controls.throttle == throttle and flight.pilot.controls.elevator == flight.pilot.controls.rudder == 0.0
    _wait(lambda: flight.first_bank_deg() is not None, 30, "a bank of 10 deg")
    assert flight.first_bank_deg() > 10.0, "the aircraft banked left for a right stick"
    trimmed = _press(page, flight, "Trim", roll)
    trimmed_throttle = flight.pilot.controls.throttle
    for _ in range(5):
        roll.press("ArrowLeft")
    _wait(lambda: flight.pilot.controls.aileron == pytest.approx(-0.05), 20, "the stick to reach the pilot")
    page.get_by_role("button", name="Centre stick").click()
    _wait(lambda: flight.pilot.controls.aileron == 0.0 and roll.get_attribute("aria-valuenow") == "0", 20, "the stick to centre")
    assert flight.pilot.controls.throttle == pytest.approx(trimmed_throttle)
    back = _press(page, flight, "Reset", roll)
    assert trimmed[0].latitude_rad > 2e-6 and back[0].latitude_rad < 1e-6  # trimmed where it was (flown north), reset to the start
