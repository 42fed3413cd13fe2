"""`launch.py identify LOG... [--out FILE.toml] [--report DIR] [--campaign FILE.toml]`: the rig's
parameters from its run logs; `launch.py identify --compare FILE.toml LOG... [--against NAME|FILE]`:
how well a rig description predicts logs it was not identified from."""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import replace
from pathlib import Path

from smp_flightsim.commands import options
from smp_flightsim.commands.errors import UserError
from smp_flightsim.files import write_atomic
from smp_flightsim.identify.result import identify_logs, rig_text
from smp_flightsim.identify.signals import IdentifyError
from smp_flightsim.model.rig import PARAMETER_OF

HELP = "identify the rig (inertia, mass, centre of mass, friction, slip, AHRS noise, command delay) from its run logs"
DESCRIPTION = ("Estimates the rig description from run logs of the identification excitation (`launch.py simulate --scenario identification`, "
               "or the same on the rig): each parameter with a 95 % interval and whether the logs made it observable; writes the rig "
               "description file (--out) that every --uncertainty takes. docs/rig.md, Identifying a rig.")  # fmt: skip


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("logs", nargs="+", type=Path, metavar="LOG", help="run logs (CSV with its sidecar) of the excitation")
    p.add_argument("--out", type=Path, default=None, metavar="FILE.toml", help="write the identified rig description here")
    p.add_argument("--report", type=Path, default=None, metavar="DIR",
                   help="write identify.json (every parameter, its interval, observable) and report.html (the fits, as PNGs too) here")
    p.add_argument("--name", default=None, help="the rig's name in the file (default: the --out file's stem, else identified)")
    p.add_argument("--campaign", type=Path, default=None, metavar="FILE.toml",
                   help="write a campaign that draws each identified parameter within its interval (needs --out: the rig it starts from)")
    p.add_argument("--compare", type=Path, default=None, metavar="FILE.toml",
                   help="instead of identifying: the fit per cent of this rig description's predictions on the LOGs (held-out data)")
    p.add_argument("--against", default="none", metavar="NAME|FILE",
                   help="with --compare, the baseline shown beside it (default none: Table I, the model the controllers are designed on)")


def _compare(args: argparse.Namespace) -> int:
    from smp_flightsim.identify.compare import CHANNELS, Model, compare

    if args.out is not None or args.report is not None or args.campaign is not None:
        raise UserError("--compare judges a rig description: it writes nothing (drop --out, --report and --campaign)")
    rig = options.rig_of(str(args.compare), "--compare")
    baseline = options.rig_of(args.against, "--against")
    models = [Model.of(rig), Model.of(baseline)]
    if models[0].name == models[1].name:
        models[1] = replace(models[1], name=f"{models[1].name} (--against)")
    try:
        fits = compare(models, list(args.logs))
    except IdentifyError as exc:
        raise UserError(str(exc)) from None
    worst: dict[str, float] = {m.name: math.inf for m in models}
    for lf in fits:
        print(f"{lf.path}: fit per cent, one control step ahead (still axes in brackets)")
        print(f"  {'model':<24}" + "".join(f"{c:>11}" for c in CHANNELS))
        for m in models:
            cells = []
            for c in CHANNELS:
                v = lf.fits[m.name][c]
                cell = f"{v:.1f}" if math.isfinite(v) else "-"
                cells.append(f"{cell if lf.moving[c] else '(' + cell + ')':>11}")
                if lf.moving[c] and c.startswith("u"):
                    worst[m.name] = min(worst[m.name], v)
            print(f"  {m.name:<24}" + "".join(cells))
    print("worst fit on a moving commanded channel (u1..u6): " + ", ".join(f"{n} {v:.1f} %" for n, v in worst.items()))
    return 0


def run(args: argparse.Namespace) -> int:
    if args.compare is not None:
        return _compare(args)
    if args.out is not None and args.out.suffix != ".toml":
        raise UserError(f"--out must name a .toml file, got {args.out}")
    if args.campaign is not None and (args.campaign.suffix != ".toml" or args.out is None):
        raise UserError("--campaign FILE.toml needs --out FILE.toml too: the campaign starts from the identified rig's file")
    start = time.perf_counter()
    try:
        found = identify_logs(list(args.logs))
    except IdentifyError as exc:
        raise UserError(str(exc)) from None
    wall = time.perf_counter() - start
    estimates = found.estimates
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
            from smp_flightsim.identify.report import write_report

            written = write_report(found, list(args.logs), args.report)
            print(f"report {written[1]} and {written[0]}")
        if args.out is not None:
            write_atomic(args.out, rig_text(estimates, name, list(args.logs)))
            print(f"rig description {args.out} (fly it: --uncertainty {args.out})")
        if args.campaign is not None:
            from smp_flightsim.campaign.identified import campaign_text

            write_atomic(args.campaign, campaign_text(estimates, args.out, args.campaign, list(args.logs)))
            print(f"campaign {args.campaign} (run it: launch.py campaign {args.campaign})")
    except OSError as exc:
        raise UserError(f"cannot write: {exc.strerror or exc}") from None
    return 0
