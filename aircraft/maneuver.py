"""Maneuvers as data: one TOML file each (built-ins in `aircraft/maneuvers/`).

    name = "phugoid"            description = "..."
    aircraft = "c172x"          duration_s = 120.0        rate_hz = 120.0   (JSBSim's step rate)
    [initial]   altitude_ft, airspeed_kcas, heading_deg, latitude_deg, longitude_deg
    [trim]      mode = "full" | "longitudinal" | "none"
    [perturbation]   airspeed_delta_kt = 6.0      (optional: after trim, restart at vt + delta with the
                                                   trimmed alpha and theta, without re-trimming)
    [[inputs]]  control = "rudder", start_s = 1.0, stop_s = 1.5, value = 0.1   (optional, held on
                                                   [start_s, stop_s), added to the trimmed command)
    [mode]      name = "dutch roll", signal = "beta" | "airspeed" | "theta" | "phi" | "r", fit_from_s = 2.0

Units at this edge are those named in the keys (ft, kt, deg); `Maneuver` holds SI.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from aircraft.properties import CONTROLS, DEG, FT, KT
from smp_flightsim.files import Table, load_toml

TRIM_MODES = {"full": 1, "longitudinal": 0, "none": None}
MODE_SIGNALS = ("airspeed", "theta", "phi", "beta", "r")
BUILTIN_DIR = Path(__file__).with_name("maneuvers")


class ManeuverError(ValueError):
    """A maneuver that cannot be flown; one line naming the file and, where known, the line."""


@dataclass(frozen=True)
class ControlInput:
    control: str
    start_s: float
    stop_s: float
    value: float


@dataclass(frozen=True)
class Maneuver:
    name: str
    description: str
    aircraft: str
    duration_s: float
    rate_hz: float
    altitude_m: float
    airspeed_cas_m_s: float
    heading_rad: float
    latitude_rad: float
    longitude_rad: float
    trim: str
    airspeed_delta_m_s: float
    inputs: tuple[ControlInput, ...]
    mode_name: str
    mode_signal: str
    mode_fit_from_s: float
    source: str = "<builtin>"

    def with_overrides(self, aircraft: str | None = None, altitude_ft: float | None = None, airspeed_kcas: float | None = None, duration_s: float | None = None) -> Maneuver:
        """A copy with the command line's overrides (edge units), validated."""
        changes: dict[str, Any] = {}
        if aircraft is not None:
            changes["aircraft"] = aircraft
        if altitude_ft is not None:
            if not -1000 <= altitude_ft <= 100000:
                raise ManeuverError(f"--altitude {altitude_ft} ft is out of range (-1000 to 100000)")
            changes["altitude_m"] = altitude_ft * FT
        if airspeed_kcas is not None:
            if not 10 <= airspeed_kcas <= 1000:
                raise ManeuverError(f"--airspeed {airspeed_kcas} kt is out of range (10 to 1000)")
            changes["airspeed_cas_m_s"] = airspeed_kcas * KT
        if duration_s is not None:
            if not 0 < duration_s <= 3600:
                raise ManeuverError(f"--duration {duration_s} s is out of range (0 to 3600)")
            changes["duration_s"] = duration_s
        return replace(self, **changes)


def maneuver_from_dict(d: Mapping[str, Any] | Table, source: str) -> Maneuver:
    """A `Maneuver` from parsed TOML (edge units -> SI); the table's error naming the key."""
    t = Table.of(d).only("name", "description", "aircraft", "duration_s", "rate_hz", "initial", "trim", "perturbation", "inputs", "mode")
    name, aircraft = t.text("name"), t.text("aircraft")
    if not aircraft:
        raise t.error("aircraft must be a name such as c172x", "aircraft")
    ini = t.table("initial", ("altitude_ft", "airspeed_kcas", "heading_deg", "latitude_deg", "longitude_deg"))
    trim = t.table("trim", ("mode",), optional=True).text("mode", "full", TRIM_MODES)
    pert = t.table("perturbation", ("airspeed_delta_kt",), optional=True)
    mode = t.table("mode", ("name", "signal", "fit_from_s"))
    duration = t.number("duration_s", 60.0, 1.0, 3600.0)
    inputs = []
    for item in t.tables("inputs", ("control", "start_s", "stop_s", "value")):
        control = item.text("control", choices=CONTROLS)
        start = item.number("start_s", lo=0.0, hi=duration)
        inputs.append(ControlInput(control, start, item.number("stop_s", lo=start, hi=1e9), item.number("value", lo=-1.0, hi=1.0)))
    return Maneuver(
        name=name,
        description=t.text("description", ""),
        aircraft=aircraft,
        duration_s=duration,
        rate_hz=t.number("rate_hz", 120.0, 10.0, 1000.0),
        altitude_m=ini.number("altitude_ft", 4000.0, -1000.0, 100000.0) * FT,
        airspeed_cas_m_s=ini.number("airspeed_kcas", 100.0, 10.0, 1000.0) * KT,
        heading_rad=ini.number("heading_deg", 0.0, -360.0, 360.0) * DEG,
        latitude_rad=ini.number("latitude_deg", 0.0, -89.0, 89.0) * DEG,
        longitude_rad=ini.number("longitude_deg", 0.0, -180.0, 180.0) * DEG,
        trim=trim,
        airspeed_delta_m_s=pert.number("airspeed_delta_kt", 0.0, -100.0, 100.0) * KT,
        inputs=tuple(inputs),
        mode_name=mode.text("name", name),
        mode_signal=mode.text("signal", choices=MODE_SIGNALS),
        mode_fit_from_s=mode.number("fit_from_s", 0.0, 0.0, duration),
        source=source,
    )


def load_maneuver(path: str | Path) -> Maneuver:
    """A maneuver file; `ManeuverError` naming the file and, where known, the line on any problem."""
    path = Path(path)
    return load_toml(path, ManeuverError, lambda t: maneuver_from_dict(t, str(path)))


def builtin_maneuvers() -> dict[str, Path]:
    """Built-in maneuver files by name."""
    return {p.stem: p for p in sorted(BUILTIN_DIR.glob("*.toml"))}


def resolve(name_or_path: str) -> Maneuver:
    """A built-in maneuver by name, or a maneuver file."""
    builtins = builtin_maneuvers()
    if name_or_path in builtins:
        return load_maneuver(builtins[name_or_path])
    if name_or_path.endswith(".toml"):
        return load_maneuver(name_or_path)
    raise ManeuverError(f"unknown maneuver {name_or_path!r}; choose from {', '.join(builtins)} or give a .toml file")
