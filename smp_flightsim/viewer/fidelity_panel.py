"""The viewer's "Motion fidelity" folder: the perception report of the open log (`launch.py report`).

For each channel (roll, pitch, yaw in deg/s; surge, sway, heave in m/s^2) one plot of the
aircraft's and the platform's signal at the pilot's head, raw and perceived
(`smp_flightsim.fidelity.report`), and above them the report's headline and per-channel table.
A log the report cannot read (a scenario: no aircraft) says why instead; the plots are emptied.
When the log opened before this one is of the same flight (`fidelity.report.compare_runs`: one
maneuver and aircraft on one time grid, e.g. the same flight in two cueing modes), the two are set
side by side under the table (this log first), as `launch.py report A.csv --compare B.csv` does.
"""

from __future__ import annotations

import numpy as np
import viser

from smp_flightsim.fidelity.motion import head_motion
from smp_flightsim.fidelity.report import (
    CHANNELS,
    Report,
    analyse,
    compare_runs,
    comparison_rows,
    headline,
    table_rows,
)
from smp_flightsim.plots import plot_stride
from smp_flightsim.runlog import RunLog

_LABELS = ("aircraft", "platform", "aircraft perceived", "platform perceived")
_COLORS = ("#4363d8", "#f58231", "#4363d8", "#f58231")


def _series() -> tuple[viser.uplot.Series, ...]:
    return (viser.uplot.Series(label="t (s)"),) + tuple(
        viser.uplot.Series(label=label, stroke=c, width=1.5 if "perceived" in label else 1.0, dash=None if "perceived" in label else [4, 3])
        for label, c in zip(_LABELS, _COLORS)
    )


def _empty() -> tuple[np.ndarray, ...]:
    return tuple(np.zeros(0) for _ in range(len(_LABELS) + 1))


class FidelityPanel:
    """The handles of one "Motion fidelity" folder."""

    def __init__(self, gui: viser.GuiApi) -> None:
        with gui.add_folder("Motion fidelity", expand_by_default=False):
            self.summary = gui.add_markdown("No run loaded.")
            self.plots = {
                name: gui.add_uplot(_empty(), _series(), title=f"{name} ({'deg/s' if i < 3 else 'm/s^2'}) at the head: aircraft vs platform, raw and perceived",
                                    aspect=1.6, scales={"x": viser.uplot.Scale(time=False)})  # fmt: skip
                for i, name in enumerate(CHANNELS)
            }
        self.report: Report | None = None
        self._shown: tuple[str, dict[str, object], Report] | None = None  # the last log's name, metadata and report

    def clear(self, message: str) -> None:
        """No report: `message` instead, the plots emptied (a later log is not compared with this one)."""
        self.report = None
        self._shown = None
        self.summary.content = message
        for plot in self.plots.values():
            plot.data = _empty()

    def show(self, log: RunLog) -> None:
        """The report of `log`, or why there is none."""
        try:
            self.report = analyse(head_motion(log))
        except ValueError as exc:
            self.clear(f"No perception report for this log: {exc}.")
            return
        r = self.report
        rows = table_rows(r)
        lines = [*(f"- {s}" for s in (*headline(r), *r.notes)), "", "| " + " | ".join(rows[0]) + " |", "|" + "---|" * len(rows[0])]
        lines += ["| " + " | ".join(row) + " |" for row in rows[1:]]
        lines += self._compared(log, r)
        self.summary.content = "\n".join(lines)
        stride = plot_stride(len(r.time_s))
        for i, (name, plot) in enumerate(self.plots.items()):
            s = r.series.get(name)
            if s is None:
                plot.data = _empty()
                continue
            scale = 180.0 / np.pi if i < 3 else 1.0
            plot.data = (r.time_s[::stride],) + tuple(v[::stride] * scale for v in (s.aircraft, s.platform, s.aircraft_perceived, s.platform_perceived))

    def _compared(self, log: RunLog, r: Report) -> list[str]:
        """The comparison with the log shown before (markdown lines; none when it is not the same flight)."""
        before, name = self._shown, log.path.name if log.path else "this run"
        self._shown = (name, log.meta, r)
        if before is None:
            return []
        try:
            c = compare_runs(log.meta, r, before[1], before[2])
        except ValueError:
            return []
        rows = comparison_rows(c)
        return ["", f"**Against {before[0]}** (opened before: {c.label_a} / {c.label_b})", "",
                "| " + " | ".join(rows[0]) + " |", "|" + "---|" * len(rows[0]), *("| " + " | ".join(row) + " |" for row in rows[1:])]
