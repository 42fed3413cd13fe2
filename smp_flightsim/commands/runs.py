"""`launch.py runs [DIR]`: the runs folder at a glance (newest last)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from smp_flightsim.commands import options
from smp_flightsim.commands.errors import UserError
from smp_flightsim.runlog import FORMAT, sidecar_path

HELP = "list the runs folder: name, maneuver, aircraft, controller, e_Max, status"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("folder", type=Path, nargs="?", default=options.RUNS_DIR, metavar="DIR")


def _row(csv: Path) -> tuple[str, ...]:
    side = sidecar_path(csv)
    try:
        meta = json.loads(side.read_text())
        if not isinstance(meta, dict) or meta.get("format") != FORMAT:
            raise ValueError("not a run-log sidecar")
    except FileNotFoundError:
        if csv.name.endswith(".telemetry.csv"):
            return (csv.stem, "live telemetry", "-", "-", "-", "replay flies it")
        return (csv.stem, "-", "-", "-", "-", "no sidecar")
    except (OSError, ValueError) as exc:
        return (csv.stem, "-", "-", "-", "-", f"bad sidecar ({type(exc).__name__})")
    emax = (meta.get("summary") or {}).get("emax") or {}
    rot = [emax[a] for a in (("attitude",) if "attitude" in emax else ("roll", "pitch", "yaw")) if isinstance(emax.get(a), (int, float))]
    status = str(meta.get("status", "?"))
    if status == "running":
        status = "running or killed"
    elif status == "aborted":
        status = f"aborted: {meta.get('reason', '?')}"
    return (
        csv.stem,
        str(meta.get("maneuver") or meta.get("scenario") or "-"),
        str(meta.get("aircraft") or "-"),
        str((meta.get("controller") or {}).get("name", "-")),
        f"{max(rot):.3f}" if rot else "-",
        status,
    )


def run(args: argparse.Namespace) -> int:
    folder = args.folder
    if not folder.exists():
        raise UserError(f"{folder}: no such folder (runs are written to runs/ by default)")
    if not folder.is_dir():
        raise UserError(f"{folder}: not a folder")
    logs = sorted((p for p in folder.glob("*.csv") if p.is_file()), key=lambda p: (p.stat().st_mtime, p.name))
    header = ("name", "maneuver/scenario", "aircraft", "controller", "e_Max deg", "status")
    rows = [header] + [_row(p) for p in logs]
    widths = [max(len(r[i]) for r in rows) for i in range(len(header))]
    for k, r in enumerate(rows):
        print("  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip())
        if k == 0:
            print("  ".join("-" * w for w in widths))
    print(f"{len(logs)} run(s) in {folder}; e_Max is the run's largest attitude error (geodesic angle; older logs: the largest per-axis e_Max)")
    return 0
