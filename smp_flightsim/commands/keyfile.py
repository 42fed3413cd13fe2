"""`launch.py key-file PATH`: a new rig key, readable by its owner only; and the one way the rig
link's commands turn --key-file / --insecure-no-key into a key (`hardware.auth`)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from smp_flightsim.commands.errors import UserError
from smp_flightsim.hardware.auth import KeyFileError, create_key_file, key_id, read_key_file

HELP = "make a new rig key file (owner-only permissions) for emulate-hardware and fly / live --plant hardware --key-file"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("path", type=Path, metavar="PATH", help="the key file to create (never overwritten)")


def run(args: argparse.Namespace) -> int:
    path = args.path
    try:
        key = create_key_file(path)
    except KeyFileError as exc:
        raise UserError(str(exc)) from None
    print(f"wrote a new rig key to {path} (id {key_id(key)}, mode 0600); give it to the rig (emulate-hardware --key-file {path}) "
          "and to the outer loop (fly / live --plant hardware --key-file), by a private way")
    return 0


def rig_key(key_file: Path | None, insecure: bool) -> bytes | None:
    """The key for the rig link (None with --insecure-no-key: say so with `warn_unauthenticated`
    when the link starts); UserError when neither or both are given, or the key file is unusable."""
    if key_file is not None and insecure:
        raise UserError("--key-file and --insecure-no-key exclude each other")
    if key_file is None and not insecure:
        raise UserError("the rig link needs the rig's key: --key-file PATH (make one with `launch.py key-file PATH`), or --insecure-no-key "
                        "to run it unauthenticated (anyone who can reach it could move the rig)")
    if insecure:
        return None
    assert key_file is not None
    try:
        return read_key_file(key_file)
    except KeyFileError as exc:
        raise UserError(str(exc)) from None


def warn_unauthenticated(side: str) -> None:
    """Say on the terminal that `side` runs the rig link without authentication."""
    print(f"warning: {side} runs WITHOUT authentication (--insecure-no-key): any process that can reach the link can command the rig",
          file=sys.stderr, flush=True)
