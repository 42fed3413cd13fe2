"""Starting the viewer from a command: the URL it really got, the exposure warning, live pacing.

Pacing a live view to real time is the only place outside the hardware loop that reads a clock:
it only delays the stream of finished rows, it never changes them.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from smp_flightsim.viewer.server import Viewer
from smp_flightsim.viewer.transfer import simulate_maneuver_to_log

LOCAL = ("127.0.0.1", "localhost", "::1")


def start_viewer(host: str, port: int, runs_dir: Path) -> Viewer:
    """A viewer with flying from the browser; prints its URL (viser moves to the next free port)."""
    if host not in LOCAL:
        print(f"warning: the viewer listens on {host}: anyone who can reach this address can use it (viser has no authentication)", file=sys.stderr)
    viewer = Viewer(host=host, port=port, runs_dir=runs_dir, fly_runner=simulate_maneuver_to_log)
    print(f"viewer: {viewer.url}", flush=True)
    return viewer


class LiveView:
    """The viewer following a run as it is computed (`fly --view`)."""

    def __init__(self, host: str, port: int, runs_dir: Path, pace: bool = True) -> None:
        self.viewer = start_viewer(host, port, runs_dir)
        self.pace = pace
        self._t0: float | None = None

    def begin(self, label: str) -> None:
        self.viewer.begin_live(label)
        self._t0 = time.monotonic()

    def row(self, row: np.ndarray) -> None:
        if self.pace and self._t0 is not None:
            ahead = float(row[0]) - (time.monotonic() - self._t0)
            if ahead > 0:
                time.sleep(ahead)
        self.viewer.append_row(row)

    def serve_forever(self) -> None:
        serve_until_interrupted(self.viewer)


def serve_until_interrupted(viewer: Viewer) -> None:
    """Keep the viewer serving until Ctrl-C, then stop it."""
    try:
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        pass
    finally:
        viewer.stop()
