"""`launch.py rig show NAME|FILE`: a rig description (a preset or a file) as the file that says it."""

from __future__ import annotations

import argparse
from pathlib import Path

from smp_flightsim.commands import options
from smp_flightsim.commands.errors import UserError
from smp_flightsim.files import write_atomic
from smp_flightsim.model.rig import PARAMETER_OF, catalogued, dumps

HELP = "print a rig description (a preset, or check and print a file): the file every --uncertainty takes"
DESCRIPTION = ("Prints the rig description of a preset or of a file in the parameter catalogue's names and units (docs/rig.md): "
               "`launch.py rig show rig --out my-rig.toml` writes the rig preset as a file to edit.")  # fmt: skip


def add_arguments(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="action", required=True)
    show = sub.add_parser("show", help="print one (or write it with --out)")
    show.add_argument("rig", metavar="NAME|FILE", help="a preset's name or a rig description file")
    show.add_argument("--out", type=Path, default=None, metavar="FILE", help="write it to FILE instead of printing it")


def run(args: argparse.Namespace) -> int:
    rig = options.rig_of(args.rig, "")
    described = {c: p.doc for c, p in PARAMETER_OF.items()}
    header = f"rig description {rig.name!r}" + (f" (from {rig.source})" if rig.source else " (preset)")
    text = dumps(rig, described, header + "\nunits as in the names; inertia and mass beyond Table I's; a column left out is 0 (the sensors: their defaults)")
    if args.out is None:
        print(text, end="")
        return 0
    try:
        write_atomic(args.out, text)
    except OSError as exc:
        raise UserError(f"cannot write {args.out}: {exc.strerror or exc}") from None
    values, extras = catalogued(rig)
    print(f"wrote {args.out} ({len(values)} parameters{f', {len(extras)} further components' if extras else ''})")
    return 0
