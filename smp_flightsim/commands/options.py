"""Options that several commands share, each written once: a command's `add_arguments` calls these."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from smp_flightsim.commands.errors import UserError

if TYPE_CHECKING:
    from cueing.chain import Cueing
    from smp_flightsim.closedloop.flight import FlightSpec
    from smp_flightsim.model.rig import Rig
    from smp_flightsim.paper.scenario import Scenario

RUNS_DIR = Path("runs")  # where logs and results go when the user names none (relative to the working directory)


def controller(p: argparse.ArgumentParser, default: str | None = "dob-smc", help: str | None = None) -> None:
    from smp_flightsim.control.registry import FACTORIES

    p.add_argument("--controller", choices=sorted(FACTORIES), default=default, help=help)


def uncertainty(p: argparse.ArgumentParser, default: str | None = "rig", help: str | None = None) -> None:
    from smp_flightsim.model.uncertainty import PRESETS

    what = help or f"the plant (default {default})"
    p.add_argument("--uncertainty", default=default, metavar="NAME|FILE",
                   help=f"{what}: a preset ({', '.join(PRESETS)}) or a rig description file (.toml, docs/rig.md; `launch.py rig show`)")  # fmt: skip


def rig_of(name: str, option: str = "--uncertainty") -> Rig:
    """The preset or rig description file `option` names; UserError in one line otherwise."""
    from smp_flightsim.model.rig import RigError, resolve

    try:
        return resolve(name)
    except RigError as exc:
        raise UserError(f"{option}: {exc}" if option else str(exc)) from None


def cueing(p: argparse.ArgumentParser) -> None:
    from cueing.chain import CUEING_MODES

    p.add_argument("--cueing", choices=CUEING_MODES, default="one-to-one",
                   help="the attitude: one-to-one (the default), tilt (tilted at 3 deg/s to put gravity along the aircraft's load), "
                        "perceptual (chosen by optimisation on the vestibular models); docs/cueing.md")  # fmt: skip
    p.add_argument("--cueing-file", type=Path, default=None, metavar="FILE",
                   help="TOML of the tilting modes' parameters: [tilt] rate_deg_s, [perceptual] weights, thresholds, sample_hz, ...")  # fmt: skip


def cueing_of(args: argparse.Namespace) -> Cueing:
    """The `cueing.chain.Cueing` the --cueing options ask for; UserError on a bad file."""
    from cueing.chain import Cueing, CueingFileError, load_cueing

    if args.cueing_file is None:
        return Cueing(args.cueing)
    if args.cueing == "one-to-one":
        raise UserError("--cueing-file needs --cueing tilt or perceptual")
    try:
        return load_cueing(args.cueing_file, args.cueing)
    except CueingFileError as exc:
        raise UserError(str(exc)) from None


def seed(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seed", type=int, default=0)


def jobs(p: argparse.ArgumentParser, default: int | None = 2, help: str = "processes (default 2)") -> None:
    p.add_argument("--jobs", type=int, default=default, metavar="N" if default is None else None, help=help)


def log(p: argparse.ArgumentParser, help: str, metavar: str = "PATH") -> None:
    p.add_argument("--log", type=Path, default=None, metavar=metavar, help=help)


def duration(p: argparse.ArgumentParser, help: str) -> None:
    p.add_argument("--duration", dest="duration_s", type=float, default=None, metavar="S", help=help)


def rig_link(p: argparse.ArgumentParser, plant_help: str, hardware_help: str, insecure_help: str) -> None:
    """--plant sim|hardware, --hardware HOST:PORT, --key-file, --insecure-no-key (`hardware_config`)."""
    p.add_argument("--plant", choices=("sim", "hardware"), default="sim", help=plant_help)
    p.add_argument("--hardware", default=None, metavar="HOST:PORT", help=hardware_help)
    p.add_argument("--key-file", type=Path, default=None, metavar="PATH", help="the rig's secret key (made by `launch.py key-file`): the link is authenticated (protocol version 3)")
    p.add_argument("--insecure-no-key", action="store_true", help=insecure_help)


def viewer(p: argparse.ArgumentParser, host_help: str = "viewer address (default 127.0.0.1; anything else is reachable by others)",
           port_help: str = "viewer port (default 8080; the next free one if busy)") -> None:  # fmt: skip
    p.add_argument("--host", default="127.0.0.1", help=host_help)
    p.add_argument("--port", type=int, default=8080, help=port_help)


def view_switch(p: argparse.ArgumentParser, view_help: str, no_view_help: str) -> None:
    group = p.add_mutually_exclusive_group()
    group.add_argument("--view", action="store_true", help=view_help)
    group.add_argument("--no-view", action="store_true", help=no_view_help)


def names(text: str | None) -> list[str] | None:
    """A comma-separated list of names (None when not given)."""
    return [n for n in text.split(",") if n] if text else None


def suite_cases(names: list[str] | None, rig: Rig | None = None) -> tuple[list[FlightSpec], list[Scenario]]:
    """The suite's flights (`closedloop.flight.SUITE_FLIGHTS`) and built-in scenarios among `names`
    (all of both when None), on `rig` when given (`Scenario.on_rig`; the flights fly it, as on the
    rig preset otherwise); UserError naming the choices for an unknown scenario."""
    from aircraft.maneuver import resolve as resolve_maneuver
    from smp_flightsim.closedloop.flight import SUITE_FLIGHTS, FlightSpec
    from smp_flightsim.paper.scenario import ScenarioError, suite

    try:
        flights = list(SUITE_FLIGHTS) if names is None else [n for n in names if n in SUITE_FLIGHTS]
        scenarios = suite() if names is None else suite([n for n in names if n not in SUITE_FLIGHTS])
    except ScenarioError as exc:
        raise UserError(str(exc)) from None
    if rig is None:
        return [FlightSpec(resolve_maneuver(f)) for f in flights], scenarios
    return [FlightSpec(resolve_maneuver(f), uncertainty=rig.uncertainty, sensors=rig.sensors) for f in flights], [s.on_rig(rig) for s in scenarios]


def three_numbers(text: str | None, option: str, what: str) -> tuple[float, float, float] | None:
    """Three comma-separated numbers (None when not given); UserError naming `option` otherwise."""
    if text is None:
        return None
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 3:
        raise UserError(f"{option} must be three numbers {what}, got {text!r}")
    return values  # type: ignore[return-value]
