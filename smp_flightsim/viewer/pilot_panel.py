"""The viewer's "Pilot" folder: stick, rudder and throttle sliders, Trim, Centre stick and Reset,
and a status line, flying a `smp_flightsim.live.pilot.Pilot` from the browser.

The sliders hold `PilotControls` values (the stick sliders: right is stick right, stick back, right
pedal; 0 is the trimmed position). A slider moved in a browser calls `on_controls` with all four;
`set_controls` moves the sliders from Python without calling it. Trim and Reset call `on_trim` /
`on_reset`, which return the controls then held (`Pilot.trim`, `Pilot.reset`), and the sliders move
to them; a ValueError from either (a `FlightError`) shows in the status line.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

import viser

from smp_flightsim.live.pilot import PilotControls


class PilotPanel:
    """The handles of one "Pilot" folder (made by `add_pilot_panel`)."""

    def __init__(self, gui: viser.GuiApi, on_controls: Callable[[PilotControls], None], on_trim: Callable[[], PilotControls],
                 on_reset: Callable[[], PilotControls], initial: PilotControls) -> None:  # fmt: skip
        self._on_controls = on_controls
        self._lock = threading.Lock()  # one slider update at a time, so the last one sent holds every slider's last value
        stick = lambda label, value, hint: gui.add_slider(label, min=-1.0, max=1.0, step=0.01, initial_value=value, hint=hint)
        with gui.add_folder("Pilot"):
            self.aileron = stick("Stick roll", initial.aileron, "right: roll right")
            self.elevator = stick("Stick pitch", initial.elevator, "right: stick back, nose up")
            self.rudder = stick("Rudder", initial.rudder, "right: right pedal, nose right")
            self.throttle = gui.add_slider("Throttle", min=0.0, max=1.0, step=0.01, initial_value=initial.throttle)
            self.trim_button = gui.add_button("Trim", hint="level flight at this altitude and airspeed, centred stick")
            self.centre_button = gui.add_button("Centre stick")
            self.reset_button = gui.add_button("Reset", hint="back to the start, trimmed")
            self.status = gui.add_markdown("")
        for slider in (self.aileron, self.elevator, self.rudder, self.throttle):
            slider.on_update(self._on_slider)
        self.trim_button.on_click(lambda _: self._restart("Trim", on_trim))
        self.reset_button.on_click(lambda _: self._restart("Reset", on_reset))
        self.centre_button.on_click(lambda _: self._centre())

    @property
    def controls(self) -> PilotControls:
        """The sliders' values."""
        return PilotControls(float(self.aileron.value), float(self.elevator.value), float(self.rudder.value), float(self.throttle.value))

    def set_controls(self, controls: PilotControls) -> None:
        """Move the sliders to `controls` (on_controls is not called)."""
        with self._lock:
            self.aileron.value, self.elevator.value, self.rudder.value = controls.aileron, controls.elevator, controls.rudder
            self.throttle.value = controls.throttle

    def set_status(self, text: str) -> None:
        """The status line (markdown)."""
        self.status.content = text

    def _on_slider(self, event: Any) -> None:
        if event.client is None:  # set from Python (set_controls): not the pilot's input
            return
        with self._lock:
            self._on_controls(self.controls)

    def _centre(self) -> None:
        self.set_controls(PilotControls(throttle=float(self.throttle.value)))
        with self._lock:
            self._on_controls(self.controls)

    def _restart(self, what: str, action: Callable[[], PilotControls]) -> None:
        try:
            controls = action()
        except ValueError as exc:
            self.set_status(f"**{what} failed:** {exc}")
            return
        self.set_controls(controls)


def add_pilot_panel(gui: viser.GuiApi, on_controls: Callable[[PilotControls], None], on_trim: Callable[[], PilotControls],
                    on_reset: Callable[[], PilotControls], initial: PilotControls) -> PilotPanel:  # fmt: skip
    """Add the "Pilot" folder to `gui` (e.g. `viewer.server.gui`), its sliders at `initial`; for a
    `Pilot`: `add_pilot_panel(gui, pilot.set_controls, pilot.trim, pilot.reset, pilot.controls)`."""
    return PilotPanel(gui, on_controls, on_trim, on_reset, initial)
