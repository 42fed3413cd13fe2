"""Logs into and out of the viewer: the "Fly" folder (a maneuver flown from the browser to a log,
in a background thread, by the same library function as `launch.py fly`: `simulate_maneuver_to_log`) and the
"Logs" folder (the runs folder's list, opening, uploading and downloading logs, the messages).
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

import viser

from aircraft.jsbsim_source import known_aircraft
from aircraft.maneuver import ManeuverError, builtin_maneuvers, resolve
from cueing.chain import CUEING_MODES, Cueing
from smp_flightsim.control.registry import FACTORIES, make_controller
from smp_flightsim.model.uncertainty import PRESETS, preset
from smp_flightsim.runlog import default_log_path, read_run_log, sidecar_path
from smp_flightsim.viewer.shown_run import ShownRun


class FlyPanel:
    """The "Fly" folder. `runner` flies (`simulate_maneuver_to_log`'s signature; None: not offered); the flown log
    is opened with `open_log` and played with `play`; `message` reports, `runs_changed` relists."""

    def __init__(
        self,
        gui: viser.GuiApi,
        runs_dir: Path,
        runner: Callable[..., Path] | None,
        open_log: Callable[[Path], bool],
        play: Callable[[], None],
        message: Callable[..., None],
        runs_changed: Callable[[], None],
    ) -> None:
        self._runs_dir, self._runner = runs_dir, runner
        self._open_log, self._play, self._message, self._runs_changed = open_log, play, message, runs_changed
        with gui.add_folder("Fly"):
            maneuvers = tuple(builtin_maneuvers())
            self.maneuver = gui.add_dropdown("Maneuver", maneuvers, initial_value="phugoid" if "phugoid" in maneuvers else maneuvers[0])
            aircraft = tuple(known_aircraft())
            self.aircraft = gui.add_dropdown("Aircraft", aircraft, initial_value="c172x" if "c172x" in aircraft else aircraft[0])
            self.controller = gui.add_dropdown("Controller", tuple(FACTORIES), initial_value="dob-smc")
            self.uncertainty = gui.add_dropdown("Uncertainty", tuple(PRESETS), initial_value="rig")
            self.cueing = gui.add_dropdown("Cueing", CUEING_MODES, initial_value="one-to-one")
            self.fly_button = gui.add_button("Fly")
            self.progress = gui.add_progress_bar(0.0)
            self.fly_status = gui.add_markdown("")
        self._on_maneuver()
        self.maneuver.on_update(lambda _: self._on_maneuver())
        self.fly_button.on_click(lambda _: self._start_flight())

    def _start_flight(self) -> None:
        if self._runner is None:
            self._message("flying from the browser is not set up in this viewer", error=True)
            return
        self.fly_button.disabled = True
        self.progress.value = 0.0
        args = (str(self.maneuver.value), str(self.aircraft.value), str(self.controller.value), str(self.uncertainty.value), str(self.cueing.value))
        threading.Thread(target=self._simulate, args=args, name="viewer-fly", daemon=True).start()

    def _simulate(self, maneuver: str, aircraft: str, controller: str, uncertainty: str, cueing: str) -> None:
        self.fly_status.content = f"flying **{maneuver}** ({aircraft}, {controller}, {uncertainty}, cueing {cueing}) ..."
        try:
            path = self._runner(maneuver, aircraft, controller, uncertainty, self._runs_dir, self._progress, cueing)  # type: ignore[misc]
        except (ManeuverError, ValueError) as exc:
            self.fly_status.content = f"**Error:** {exc}"
            self._message(f"fly: {exc}", error=True)
        else:
            self.progress.value = 100.0
            if self._open_log(path):
                log = read_run_log(path)
                emax = (log.meta.get("summary") or {}).get("emax", {})
                cells = ", ".join(f"{a} {emax[a]:.3f}" for a in ("attitude", "roll", "pitch", "yaw") if a in emax)
                warned = "".join(f"\n\n**Warning:** {w}" for w in log.meta.get("warnings", []))
                self.fly_status.content = f"done: **e_Max** (deg) {cells}; log `{path.name}`{warned}"
                self._play()  # play the flight that was just flown
            self._runs_changed()
        finally:
            self.fly_button.disabled = False

    def _on_maneuver(self) -> None:
        """Describe the chosen maneuver and select the aircraft it is written for."""
        try:
            m = resolve(str(self.maneuver.value))
        except ManeuverError as exc:
            self.fly_status.content = f"**Error:** {exc}"
            return
        if m.aircraft in self.aircraft.options:
            self.aircraft.value = m.aircraft
        self.fly_status.content = f"**{m.name}** ({m.aircraft}, {m.duration_s:g} s): {m.description}. Press **Fly**."

    def _progress(self, fraction: float) -> None:
        self.progress.value = round(100.0 * fraction, 1)


class LogsPanel:
    """The "Logs" folder: the logs of `runs_dir`, opened with `open_log`; the download is the log
    of `run`; `message` reports here and on the console."""

    def __init__(self, gui: viser.GuiApi, runs_dir: Path, run: ShownRun, open_log: Callable[[Path], bool]) -> None:
        self._runs_dir, self._run, self._open_log = runs_dir, run, open_log
        self.last_message = ""
        with gui.add_folder("Logs"):
            self.run_choice = gui.add_dropdown("Run", self._run_names() or ("(none)",))
            self.open_button = gui.add_button("Open run")
            self.upload = gui.add_upload_button("Upload log (CSV, then its JSON)", mime_type="*/*")
            self.download = gui.add_button("Download log")
            self.log_status = gui.add_markdown("")
        self.open_button.on_click(lambda _: self._open_selected())
        self.upload.on_upload(lambda event: self._on_upload(event))
        self.download.on_click(lambda event: self._send_download(event.client))

    def message(self, text: str, error: bool = False) -> None:
        """Show `text` under Logs and print it."""
        self.last_message = text
        self.log_status.content = ("**Error:** " if error else "") + text
        print(("viewer error: " if error else "viewer: ") + text, flush=True)

    def refresh_runs(self) -> None:
        """List the runs folder's logs again."""
        self.run_choice.options = self._run_names() or ("(none)",)

    def _run_names(self) -> tuple[str, ...]:
        if not self._runs_dir.is_dir():
            return ()
        return tuple(sorted(p.name for p in self._runs_dir.glob("*.csv") if sidecar_path(p).exists()))

    def _open_selected(self) -> None:
        names = self._run_names()
        self.run_choice.options = names or ("(none)",)
        if self.run_choice.value in names:
            self._open_log(self._runs_dir / self.run_choice.value)
        else:
            self.message("no run selected (the list was refreshed)")

    def _on_upload(self, event: Any) -> None:
        f = event.target.value
        name = Path(f.name).name
        if not (name.endswith(".csv") or name.endswith(".json")):
            self.message(f"upload {name}: a run log is a .csv with its .json sidecar", error=True)
            return
        folder = self._runs_dir / "uploads"
        folder.mkdir(parents=True, exist_ok=True)
        (folder / name).write_bytes(f.content)
        csv = folder / (Path(name).stem + ".csv")
        if csv.exists() and sidecar_path(csv).exists():
            self._open_log(csv)
        else:
            missing = sidecar_path(csv).name if csv.exists() else csv.name
            self.message(f"uploaded {name}; now upload {missing}")

    def _send_download(self, client: Any) -> None:
        log_path = self._run.log_path
        if log_path is None or not log_path.exists():
            self.message("nothing to download: no run log is open", error=True)
            return
        client.send_file_download(log_path.name, log_path.read_bytes())
        side = sidecar_path(log_path)
        if side.exists():
            client.send_file_download(side.name, side.read_bytes())


def simulate_maneuver_to_log(maneuver: str, aircraft: str, controller: str, uncertainty: str, runs_dir: Path, progress: Callable[[float], None],
                             cueing: str = "one-to-one") -> Path:  # fmt: skip
    """Fly as `launch.py fly` does and save its log in runs_dir (the viewer's Fly button)."""
    from smp_flightsim.closedloop.flight import FlightSpec, simulate_flight_logged

    m = resolve(maneuver).with_overrides(aircraft=aircraft)
    ctrl = make_controller(controller)
    spec = FlightSpec(m, uncertainty=preset(uncertainty), cueing=Cueing(cueing))
    path = default_log_path(runs_dir, f"{m.name}-{m.aircraft}-{ctrl.name}")
    total = max(1, int(m.duration_s * spec.control_rate_hz))
    count = [0]

    def on_row(_: object) -> None:
        count[0] += 1
        if count[0] % 50 == 0:
            progress(count[0] / total)

    simulate_flight_logged(spec, ctrl, path, on_row=on_row)
    return path
