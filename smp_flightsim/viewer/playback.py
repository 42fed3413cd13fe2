"""Playback of the shown run: the "Playback" folder (play/pause, speed, the time slider, the error
readout) and its 30 Hz thread, drawing one row (scene nodes and readout in one batch), and the
"Plots" folder of the whole run.
"""

from __future__ import annotations

import threading
import time
from typing import Any

import numpy as np
import viser

from smp_flightsim.model.plant import describe_flags
from smp_flightsim.runlog import ERROR_COLUMNS
from smp_flightsim.runlog.columns import CUE_GAP, POSE_COLUMNS, REF_POSE_COLUMNS
from smp_flightsim.viewer.scene import ScenePose
from smp_flightsim.viewer.scene_nodes import SceneNodes
from smp_flightsim.viewer.shown_run import ERROR_ROWS, ShownRun, errors

SPEEDS = ("0.25x", "0.5x", "1x", "2x", "4x", "8x")


class Playback:
    """The "Playback" folder; `set_frame` draws a row of `run`, the thread (`start`) plays it."""

    def __init__(self, server: viser.ViserServer, run: ShownRun, nodes: SceneNodes) -> None:
        self._server, self._run, self._nodes = server, run, nodes
        self.playing = False
        self._stop = threading.Event()
        gui = server.gui
        with gui.add_folder("Playback"):
            self.play_button = gui.add_button("Play")
            self.speed = gui.add_dropdown("Speed", SPEEDS, initial_value="1x")
            self.time_slider = gui.add_slider("Time (s)", min=0.0, max=1.0, step=0.02, initial_value=0.0)
            self.status = gui.add_markdown("No run loaded.")
        self.play_button.on_click(lambda _: self.toggle_play())
        self.time_slider.on_update(lambda _: self._on_slider())

    def start(self) -> None:
        """Start the playback thread (30 Hz; it moves the frame only while playing)."""
        threading.Thread(target=self._play_loop, name="viewer-playback", daemon=True).start()

    def stop(self) -> None:
        """End the playback thread."""
        self._stop.set()

    def rewind(self) -> None:
        """Paused at the start of a newly shown run, the slider spanning it."""
        t = self._run.col("time_s")
        self.playing = False
        self.play_button.label = "Play"
        self.time_slider.max = max(float(t[-1]), 0.02)
        self.time_slider.value = float(t[0])

    def set_frame(self, k: int) -> ScenePose | None:
        """Draw row k (clamped); returns the poses drawn."""
        with self._run.lock:
            if self._run.rows == 0:
                return None
            k = int(min(max(k, 0), self._run.rows - 1))
            self._run.frame = k
            return self.draw(self._run.row_dict(k))

    def set_time(self, t_s: float) -> ScenePose | None:
        """Draw the last row at or before t_s."""
        with self._run.lock:
            if self._run.rows == 0:
                return None
            t = self._run.col("time_s")
            return self.set_frame(int(np.searchsorted(t, t_s, side="right") - 1))

    def draw(self, row: dict[str, float]) -> ScenePose:
        """Pose the scene and write the readout for `row`, the run's current frame."""
        k = self._run.frame
        with self._server.atomic():
            pose = self._nodes.draw(row, k)
            self.status.content = self._status_text(row, k)
        return pose

    def _status_text(self, row: dict[str, float], k: int) -> str:
        run = self._run
        if run.rows == 0:
            return "No run loaded: fly one, or open a log below."
        err = errors(run.table[k : k + 1])[0]
        lines = [f"**t = {row['time_s']:.2f} s** (row {k + 1} of {run.rows})", "", "| error | now | e_Max so far |", "|---|---|---|"]
        lines.append(f"| **attitude** | **{err[0]:.3f} deg** | **{run.emax[k, 0]:.3f} deg** |")
        if np.isfinite(row[CUE_GAP]) and self._nodes.aircraft.visible:
            lines.append(f"| cue gap | {row[CUE_GAP]:.2f} deg | |")
        for i in range(1, len(ERROR_ROWS)):
            unit, scale = ("deg", 1.0) if i < 4 else ("mm", 1000.0)
            lines.append(f"| {ERROR_ROWS[i]} | {err[i] * scale:+.3f} {unit} | {run.emax[k, i] * scale:.3f} {unit} |")
        flags = int(row["limit_flags"])
        lines += ["", f"limits: {', '.join(describe_flags(flags)) if flags else 'none'}"]
        return "\n".join(lines)

    def toggle_play(self) -> None:
        """Play (from the start if at the end) or pause."""
        with self._run.lock:
            if self._run.rows == 0:
                return
            self.playing = not self.playing
            if self.playing and self._run.frame >= self._run.rows - 1:
                self._run.frame = 0
            self.play_button.label = "Pause" if self.playing else "Play"

    def _on_slider(self) -> None:
        if not self.playing:
            self.set_time(float(self.time_slider.value))

    def _play_loop(self) -> None:
        run = self._run
        last = time.monotonic()
        while not self._stop.wait(1 / 30):
            now = time.monotonic()
            elapsed, last = now - last, now
            if not self.playing or run.rows == 0 or run.live:
                continue
            with run.lock:
                speed = float(self.speed.value.rstrip("x"))
                times = run.col("time_s")
                t = float(times[run.frame]) + elapsed * speed
                if t >= float(times[-1]):
                    self.playing = False
                    self.play_button.label = "Play"
                self.set_time(t)
                self.time_slider.value = round(float(times[run.frame]), 2)


