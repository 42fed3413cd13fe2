"""The viser GUI: the 3D cockpit, playback, plots, the open log's perception report, logs, and flying from the browser.

The viewer is a sink: it draws a run log, or rows appended while a run is computed (live); it
never owns simulation state, and nothing in the simulation imports it. A flight started from the
browser runs the same library function as `launch.py fly` in a background thread and saves its
log the same way. Binds 127.0.0.1 unless told otherwise; viser's share button is hidden.
"""

from __future__ import annotations

import threading
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import viser

from aircraft.jsbsim_source import known_aircraft
from aircraft.maneuver import ManeuverError, builtin_maneuvers, resolve
from smp_flightsim.control.registry import FACTORIES, make_controller
from smp_flightsim.model.params import MechanicalParams
from smp_flightsim.model.plant import describe_flags, neutral_pose
from smp_flightsim.model.uncertainty import PRESETS, preset
from smp_flightsim.runlog import COLUMNS, ERROR_COLUMNS, INDEX, RunLog, RunLogError, default_log_path, read_run_log, sidecar_path
from smp_flightsim.runlog.columns import CUE_GAP, CUE_QUAT, POSE_COLUMNS, QUAT, REF_POSE_COLUMNS, REF_QUAT
from smp_flightsim.viewer.fidelity_panel import FidelityPanel
from smp_flightsim.viewer.scene import POSITION, REF_POSITION, Geometry, ScenePose, ahead_points, geometry, scene_pose

SPEEDS = ("0.25x", "0.5x", "1x", "2x", "4x", "8x")
TRAIL_S = 8.0
GREY, RED, BLUE, GREEN = (150, 150, 160), (230, 40, 40), (60, 110, 230), (40, 170, 90)
# the error readout's rows: the attitude error's angle and its rotation vector in the platform's
# body axes (deg, from the log's error columns), then ref - pose per position axis (m)
ERROR_ROWS = ("attitude", "roll (body x)", "pitch (body y)", "yaw (body z)", "x", "y", "z")
_ERR_AT = [INDEX[c] for c in ERROR_COLUMNS]
_POS_AT, _REF_POS_AT = [INDEX[c] for c in POSITION], [INDEX[c] for c in REF_POSITION]
_QUAT_AT, _REF_QUAT_AT = [INDEX[c] for c in QUAT], [INDEX[c] for c in REF_QUAT]


