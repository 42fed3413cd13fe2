"""The viser GUI: the 3D cockpit, playback, plots, the open log's perception report, logs, and flying from the browser.

The viewer is a sink: it draws a run log, or rows appended while a run is computed (live); it
never owns simulation state, and nothing in the simulation imports it. A flight started from the
browser runs the same library function as `launch.py fly` in a background thread and saves its
log the same way. Binds 127.0.0.1 unless told otherwise; viser's share button is hidden.

`Viewer` owns the server and composes the parts, in the GUI's order: the "Fly" and "Logs" folders
(`transfer`), "Playback" and "Plots" (`playback`), "Motion fidelity" (`fidelity_panel`), with the
3D scene (`scene_nodes`); they share the shown run (`shown_run`).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np
import viser

from smp_flightsim.model.params import MechanicalParams
from smp_flightsim.runlog import RunLog, RunLogError, read_run_log
from smp_flightsim.viewer.fidelity_panel import FidelityPanel
from smp_flightsim.viewer.playback import Playback, Plots
from smp_flightsim.viewer.scene import ScenePose, geometry
from smp_flightsim.viewer.scene_nodes import SceneNodes
from smp_flightsim.viewer.shown_run import ShownRun
from smp_flightsim.viewer.transfer import FlyPanel, LogsPanel


class Viewer:
    """One viser server showing one run at a time."""

    def __init__(
        self,
        host: str = "127.0.0.1",
        port: int = 8080,
        runs_dir: Path = Path("runs"),
        mech: MechanicalParams = MechanicalParams(),
        fly_runner: Callable[..., Path] | None = None,
    ) -> None:
        self.host = host
        self.runs_dir = runs_dir
        self.run = ShownRun(mech)
        self.server = viser.ViserServer(host=host, port=port, verbose=False)
        self.server.gui.configure_theme(show_share_button=False, control_width="large")
        self.server.scene.configure_environment_map(None)
        self.server.scene.set_up_direction("+z")
        self.nodes = SceneNodes(self.server.scene, geometry(mech), self.run)
        gui = self.server.gui
        # the Fly folder comes first, so its callbacks look up the parts added after it when called
        self.fly = FlyPanel(
            gui,
            runs_dir,
            fly_runner,
            open_log=self.load_log,
            play=lambda: self.playback.toggle_play(),
            message=lambda text, error=False: self.logs.message(text, error),
            runs_changed=lambda: self.logs.refresh_runs(),
        )
        self.playback = Playback(self.server, self.run, self.nodes)
        self.logs = LogsPanel(gui, runs_dir, self.run, open_log=self.load_log)
        self.plots = Plots(gui, self.run)
        self.fidelity = FidelityPanel(gui)
        self.playback.draw(self.run.neutral_row())
        self.playback.start()

    @property
    def url(self) -> str:
        """The address the server really got (viser moves to the next free port)."""
        return f"http://{self.host}:{self.server.get_port()}"

    # --- data in ---------------------------------------------------------------------------------

    def show_log(self, log: RunLog) -> None:
        """Replace the shown run with `log` and rewind."""
        with self.run.lock:
            self.run.show(log)
            self.playback.rewind()
            self.plots.refresh()
            self.playback.set_frame(0)
        self.fidelity.show(log)  # outside the lock: an hour-long log takes about a second
        meta = log.meta
        what = meta.get("maneuver") or meta.get("scenario") or "?"
        self.logs.message(f"{log.path.name if log.path else 'run'}: {what}, {(meta.get('controller') or {}).get('name', '?')}, {log.rows} rows, status {meta.get('status')}")

    def load_log(self, path: Path) -> bool:
        """Open a run log; a bad one is reported in the GUI and on the console, never fatal."""
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                log = read_run_log(path)
        except RunLogError as exc:
            self.logs.message(f"cannot open: {exc}", error=True)
            return False
        for w in caught:
            self.logs.message(f"warning: {w.message}")
        self.show_log(log)
        return True

    def begin_live(self, label: str) -> None:
        """Start showing a run that is being computed: rows arrive through `append_row`."""
        with self.run.lock:
            self.run.begin_live()
        self.fidelity.clear("A live run: its perception report comes when it ends.")
        self.logs.message(f"live: {label}")

    def append_row(self, row: np.ndarray) -> None:
        """One finished log row (COLUMNS order) of a live run; the view follows it."""
        with self.run.lock:
            self.run.append(row)
            self.playback.draw(self.run.row_dict(self.run.frame))

    def end_live(self, log: RunLog) -> None:
        """The live run is over: show its log."""
        self.show_log(log)

    def set_frame(self, k: int) -> ScenePose | None:
        """Draw row k (clamped); returns the poses drawn."""
        return self.playback.set_frame(k)

    def stop(self) -> None:
        """Stop playback and the server."""
        self.playback.stop()
        self.server.stop()
