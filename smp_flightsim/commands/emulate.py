"""`launch.py emulate-hardware`: the simulated rig behind the UDP protocol, in real time."""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from pathlib import Path

from smp_flightsim.closedloop.warmup import ensure_compiled
from smp_flightsim.commands import options
from smp_flightsim.commands.errors import UserError
from smp_flightsim.commands.keyfile import rig_key, warn_unauthenticated
from smp_flightsim.hardware.auth import key_id
from smp_flightsim.hardware.emulator import EmulatorParams, Faults, RigEmulator
from smp_flightsim.model.plant import PlantParams

HELP = "the simulated rig behind the UDP hardware protocol, in real time (for fly --plant hardware)"
DESCRIPTION = ("Steps the simulated plant in real time behind docs/hardware-protocol.md: velocity-controlled drives, "
               "a 100 ms command watchdog, feedback at 250 Hz to the first host that sends a valid command, and fault injection.")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--port", type=int, required=True, help="UDP port to listen on (0: any free port, printed)")
    p.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1)")
    options.uncertainty(p)
    options.seed(p)
    p.add_argument("--feedback-rate", dest="feedback_rate_hz", type=float, default=250.0, metavar="HZ",
                   help="feedback packets per second (default 250; must divide the 1 kHz plant rate)")  # fmt: skip
    p.add_argument("--drop", type=float, default=0.0, metavar="FRAC", help="fraction of datagrams lost, each direction")
    p.add_argument("--delay-ms", type=float, default=0.0, metavar="MS", help="added latency, each direction")
    p.add_argument("--jitter-ms", type=float, default=0.0, metavar="MS", help="extra latency, uniform in [0, MS]")
    p.add_argument("--corrupt", type=float, default=0.0, metavar="FRAC", help="fraction of datagrams with one bit flipped")
    p.add_argument("--die-after", dest="die_after_s", type=float, default=None, metavar="S", help="stop dead after S seconds (a crashed target)")
    p.add_argument("--protocol", type=int, choices=(1, 2), default=2,
                   help="with --insecure-no-key: the protocol version to speak (default 2; 1: an old rig whose AHRS reports Euler angles)")  # fmt: skip
    p.add_argument("--key-file", type=Path, default=None, metavar="PATH",
                   help="the rig's secret key: only an outer loop holding it can enable or move the rig (protocol version 3)")  # fmt: skip
    p.add_argument("--insecure-no-key", action="store_true",
                   help="serve the unauthenticated protocol (versions 2 or 1): whoever sends a valid command first takes the rig")  # fmt: skip


def run(args: argparse.Namespace) -> int:
    if not 0 <= args.port < 65536:
        raise UserError(f"--port must be 0..65535 (0: any free port), got {args.port}")
    if args.key_file is not None and args.protocol != 2:
        raise UserError("--protocol 1 is an old, unauthenticated rig: it takes no --key-file (use --insecure-no-key)")
    key = rig_key(args.key_file, args.insecure_no_key)
    try:
        faults = Faults(args.drop, args.delay_ms, args.jitter_ms, args.corrupt, args.die_after_s)
        rig = options.rig_of(args.uncertainty)
        params = EmulatorParams(PlantParams(uncertainty=rig.uncertainty, sensors=rig.sensors), args.feedback_rate_hz, faults=faults, seed=args.seed,
                                protocol=args.protocol, key=key)  # fmt: skip
    except ValueError as exc:
        raise UserError(str(exc)) from None
    ensure_compiled()
    try:
        emulator = RigEmulator(params, (args.host, args.port))
    except OSError as exc:
        raise UserError(str(exc.strerror or exc)) from None
    host, port = emulator.endpoint.address
    if key is None:
        warn_unauthenticated("the emulated rig")
    print(f"emulator listening on {host}:{port} (plant {params.plant.plant_rate_hz:g} Hz, feedback {params.feedback_rate_hz:g} Hz, "
          f"uncertainty '{rig.name}', watchdog {params.watchdog_s * 1e3:.0f} ms, protocol version {emulator.version}"
          f"{f', authenticated with key {key_id(key)}' if key else ', UNAUTHENTICATED'}); Ctrl-C to stop", flush=True)  # fmt: skip
    stop = threading.Event()
    previous = signal.signal(signal.SIGTERM, lambda *_: stop.set())
    try:
        why = emulator.run(stop.is_set)
    except KeyboardInterrupt:
        why = "interrupted"
    finally:
        signal.signal(signal.SIGTERM, previous)
        emulator.close()
    print(f"emulator {why}; " + ", ".join(f"{k} {v}" for k, v in emulator.stats().items()), file=sys.stderr, flush=True)
    return 0
