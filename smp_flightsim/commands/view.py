"""`launch.py view [LOG]`: the browser viewer (with LOG, that run opens for replay)."""

from __future__ import annotations

import argparse
from pathlib import Path

from smp_flightsim.commands import options
from smp_flightsim.commands.errors import UserError
from smp_flightsim.runlog import RunLogError, read_run_log

HELP = "the browser viewer: 3D cockpit, playback, plots, logs, and flying from the browser"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("log", type=Path, nargs="?", default=None, metavar="LOG", help="a run log to open")
    options.viewer(p, "address to bind (default 127.0.0.1)", "port (default 8080; viser takes the next free one if busy)")
    p.add_argument("--runs", dest="runs_dir", type=Path, default=options.RUNS_DIR, metavar="DIR", help="runs folder (default runs/)")


def run(args: argparse.Namespace) -> int:
    log, host, port, runs_dir = args.log, args.host, args.port, args.runs_dir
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
