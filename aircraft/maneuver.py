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

import math
import re
import tomllib
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from aircraft.properties import CONTROLS, DEG, FT, KT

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


def _line_of(text: str, key: str) -> int | None:
    for i, line in enumerate(text.splitlines(), start=1):
        if re.match(rf"\s*{re.escape(key)}\s*=", line) or line.strip() == f"[{key}]" or line.strip() == f"[[{key}]]":
            return i
    return None


def _number(d: dict[str, Any], key: str, lo: float, hi: float, default: float | None = None) -> float:
    if key not in d:
        if default is None:
            raise KeyError(key)
        return default
    v = d[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or not lo <= v <= hi:
        raise ValueError(key, f"{key} must be a number in [{lo:g}, {hi:g}], got {v!r}")
    return float(v)


def _check_keys(d: Any, allowed: set[str], where: str) -> None:
    if not isinstance(d, dict):
        raise ValueError(where, f"{where} must be a table")
    for k in d:
        if k not in allowed:
            raise ValueError(k, f"unknown key {k!r} in {where}")


def maneuver_from_dict(d: dict[str, Any], source: str) -> Maneuver:
    """Validate parsed TOML; raises ValueError(key, message)."""
    _check_keys(d, {"name", "description", "aircraft", "duration_s", "rate_hz", "initial", "trim", "perturbation", "inputs", "mode"}, "the file")
    for key in ("name", "aircraft", "initial", "mode"):
        if key not in d:
            raise ValueError(key, f"missing key {key!r}")
    ini = d["initial"]
    _check_keys(ini, {"altitude_ft", "airspeed_kcas", "heading_deg", "latitude_deg", "longitude_deg"}, "[initial]")
    trim = d.get("trim", {"mode": "full"})
    _check_keys(trim, {"mode"}, "[trim]")
    if trim.get("mode", "full") not in TRIM_MODES:
        raise ValueError("mode", f"trim mode must be one of {', '.join(TRIM_MODES)}")
    pert = d.get("perturbation", {})
    _check_keys(pert, {"airspeed_delta_kt"}, "[perturbation]")
    duration = _number(d, "duration_s", 1.0, 3600.0, 60.0)
    inputs = []
    raw_inputs = d.get("inputs", [])
    if not isinstance(raw_inputs, list):
        raise ValueError("inputs", "inputs must be an array of tables ([[inputs]])")
    for item in raw_inputs:
        _check_keys(item, {"control", "start_s", "stop_s", "value"}, "[[inputs]]")
        if item.get("control") not in CONTROLS:
            raise ValueError("control", f"control must be one of {', '.join(CONTROLS)}, got {item.get('control')!r}")
        start = _number(item, "start_s", 0.0, duration)
        stop = _number(item, "stop_s", start, 1e9)
        inputs.append(ControlInput(item["control"], start, stop, _number(item, "value", -1.0, 1.0)))
    mode = d["mode"]
    _check_keys(mode, {"name", "signal", "fit_from_s"}, "[mode]")
    if mode.get("signal") not in MODE_SIGNALS:
        raise ValueError("signal", f"mode signal must be one of {', '.join(MODE_SIGNALS)}")
    aircraft = d["aircraft"]
    if not isinstance(aircraft, str) or not aircraft:
        raise ValueError("aircraft", "aircraft must be a name such as c172x")
    return Maneuver(
        name=str(d["name"]),
        description=str(d.get("description", "")),
        aircraft=aircraft,
        duration_s=duration,
        rate_hz=_number(d, "rate_hz", 10.0, 1000.0, 120.0),
        altitude_m=_number(ini, "altitude_ft", -1000.0, 100000.0, 4000.0) * FT,
        airspeed_cas_m_s=_number(ini, "airspeed_kcas", 10.0, 1000.0, 100.0) * KT,
        heading_rad=_number(ini, "heading_deg", -360.0, 360.0, 0.0) * DEG,
        latitude_rad=_number(ini, "latitude_deg", -89.0, 89.0, 0.0) * DEG,
        longitude_rad=_number(ini, "longitude_deg", -180.0, 180.0, 0.0) * DEG,
        trim=trim.get("mode", "full"),
        airspeed_delta_m_s=_number(pert, "airspeed_delta_kt", -100.0, 100.0, 0.0) * KT,
        inputs=tuple(inputs),
        mode_name=str(mode.get("name", d["name"])),
        mode_signal=mode["signal"],
        mode_fit_from_s=_number(mode, "fit_from_s", 0.0, duration, 0.0),
        source=source,
    )


def load_maneuver(path: str | Path) -> Maneuver:
    """A maneuver file; `ManeuverError` naming the file and line on any problem."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ManeuverError(f"{path}: cannot read ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise ManeuverError(f"{path}: not a text file") from None
    try:
        d = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ManeuverError(f"{path}: {exc}") from None
    try:
        return maneuver_from_dict(d, str(path))
    except KeyError as exc:
        raise ManeuverError(f"{path}: missing key {exc.args[0]!r}") from None
    except ValueError as exc:
        key, message = exc.args if len(exc.args) == 2 else (None, str(exc))
        line = _line_of(text, key) if key else None
        raise ManeuverError(f"{path}:{line}: {message}" if line else f"{path}: {message}") from None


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
