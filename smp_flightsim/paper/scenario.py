"""Scenarios: a typed, file-loadable definition of one experiment (reference, start, uncertainty).

File format (TOML; vectors are [X, Y, Z, roll, pitch, yaw] in m and deg, as the key names say;
translation is about the neutral point):

    name = "sine-roll"            description = "..."           paper = "table_iv.sine"
    duration_s = 60.0             metric_from_s = 0.0           commanded_axes = ["roll"]
    uncertainty = "rig"           start_on_reference = false    (optional)
    [reference]   kind = "hold", pose_m_deg = [...]
                  or kind = "sinusoid", amplitude_m_deg, frequency_hz, phase_deg, offset_m_deg
    [initial]     pose_m_deg = [...], rate_m_deg_s = [...]          (optional, default rest at neutral;
                  the attitude as ZYX Euler angles, its rate as Euler rates)
    [[uncertainty_add]]      kind = "KinematicStep", start_s = 10.0, value = [...]   (SI fields)
    [[uncertainty_replace]]  kind = "CoulombFriction", torque = [...]                (SI fields)

The built-in scenarios live in `smp_flightsim/paper/scenarios/*.toml`.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from smp_flightsim.closedloop.metrics import AXES
from smp_flightsim.closedloop.reference import Hold, ReferenceTrajectory, Sinusoid
from smp_flightsim.files import read_toml
from smp_flightsim.model.params import MechanicalParams
from smp_flightsim.model.plant import InitialState, neutral_pose
from smp_flightsim.model.uncertainty import Uncertainty, component_from_dict, preset


class ScenarioError(ValueError):
    """A scenario file that cannot be used; the message names the file (and line for TOML errors)."""


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    duration_s: float
    reference: ReferenceTrajectory
    initial: InitialState
    uncertainty: Uncertainty
    metric_from_s: float
    commanded_axes: tuple[str, ...]
    paper: str | None = None


def _six(values: Any, what: str) -> list[float]:
    if not (isinstance(values, list) and len(values) == 6 and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)):
        raise ValueError(f"{what} must be a list of 6 numbers")
    out = [float(v) for v in values]
    if not all(math.isfinite(v) for v in out):
        raise ValueError(f"{what} must be finite")
    return out


def _si(values: Any, what: str) -> tuple[float, ...]:
    """[m, m, m, deg, deg, deg] -> SI."""
    out = _six(values, what)
    return tuple(out[:3] + [math.radians(v) for v in out[3:]])


def _check_keys(d: Any, allowed: set[str], where: str) -> None:
    if not isinstance(d, dict):
        raise ValueError(f"{where} must be a table")
    unknown = set(d) - allowed
    if unknown:
        raise ValueError(f"unknown key(s) {', '.join(sorted(unknown))} in {where}")


def _reference(d: dict[str, Any]) -> ReferenceTrajectory:
    _check_keys(d, {"kind", "pose_m_deg", "amplitude_m_deg", "frequency_hz", "phase_deg", "offset_m_deg"}, "[reference]")
    kind = d.get("kind")
    if kind == "hold":
        return Hold(_si(d.get("pose_m_deg", [0] * 6), "reference.pose_m_deg"))  # type: ignore[arg-type]
    if kind == "sinusoid":
        phase = tuple(math.radians(v) for v in _six(d.get("phase_deg", [0] * 6), "reference.phase_deg"))
        f = d.get("frequency_hz")
        if not isinstance(f, (int, float)):
            raise ValueError("reference.frequency_hz must be a number")
        return Sinusoid(
            _si(d.get("amplitude_m_deg"), "reference.amplitude_m_deg"),  # type: ignore[arg-type]
            float(f),
            phase,  # type: ignore[arg-type]
            _si(d.get("offset_m_deg", [0] * 6), "reference.offset_m_deg"),  # type: ignore[arg-type]
        )
    raise ValueError(f"reference.kind must be hold or sinusoid, got {kind!r}")


_KEYS = {
    "name", "description", "paper", "duration_s", "metric_from_s", "uncertainty", "commanded_axes",
    "start_on_reference", "reference", "initial", "uncertainty_add", "uncertainty_replace",
}  # fmt: skip


def scenario_from_dict(d: dict[str, Any], mech: MechanicalParams = MechanicalParams()) -> Scenario:
    """Build a `Scenario` from parsed TOML; ValueError naming the offending key."""
    unknown = set(d) - _KEYS
    if unknown:
        raise ValueError(f"unknown key(s) {', '.join(sorted(unknown))}")
    for key in ("name", "duration_s", "reference"):
        if key not in d:
            raise ValueError(f"missing key {key!r}")
    duration = d["duration_s"]
    if not (isinstance(duration, (int, float)) and 0 < duration < 1e5):
        raise ValueError("duration_s must be a positive number of seconds")
    metric_from = float(d.get("metric_from_s", 0.0))
    if not 0 <= metric_from < duration:
        raise ValueError("metric_from_s must lie in [0, duration_s)")
    axes = tuple(d.get("commanded_axes", []))
    if not axes or any(a not in AXES for a in axes):
        raise ValueError(f"commanded_axes must name some of {', '.join(AXES)}")
    unc = preset(str(d.get("uncertainty", "rig")))
    for item in d.get("uncertainty_add", []):
        unc = unc + component_from_dict(item)
    for item in d.get("uncertainty_replace", []):
        unc = unc.replacing(component_from_dict(item))
    reference = _reference(d["reference"])
    neutral = neutral_pose(mech)
    if d.get("start_on_reference", False):
        pose, rate, _ = reference.offsets(np.zeros(1))
        start = pose[0].copy()
        start[0:3] += neutral[0:3]
        initial = InitialState(tuple(float(v) for v in start), tuple(float(v) for v in rate[0]))
    else:
        init = d.get("initial", {})
        _check_keys(init, {"pose_m_deg", "rate_m_deg_s"}, "[initial]")
        pose6 = np.asarray(_si(init.get("pose_m_deg", [0] * 6), "initial.pose_m_deg"))
        pose6[0:3] += neutral[0:3]
        initial = InitialState.from_euler(tuple(float(v) for v in pose6), _si(init.get("rate_m_deg_s", [0] * 6), "initial.rate_m_deg_s"))
    return Scenario(
        name=str(d["name"]),
        description=str(d.get("description", "")),
        duration_s=float(duration),
        reference=reference,
        initial=initial,
        uncertainty=unc,
        metric_from_s=metric_from,
        commanded_axes=axes,
        paper=d.get("paper"),
    )


def load_scenario(path: str | Path) -> Scenario:
    """Load a scenario file; `ScenarioError` with the file (and line, for TOML syntax) on failure."""
    path = Path(path)
    d = read_toml(path, ScenarioError)
    try:
        return scenario_from_dict(d)
    except ValueError as exc:
        raise ScenarioError(f"{path}: {exc}") from None


_ORDER = ("step-roll", "sine-roll", "circle", "robust-kinematic", "robust-dynamic", "friction", "inertia", "inertia-minus")


def _builtin_files() -> list[Path]:
    folder = resources.files("smp_flightsim.paper.scenarios")
    return sorted(Path(str(folder / p.name)) for p in folder.iterdir() if p.name.endswith(".toml"))


def builtin_scenario_names() -> list[str]:
    """The built-in scenarios' names in the order of the paper, without building them (for help texts)."""
    names = [str(tomllib.loads(p.read_text()).get("name", p.stem)) for p in _builtin_files()]
    return [n for n in _ORDER if n in names] + [n for n in names if n not in _ORDER]


def builtin_scenarios() -> dict[str, Scenario]:
    """The paper's experiments, by name, in the order of the paper."""
    found = {s.name: s for s in (load_scenario(p) for p in _builtin_files())}
    return {n: found[n] for n in _ORDER if n in found} | {n: s for n, s in found.items() if n not in _ORDER}


def suite(names: list[str] | None = None) -> list[Scenario]:
    """The built-in scenarios, or the named ones; ScenarioError naming the choices for unknown names."""
    scenarios = builtin_scenarios()
    if names is None:
        return list(scenarios.values())
    if not names:
        return []
    unknown = [n for n in names if n not in scenarios]
    if unknown:
        raise ScenarioError(f"unknown scenario(s) {', '.join(unknown)}; choose from {', '.join(scenarios)}")
    return [scenarios[n] for n in names]