def errors(rows: np.ndarray) -> np.ndarray:
    """(n, 7) errors of rows (n, len(COLUMNS)) in `ERROR_ROWS` order (deg, then m)."""
    return np.hstack([rows[:, _ERR_AT], rows[:, _REF_POS_AT] - rows[:, _POS_AT]])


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
        self.geo: Geometry = geometry(mech)
        self._mech = mech
        self._fly_runner = fly_runner
        self._lock = threading.RLock()
        # the shown run: rows in COLUMNS order (a log, or a live run growing) and, per row, the
        # largest |error| so far per `ERROR_ROWS` entry, so a frame costs the same at any length
        self._table = np.zeros((0, len(COLUMNS)))
        self._emax = np.zeros((0, len(ERROR_ROWS)))
        self._rows = 0
        self._live = False
        self._rate_hz = 50.0  # rows per second of the shown run (for the trail length)
        self.frame = 0
        self.log_path: Path | None = None
        self.last_message = ""
        self._playing = False
        self._stop = threading.Event()
        self.server = viser.ViserServer(host=host, port=port, verbose=False)
        self.server.gui.configure_theme(show_share_button=False, control_width="large")
        self.server.scene.configure_environment_map(None)
        self.server.scene.set_up_direction("+z")
        self._build_scene()
        self._build_gui()
        self._draw(self._neutral_row())
        self._player = threading.Thread(target=self._play_loop, name="viewer-playback", daemon=True)
        self._player.start()

    # --- set-up ---------------------------------------------------------------------------------

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.server.get_port()}"

    def _build_scene(self) -> None:
        s, g = self.server.scene, self.geo
        s.world_axes.visible = True
        s.add_grid("/grid", width=3.0, height=3.0, cell_size=0.1, plane="xy")
        s.add_box("/base", color=(90, 90, 100), dimensions=(1.9, 1.9, 0.04), position=(0.0, 0.0, 0.02))
        rail_z = g.wheel_height - g.ball_radius - 0.09
        mid = 0.5 * (g.stage_min + g.stage_max)
        self._carriages = []
        self._wheels = []
        for i in range(3):
            s.add_box(
                f"/rail{i}",
                color=(70, 70, 80),
                dimensions=(g.stage_max - g.stage_min + 0.16, 0.06, 0.04),
                position=tuple(g.stage_dirs[i] * mid + np.array([0.0, 0.0, rail_z])),
                wxyz=tuple(g.rail_wxyz[i]),
            )
            self._carriages.append(s.add_box(f"/carriage{i}", color=GREY, dimensions=(0.14, 0.14, 0.06), wxyz=tuple(g.rail_wxyz[i])))
            frame = s.add_frame(f"/wheel{i}", show_axes=False)
            s.add_icosphere(f"/wheel{i}/ball", radius=g.ball_radius, color=(200, 120, 40), subdivisions=2)
            perp = np.cross(g.drive_axes[i], np.array([0.0, 0.0, 1.0]))
            perp /= np.linalg.norm(perp)
            s.add_box(f"/wheel{i}/stripe", color=(30, 30, 30), dimensions=(0.05, 0.05, 0.05), position=tuple(perp * g.ball_radius))
            self._wheels.append(frame)
        self._cockpit = s.add_frame("/cockpit", show_axes=True, axes_length=0.6, axes_radius=0.012)
        s.add_icosphere("/cockpit/sphere", radius=g.sphere_radius, color=(120, 170, 230), opacity=0.25, subdivisions=3, cast_shadow=False)
        s.add_box("/cockpit/seat", color=(60, 60, 60), dimensions=(0.45, 0.45, 0.08), position=(0.0, 0.0, -0.35))
        s.add_box("/cockpit/pilot", color=(230, 180, 60), dimensions=(0.25, 0.35, 0.55), position=(-0.05, 0.0, -0.05))
        self._ghost = s.add_frame("/reference", show_axes=True, axes_length=0.45, axes_radius=0.006)
        s.add_icosphere("/reference/sphere", radius=g.sphere_radius * 1.005, color=(200, 200, 200), wireframe=True, opacity=0.15, subdivisions=2)
        self._aircraft = s.add_frame("/aircraft", show_axes=True, axes_length=0.75, axes_radius=0.005, visible=False)
        self._trail_actual = s.add_line_segments("/trail/actual", points=np.zeros((1, 2, 3)), colors=BLUE, thickness=0.006)
        self._trail_ref = s.add_line_segments("/trail/reference", points=np.zeros((1, 2, 3)), colors=GREEN, thickness=0.004)

    def _build_gui(self) -> None:
        gui = self.server.gui
        with gui.add_folder("Fly"):
            maneuvers = tuple(builtin_maneuvers())
            self.maneuver = gui.add_dropdown("Maneuver", maneuvers, initial_value="phugoid" if "phugoid" in maneuvers else maneuvers[0])
            aircraft = tuple(known_aircraft())
            self.aircraft = gui.add_dropdown("Aircraft", aircraft, initial_value="c172x" if "c172x" in aircraft else aircraft[0])
            self.controller = gui.add_dropdown("Controller", tuple(FACTORIES), initial_value="dob-smc")
            self.uncertainty = gui.add_dropdown("Uncertainty", tuple(PRESETS), initial_value="rig")
            self.fly_button = gui.add_button("Fly")
            self.progress = gui.add_progress_bar(0.0)
            self.fly_status = gui.add_markdown("")
        with gui.add_folder("Playback"):
            self.play_button = gui.add_button("Play")
            self.speed = gui.add_dropdown("Speed", SPEEDS, initial_value="1x")
            self.time_slider = gui.add_slider("Time (s)", min=0.0, max=1.0, step=0.02, initial_value=0.0)
            self.status = gui.add_markdown("No run loaded.")
        with gui.add_folder("Logs"):
            self.run_choice = gui.add_dropdown("Run", self._run_names() or ("(none)",))
            self.open_button = gui.add_button("Open run")
            self.upload = gui.add_upload_button("Upload log (CSV, then its JSON)", mime_type="*/*")
            self.download = gui.add_button("Download log")
            self.log_status = gui.add_markdown("")
        with gui.add_folder("Plots"):
            plot = lambda args, title: gui.add_uplot(*args, title=title, aspect=1.6, scales={"x": viser.uplot.Scale(time=False)})  # noqa: E731
            self.plot_err = plot(self._error_args(), "Attitude error (deg): angle; about body x, y, z")
            self.plot_rot = plot(self._plot_args(3, 6), "Rotation as derived ZYX Euler angles (deg): ref vs actual")
            self.plot_pos = plot(self._plot_args(0, 3), "Translation: reference vs actual (m)")
            self.plot_gap = plot(self._gap_args(), "Cue gap (deg): aircraft -> platform reference (the long axes in the view)")
        self.fidelity = FidelityPanel(gui)
        self._on_maneuver()
        self.maneuver.on_update(lambda _: self._on_maneuver())
        self.fly_button.on_click(lambda _: self._start_flight())
        self.play_button.on_click(lambda _: self._toggle_play())
        self.time_slider.on_update(lambda _: self._on_slider())
        self.open_button.on_click(lambda _: self._open_selected())
        self.upload.on_upload(lambda event: self._on_upload(event))
        self.download.on_click(lambda event: self._send_download(event.client))

    # --- plots ---------------------------------------------------------------------------------

    def _series(self, labels: list[str]) -> tuple[Any, ...]:
        colors = ("#e6194b", "#3cb44b", "#4363d8", "#f58231", "#911eb4", "#42d4f4")
        out: list[Any] = [viser.uplot.Series(label="t (s)")]
        for k, label in enumerate(labels):
            dash = [4, 3] if label.startswith("ref") else None
            out.append(viser.uplot.Series(label=label, stroke=colors[(k // 2) % len(colors)], width=1.5, dash=dash))
        return tuple(out)

    def _plot_args(self, lo: int, hi: int) -> tuple[Any, ...]:
        """Reference and actual of the pose columns lo..hi-1 (positions, or the derived Euler angles)."""
        data = [self._col("time_s")]
        labels = []
        for ref, col in zip(REF_POSE_COLUMNS[lo:hi], POSE_COLUMNS[lo:hi]):
            data += [self._col(ref), self._col(col)]
            labels += [f"ref {col.split('_')[0]}", col.split("_")[0]]
        return tuple(np.asarray(d, dtype=float) for d in data), self._series(labels)

    def _error_args(self) -> tuple[Any, ...]:
        data = [self._col("time_s")] + [self._col(c) for c in ERROR_COLUMNS]
        series = (viser.uplot.Series(label="t (s)"),) + tuple(
            viser.uplot.Series(label=label, stroke=c, width=w)
            for label, c, w in zip(ERROR_ROWS[:4], ("#222222", "#e6194b", "#3cb44b", "#4363d8"), (2.5, 1.5, 1.5, 1.5))
        )
        return tuple(np.asarray(d, dtype=float) for d in data), series

    def _gap_args(self) -> tuple[Any, ...]:
        data = (np.asarray(self._col("time_s"), dtype=float), np.asarray(self._col(CUE_GAP), dtype=float))
        return data, (viser.uplot.Series(label="t (s)"), viser.uplot.Series(label="cue gap", stroke="#f58231", width=2.0))

    def _refresh_plots(self) -> None:
        self.plot_gap.data = self._gap_args()[0]
        self.plot_rot.data = self._plot_args(3, 6)[0]
        self.plot_err.data = self._error_args()[0]
        self.plot_pos.data = self._plot_args(0, 3)[0]

    def _neutral_row(self) -> dict[str, float]:
        """A row with the cockpit at rest at the neutral point (shown before any run is open)."""
        qm = 0.5 * (self._mech.stage_min_m + self._mech.stage_max_m)
        z = float(neutral_pose(self._mech)[2])
        row = {c: 0.0 for c in COLUMNS}
        row.update(z_m=z, ref_z_m=z, q1_m=qm, q2_m=qm, q3_m=qm, qw=1.0, ref_qw=1.0)
        return row

    # --- data in ---------------------------------------------------------------------------------

    def show_log(self, log: RunLog) -> None:
        """Replace the shown run with `log` and rewind."""
        with self._lock:
            nan = np.full(log.rows, np.nan)
            self._table = np.column_stack([np.asarray(log.data.get(c, nan), dtype=float) for c in COLUMNS])
            self._rows = log.rows
            self._emax = np.maximum.accumulate(np.abs(errors(self._table)), axis=0)
            t = self._col("time_s")
            self._rate_hz = 1.0 / float(np.median(np.diff(t))) if log.rows > 1 else 50.0
            self._live = False
            self.log_path = log.path
            self.frame = 0
            self._playing = False
            self.play_button.label = "Play"
            self.time_slider.max = max(float(t[-1]), 0.02)
            self.time_slider.value = float(t[0])
            self._refresh_plots()
            self.set_frame(0)
        self.fidelity.show(log)  # outside the lock: an hour-long log takes about a second
        meta = log.meta
        what = meta.get("maneuver") or meta.get("scenario") or "?"
        self._message(f"{log.path.name if log.path else 'run'}: {what}, {(meta.get('controller') or {}).get('name', '?')}, {log.rows} rows, status {meta.get('status')}")

    def load_log(self, path: Path) -> bool:
        """Open a run log; a bad one is reported in the GUI and on the console, never fatal."""
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                log = read_run_log(path)
        except RunLogError as exc:
            self._message(f"cannot open: {exc}", error=True)
            return False
        for w in caught:
            self._message(f"warning: {w.message}")
        self.show_log(log)
        return True

    def begin_live(self, label: str) -> None:
        """Start showing a run that is being computed: rows arrive through `append_row`."""
        with self._lock:
            self._table = np.zeros((1024, len(COLUMNS)))
            self._emax = np.zeros((1024, len(ERROR_ROWS)))
            self._live = True
            self._rows = 0
            self.frame = 0
        self.fidelity.clear("A live run: its perception report comes when it ends.")
        self._message(f"live: {label}")

    def append_row(self, row: np.ndarray) -> None:
        """One finished log row (COLUMNS order) of a live run; the view follows it."""
        with self._lock:
            n = self._rows
            if n == len(self._table):
                self._table = np.vstack([self._table, np.zeros_like(self._table)])
                self._emax = np.vstack([self._emax, np.zeros_like(self._emax)])
            self._table[n] = row
            err = np.abs(errors(self._table[n : n + 1])[0])
            self._emax[n] = np.maximum(self._emax[n - 1], err) if n else err
            self._rows = n + 1
            self.frame = n
            self._draw(self._row_dict(self.frame))

    def end_live(self, log: RunLog) -> None:
        self.show_log(log)

    # --- drawing ---------------------------------------------------------------------------------

    def _row_dict(self, k: int) -> dict[str, float]:
        if self._rows == 0:
            return self._neutral_row()
        return dict(zip(COLUMNS, self._table[k].tolist()))

    def _col(self, name: str, lo: int = 0, hi: int | None = None) -> np.ndarray:
        """Rows lo..hi (inclusive; default all) of one column of the shown run."""
        end = self._rows if hi is None else hi + 1
        return self._table[lo:end, COLUMNS.index(name)]

    def set_frame(self, k: int) -> ScenePose | None:
        """Draw row k (clamped); returns the poses drawn."""
        with self._lock:
            if self._rows == 0:
                return None
            k = int(min(max(k, 0), self._rows - 1))
            self.frame = k
            return self._draw(self._row_dict(k))

    def set_time(self, t_s: float) -> ScenePose | None:
        with self._lock:
            if self._rows == 0:
                return None
            t = self._col("time_s")
            return self.set_frame(int(np.searchsorted(t, t_s, side="right") - 1))

    def _draw(self, row: dict[str, float]) -> ScenePose:
        pose = scene_pose(row, self.geo)
        k = self.frame
        lo = max(0, k - int(TRAIL_S * self._rate_hz))
        with self.server.atomic():
            self._cockpit.position = pose.cockpit_position
            self._cockpit.wxyz = pose.cockpit_wxyz
            self._ghost.position = pose.reference_position
            self._ghost.wxyz = pose.reference_wxyz
            aircraft = np.array([row[c] for c in CUE_QUAT])
            norm = float(np.linalg.norm(aircraft))
            self._aircraft.visible = bool(np.isfinite(norm) and norm > 0.5)  # no aircraft for scenarios and the neutral pose
            if self._aircraft.visible:
                self._aircraft.position = pose.reference_position
                self._aircraft.wxyz = aircraft / norm
            for i in range(3):
                self._carriages[i].position = pose.carriage_positions[i]
                self._carriages[i].color = RED if pose.stage_flagged[i] else GREY
                self._wheels[i].position = pose.wheel_positions[i]
                self._wheels[i].wxyz = pose.wheel_wxyz[i]
            if k - lo >= 1:
                self._trail_actual.points = self._trail(lo, k, _POS_AT, _QUAT_AT)
                self._trail_ref.points = self._trail(lo, k, _REF_POS_AT, _REF_QUAT_AT)
            self.status.content = self._status_text(row, k)
        return pose

    def _trail(self, lo: int, hi: int, pos_at: list[int], quat_at: list[int]) -> np.ndarray:
        """Segments joining successive positions of the point ahead of the pilot, rows lo..hi
        (positions and quaternions at the column indices given)."""
        rows = self._table[lo : hi + 1]
        pts = ahead_points(rows[:, pos_at], rows[:, quat_at], self.geo)
        return np.stack([pts[:-1], pts[1:]], axis=1)

    def _status_text(self, row: dict[str, float], k: int) -> str:
        if self._rows == 0:
            return "No run loaded: fly one, or open a log below."
        err = errors(self._table[k : k + 1])[0]
        lines = [f"**t = {row['time_s']:.2f} s** (row {k + 1} of {self._rows})", "", "| error | now | e_Max so far |", "|---|---|---|"]
        lines.append(f"| **attitude** | **{err[0]:.3f} deg** | **{self._emax[k, 0]:.3f} deg** |")
        if np.isfinite(row[CUE_GAP]) and self._aircraft.visible:
            lines.append(f"| cue gap | {row[CUE_GAP]:.2f} deg | |")
        for i in range(1, len(ERROR_ROWS)):
            unit, scale = ("deg", 1.0) if i < 4 else ("mm", 1000.0)
            lines.append(f"| {ERROR_ROWS[i]} | {err[i] * scale:+.3f} {unit} | {self._emax[k, i] * scale:.3f} {unit} |")
        flags = int(row["limit_flags"])
        lines += ["", f"limits: {', '.join(describe_flags(flags)) if flags else 'none'}"]
        return "\n".join(lines)

    # --- GUI actions -------------------------------------------------------------------------------

    def _message(self, text: str, error: bool = False) -> None:
        self.last_message = text
        self.log_status.content = ("**Error:** " if error else "") + text
        print(("viewer error: " if error else "viewer: ") + text, flush=True)

    def _toggle_play(self) -> None:
        with self._lock:
            if self._rows == 0:
                return
            self._playing = not self._playing
            if self._playing and self.frame >= self._rows - 1:
                self.frame = 0
            self.play_button.label = "Pause" if self._playing else "Play"

    def _on_slider(self) -> None:
        if not self._playing:
            self.set_time(float(self.time_slider.value))

    def _play_loop(self) -> None:
        last = time.monotonic()
        while not self._stop.wait(1 / 30):
            now = time.monotonic()
            elapsed, last = now - last, now
            if not self._playing or self._rows == 0 or self._live:
                continue
            with self._lock:
                speed = float(self.speed.value.rstrip("x"))
                times = self._col("time_s")
                t = float(times[self.frame]) + elapsed * speed
                if t >= float(times[-1]):
                    self._playing = False
                    self.play_button.label = "Play"
                self.set_time(t)
                self.time_slider.value = round(float(times[self.frame]), 2)

    def _run_names(self) -> tuple[str, ...]:
        if not self.runs_dir.is_dir():
            return ()
        return tuple(sorted(p.name for p in self.runs_dir.glob("*.csv") if sidecar_path(p).exists()))

    def _open_selected(self) -> None:
        names = self._run_names()
        self.run_choice.options = names or ("(none)",)
        if self.run_choice.value in names:
            self.load_log(self.runs_dir / self.run_choice.value)
        else:
            self._message("no run selected (the list was refreshed)")

    def _on_upload(self, event: Any) -> None:
        f = event.target.value
        name = Path(f.name).name
        if not (name.endswith(".csv") or name.endswith(".json")):
            self._message(f"upload {name}: a run log is a .csv with its .json sidecar", error=True)
            return
        folder = self.runs_dir / "uploads"
        folder.mkdir(parents=True, exist_ok=True)
        (folder / name).write_bytes(f.content)
        csv = folder / (Path(name).stem + ".csv")
        if csv.exists() and sidecar_path(csv).exists():
            self.load_log(csv)
        else:
            missing = sidecar_path(csv).name if csv.exists() else csv.name
            self._message(f"uploaded {name}; now upload {missing}")

    def _send_download(self, client: Any) -> None:
        if self.log_path is None or not self.log_path.exists():
            self._message("nothing to download: no run log is open", error=True)
            return
        client.send_file_download(self.log_path.name, self.log_path.read_bytes())
        side = sidecar_path(self.log_path)
        if side.exists():
            client.send_file_download(side.name, side.read_bytes())

    def _start_flight(self) -> None:
        if self._fly_runner is None:
            self._message("flying from the browser is not set up in this viewer", error=True)
            return
        self.fly_button.disabled = True
        self.progress.value = 0.0
        args = (str(self.maneuver.value), str(self.aircraft.value), str(self.controller.value), str(self.uncertainty.value))
        threading.Thread(target=self._fly, args=args, name="viewer-fly", daemon=True).start()

    def _fly(self, maneuver: str, aircraft: str, controller: str, uncertainty: str) -> None:
        self.fly_status.content = f"flying **{maneuver}** ({aircraft}, {controller}, {uncertainty}) ..."
        try:
            path = self._fly_runner(maneuver, aircraft, controller, uncertainty, self.runs_dir, self._progress)  # type: ignore[misc]
        except (ManeuverError, ValueError) as exc:
            self.fly_status.content = f"**Error:** {exc}"
            self._message(f"fly: {exc}", error=True)
        else:
            self.progress.value = 100.0
            if self.load_log(path):
                log = read_run_log(path)
                emax = (log.meta.get("summary") or {}).get("emax", {})
                cells = ", ".join(f"{a} {emax[a]:.3f}" for a in ("attitude", "roll", "pitch", "yaw") if a in emax)
                warned = "".join(f"\n\n**Warning:** {w}" for w in log.meta.get("warnings", []))
                self.fly_status.content = f"done: **e_Max** (deg) {cells}; log `{path.name}`{warned}"
                self._toggle_play()  # play the flight that was just flown
            self.run_choice.options = self._run_names() or ("(none)",)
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

    def stop(self) -> None:
        self._stop.set()
        self.server.stop()


def fly_to_log(maneuver: str, aircraft: str, controller: str, uncertainty: str, runs_dir: Path, progress: Callable[[float], None]) -> Path:
    """Fly as `launch.py fly` does and save its log in runs_dir (the viewer's Fly button)."""
    from smp_flightsim.closedloop.flight import FlightSpec, fly_logged

    m = resolve(maneuver).with_overrides(aircraft=aircraft)
    ctrl = make_controller(controller)
    spec = FlightSpec(m, uncertainty=preset(uncertainty))
    path = default_log_path(runs_dir, f"{m.name}-{m.aircraft}-{ctrl.name}")
    total = max(1, int(m.duration_s * spec.control_rate_hz))
    count = [0]

    def on_row(_: object) -> None:
        count[0] += 1
        if count[0] % 50 == 0:
            progress(count[0] / total)

    fly_logged(spec, ctrl, path, on_row=on_row)
    return path