def _series(labels: list[str]) -> tuple[Any, ...]:
    colors = ("#e6194b", "#3cb44b", "#4363d8", "#f58231", "#911eb4", "#42d4f4")
    out: list[Any] = [viser.uplot.Series(label="t (s)")]
    for k, label in enumerate(labels):
        dash = [4, 3] if label.startswith("ref") else None
        out.append(viser.uplot.Series(label=label, stroke=colors[(k // 2) % len(colors)], width=1.5, dash=dash))
    return tuple(out)


class Plots:
    """The "Plots" folder: the whole shown run's errors, rotation, translation and cue gap over time."""

    def __init__(self, gui: viser.GuiApi, run: ShownRun) -> None:
        self._run = run
        with gui.add_folder("Plots"):
            plot = lambda args, title: gui.add_uplot(*args, title=title, aspect=1.6, scales={"x": viser.uplot.Scale(time=False)})  # noqa: E731
            self.plot_err = plot(self._error_args(), "Attitude error (deg): angle; about body x, y, z")
            self.plot_rot = plot(self._plot_args(3, 6), "Rotation as derived ZYX Euler angles (deg): ref vs actual")
            self.plot_pos = plot(self._plot_args(0, 3), "Translation: reference vs actual (m)")
            self.plot_gap = plot(self._gap_args(), "Cue gap (deg): aircraft -> platform reference (the long axes in the view)")

    def refresh(self) -> None:
        """Plot the shown run's rows."""
        self.plot_gap.data = self._gap_args()[0]
        self.plot_rot.data = self._plot_args(3, 6)[0]
        self.plot_err.data = self._error_args()[0]
        self.plot_pos.data = self._plot_args(0, 3)[0]

    def _plot_args(self, lo: int, hi: int) -> tuple[Any, ...]:
        """Reference and actual of the pose columns lo..hi-1 (positions, or the derived Euler angles)."""
        data = [self._run.col("time_s")]
        labels = []
        for ref, col in zip(REF_POSE_COLUMNS[lo:hi], POSE_COLUMNS[lo:hi]):
            data += [self._run.col(ref), self._run.col(col)]
            labels += [f"ref {col.split('_')[0]}", col.split("_")[0]]
        return tuple(np.asarray(d, dtype=float) for d in data), _series(labels)

    def _error_args(self) -> tuple[Any, ...]:
        data = [self._run.col("time_s")] + [self._run.col(c) for c in ERROR_COLUMNS]
        series = (viser.uplot.Series(label="t (s)"),) + tuple(
            viser.uplot.Series(label=label, stroke=c, width=w)
            for label, c, w in zip(ERROR_ROWS[:4], ("#222222", "#e6194b", "#3cb44b", "#4363d8"), (2.5, 1.5, 1.5, 1.5))
        )
        return tuple(np.asarray(d, dtype=float) for d in data), series

    def _gap_args(self) -> tuple[Any, ...]:
        data = (np.asarray(self._run.col("time_s"), dtype=float), np.asarray(self._run.col(CUE_GAP), dtype=float))
        return data, (viser.uplot.Series(label="t (s)"), viser.uplot.Series(label="cue gap", stroke="#f58231", width=2.0))
