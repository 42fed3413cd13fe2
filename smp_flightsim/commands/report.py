"""`launch.py report LOG [--out DIR] [--head X,Y,Z]`: what the pilot perceives in the aircraft and on
the platform over a run log (`smp_flightsim.fidelity.report`)."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

from smp_flightsim.commands.errors import UserError
from smp_flightsim.fidelity.motion import head_motion
from smp_flightsim.fidelity.report import (
    REPORT_FILES,
    REPORT_FORMAT,
    Report,
    analyse,
    compare_runs,
    comparison_rows,
    force_error_rms,
    headline,
    table_rows,
    write_report,
)
from smp_flightsim.runlog import RunLog, RunLogError, read_run_log

HELP = "what the pilot perceives in the aircraft and on the platform over a run log: an HTML page, its figures' JSON and PNGs"
DESCRIPTION = ("From a flight's run log: the aircraft's and the platform's body rates and specific force at the pilot's head, both "
               "through the vestibular models (cueing.perception); per channel the perceived error, false cues and the motion delay against "
               "FAA Part 60's 150 ms. Writes report.html (opens without a server), report.json and a PNG per figure in --out.")  # fmt: skip


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("log", type=Path, metavar="LOG", help="a run log (CSV with its JSON sidecar) of a flight (fly, replay, live)")
    p.add_argument("--compare", type=Path, default=None, metavar="B.csv",
                   help="a second run log of the same flight (another cueing mode, controller or rig): both side by side per channel")
    p.add_argument("--out", type=Path, default=None, metavar="DIR", help="folder to write (default: LOG's name with .report, beside it)")
    p.add_argument("--head", default=None, metavar="X,Y,Z", help="where the platform's motion is taken: the pilot's head from the cockpit centre, m, "
                   "cockpit axes forward-left-up (default 0,0,0; a negative first value as --head=-0.1,0,0.3); the aircraft's is at its pilot")


def parse_head(text: str | None) -> tuple[float, float, float]:
    """The head offset X,Y,Z (m); UserError unless three finite numbers within the sphere (0.88 m)."""
    if text is None:
        return (0.0, 0.0, 0.0)
    try:
        v = tuple(float(s) for s in text.split(","))
    except ValueError:
        v = ()
    if len(v) != 3 or not all(math.isfinite(x) for x in v) or math.hypot(*v) > 0.88:
        raise UserError(f"--head must be three numbers X,Y,Z in m within the 0.88 m sphere radius, got {text!r}")
    return v  # type: ignore[return-value]


def default_out(log: Path) -> Path:
    return log.with_name(f"{log.stem}.report")


def _claim(out: Path) -> None:
    """UserError when `out` is a file, or a folder holding anything but an earlier report."""
    if out.exists() and not out.is_dir():
        raise UserError(f"--out {out} is a file, not a folder")
    if out.is_dir() and any(out.iterdir()):
        try:
            earlier = json.loads((out / REPORT_FILES[1]).read_text()).get("format") == REPORT_FORMAT
        except (OSError, ValueError, AttributeError):
            earlier = False
        if not earlier:
            raise UserError(f"--out {out} holds other files (not an earlier report): choose an empty or new folder")


def describe(log: RunLog) -> dict[str, Any]:
    """What was flown, for the report's header."""
    m = log.meta
    ctrl = m.get("controller")
    return {"log": str(log.path), "maneuver": m.get("maneuver"), "aircraft": m.get("aircraft"), "scenario": m.get("scenario"),
            "controller": ctrl.get("name") if isinstance(ctrl, dict) else ctrl, "plant": m.get("plant"), "seed": m.get("seed"),
            "status": m.get("status"), "rows": log.rows}  # fmt: skip


def _analysed(path: Path, offset: tuple[float, float, float]) -> tuple[RunLog, Report]:
    try:
        log = read_run_log(path)
    except RunLogError as exc:
        raise UserError(str(exc)) from None
    try:
        return log, analyse(head_motion(log, offset))
    except ValueError as exc:
        raise UserError(f"{path}: {exc}") from None


def _print_table(rows: list[list[str]]) -> None:
    widths = [max(len(r[j]) for r in rows) for j in range(len(rows[0]))]
    for r in rows:
        print("  ".join(v.rjust(w) if j else v.ljust(w) for j, (v, w) in enumerate(zip(r, widths))).rstrip())


def run(args: argparse.Namespace) -> int:
    log_path, out, offset = args.log, args.out, parse_head(args.head)
    log, report = _analysed(log_path, offset)
    out = out or default_out(log_path)
    comparison = None
    if args.compare is not None:
        log_b, report_b = _analysed(args.compare, offset)
        try:
            comparison = (compare_runs(log.meta, report, log_b.meta, report_b), describe(log_b))
        except ValueError as exc:
            raise UserError(f"--compare {args.compare}: {exc}") from None
    _claim(out)
    meta = describe(log)
    try:
        paths = write_report(report, meta, out, comparison)
    except OSError as exc:
        raise UserError(f"cannot write the report in {out}: {exc}") from None
    _print_table(table_rows(report))
    if (vector := force_error_rms(report)) is not None:
        print(f"perceived specific-force error (vector) RMS {vector:.3g} m/s^2")
    for line in [*headline(report), *report.notes]:
        print(line)
    if comparison is not None:
        print(f"\nagainst {args.compare} ({comparison[0].label_a} / {comparison[0].label_b}):")
        _print_table(comparison_rows(comparison[0]))
    print(f"report {paths[0]} (figures: {paths[1]}, {len(paths) - 2} PNG)")
    return 0
