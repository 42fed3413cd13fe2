"""`launch.py emulate-hardware`: the simulated rig behind the UDP protocol, in real time."""

from __future__ import annotations

import signal
import sys
import threading
from dataclasses import dataclass
from pathlib import Path

from smp_flightsim.closedloop.warmup import ensure_compiled
from smp_flightsim.commands.errors import UserError
from smp_flightsim.commands.keyfile import rig_key, warn_unauthenticated
from smp_flightsim.hardware.auth import key_id
from smp_flightsim.hardware.emulator import EmulatorParams, Faults, RigEmulator
from smp_flightsim.model.plant import PlantParams
from smp_flightsim.model.uncertainty import preset


@dataclass(frozen=True)
class EmulateArgs:
    port: int
    host: str = "127.0.0.1"
    uncertainty: str = "rig"
    seed: int = 0
    feedback_rate_hz: float = 250.0
    drop: float = 0.0
    delay_ms: float = 0.0
    jitter_ms: float = 0.0
    corrupt: float = 0.0
    die_after_s: float | None = None
    protocol: int = 2  # without a key: the protocol version the emulated target speaks (1: an old rig, Euler-angle AHRS)
    key_file: Path | None = None  # the rig's key: version 3, authenticated
    insecure_no_key: bool = False


def run(args: EmulateArgs) -> int:
    if not 0 <= args.port < 65536:
        raise UserError(f"--port must be 0..65535 (0: any free port), got {args.port}")
    if args.key_file is not None and args.protocol != 2:
        raise UserError("--protocol 1 is an old, unauthenticated rig: it takes no --key-file (use --insecure-no-key)")
    key = rig_key(args.key_file, args.insecure_no_key)
    try:
        faults = Faults(args.drop, args.delay_ms, args.jitter_ms, args.corrupt, args.die_after_s)
        params = EmulatorParams(PlantParams(uncertainty=preset(args.uncertainty)), args.feedback_rate_hz, faults=faults, seed=args.seed,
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
          f"uncertainty '{args.uncertainty}', watchdog {params.watchdog_s * 1e3:.0f} ms, protocol version {emulator.version}"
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
