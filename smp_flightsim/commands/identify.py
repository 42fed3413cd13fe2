"""`launch.py identify LOG... [--out FILE.toml] [--report DIR]`: the rig's parameters from its run logs."""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

from smp_flightsim.commands.errors import UserError
from smp_flightsim.files import write_atomic
from smp_flightsim.identify.result import describe, identify, rig_text
from smp_flightsim.identify.signals import IdentifyError
from smp_flightsim.model.rig import PARAMETER_OF

HELP = "identify the rig (inertia, mass, centre of mass, friction, slip, AHRS noise, command delay) from its run logs"
DESCRIPTION = ("Estimates the rig description from run logs of the identification excitation (`launch.py simulate --scenario identification`, "
               "or the same on the rig): each parameter with a 95 % interval and whether the logs made it observable; writes the rig "
               "description file (--out) that every --uncertainty takes. docs/rig.md, Identifying a rig.")  # fmt: skip


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("logs", nargs="+", type=Path, metavar="LOG", help="run logs (CSV with its sidecar) of the excitation")
    p.add_argument("--out", type=Path, default=None, metavar="FILE.toml", help="write the identified rig description here")
    p.add_argument("--report", type=Path, default=None, metavar="DIR", help="write identify.json (every parameter, its interval, observable) here")
    p.add_argument("--name", default=None, help="the rig's name in the file (default: the --out file's stem, else identified)")


def run(args: argparse.Namespace) -> int:
    if args.out is not None and args.out.suffix != ".toml":
        raise UserError(f"--out must name a .toml file, got {args.out}")
    start = time.perf_counter()
    try:
        estimates, _ = identify(list(args.logs))
    except IdentifyError as exc:
        raise UserError(str(exc)) from None
    wall = time.perf_counter() - start
    print(f"{'parameter':<28} {'estimate':>10}  {'95 % interval':<24} observable")
    for c, e in estimates.items():
        known = math.isfinite(e.estimate)
        interval = f"[{e.ci_low:.4g}, {e.ci_high:.4g}]" if known else "-"
        value = f"{e.estimate:10.4g}" if known else f"{'-':>10}"
        print(f"{c:<28} {value}  {interval:<24} {'yes' if e.observable else 'no: ' + e.why}")
    observable = sum(e.observable for e in estimates.values())
    print(f"{observable} of {len(estimates)} parameters observable from {len(args.logs)} log(s); {wall:.1f} s ({', '.join(sorted({PARAMETER_OF[c].name for c, e in estimates.items() if not e.observable}))} not)")
    name = args.name or (args.out.stem if args.out is not None else "identified")
    try:
        if args.report is not None:
            args.report.mkdir(parents=True, exist_ok=True)
            write_atomic(args.report / "identify.json", json.dumps(describe(estimates, list(args.logs)), indent=1) + "\n")
            print(f"report {args.report / 'identify.json'}")
        if args.out is not None:
            write_atomic(args.out, rig_text(estimates, name, list(args.logs)))
            print(f"rig description {args.out} (fly it: --uncertainty {args.out})")
    except OSError as exc:
        raise UserError(f"cannot write: {exc.strerror or exc}") from None
    return 0
