#!/usr/bin/env python3
"""smp-flightsim command line: each command's arguments and work are its module's in
`smp_flightsim.commands`; this only builds the parser from them and dispatches."""

from __future__ import annotations

import argparse
import importlib
import sys


def _parser(argv: list[str]) -> argparse.ArgumentParser:
    """The parser; when argv names a command, with that command alone (only its module, and what it
    imports, is loaded: a command starts as fast as its own work allows)."""
    from smp_flightsim import __version__
    from smp_flightsim.commands import COMMANDS

    p = argparse.ArgumentParser(prog="smp-flightsim", description="Motion cueing and tracking control for a spherical motion platform.")
    p.add_argument("--version", action="version", version=f"smp-flightsim {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    chosen = [argv[0]] if argv and argv[0] in COMMANDS else list(COMMANDS)
    for name in chosen:
        module = importlib.import_module(f"smp_flightsim.commands.{COMMANDS[name]}")
        command = sub.add_parser(name, help=module.HELP, description=getattr(module, "DESCRIPTION", None))
        module.add_arguments(command)
        command.set_defaults(run=module.run)
    return p


def main(argv: list[str] | None = None) -> int:
    from smp_flightsim.commands.errors import UserError, report

    argv = sys.argv[1:] if argv is None else argv
    args = _parser(argv).parse_args(argv)
    try:
        return args.run(args)
    except UserError as exc:
        return report(exc)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
