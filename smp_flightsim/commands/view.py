"""`launch.py view [LOG]`: the browser viewer (with LOG, that run opens for replay)."""

from __future__ import annotations

from pathlib import Path

from smp_flightsim.commands.errors import UserError
from smp_flightsim.runlog import RunLogError, read_run_log


def run(log: Path | None, host: str, port: int, runs_dir: Path) -> int:
    if not 0 <= port <= 65535:
        raise UserError(f"--port must be in 0..65535, got {port}")
    if log is not None:
        try:
            read_run_log(log)  # a bad log is a one-line error before any server starts
        except RunLogError as exc:
            raise UserError(str(exc)) from None
    from smp_flightsim.closedloop.warmup import ensure_compiled
    from smp_flightsim.viewer.live import serve_until_interrupted, start_viewer

    ensure_compiled()  # the viewer's Fly button flies the main job

    viewer = start_viewer(host, port, runs_dir)
    if log is not None:
        viewer.load_log(log)
    print("Ctrl-C to stop", flush=True)
    serve_until_interrupted(viewer)
    return 0
