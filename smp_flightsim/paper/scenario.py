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
from collections.abc import Mapping
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from smp_flightsim.closedloop.metrics import AXES
from smp_flightsim.closedloop.reference import Hold, Multisine, ReferenceTrajectory, Sinusoid
from smp_flightsim.files import Table, load_toml, read_toml
from smp_flightsim.model.params import MechanicalParams
from smp_flightsim.model.plant import InitialState, neutral_pose
from smp_flightsim.model.rig import Rig
from smp_flightsim.model.sensors import SensorParams
from smp_flightsim.model.uncertainty import PRESETS, Component, Uncertainty, component_from_dict, preset


class ScenarioError(ValueError):
    """A scenario file that cannot be used; one line naming the file (and the line where known)."""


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
    sensors: SensorParams = SensorParams()  # the plant's sensors (a rig description's, `--uncertainty FILE`)
    # the file's base preset and its own changes to it ([[uncertainty_add]], [[uncertainty_replace]]), which `on_rig` keeps
    base: str = "rig"
    added: tuple[Component, ...] = ()
    replaced: tuple[Component, ...] = ()

    def on_rig(self, rig: Rig) -> Scenario:
        """The scenario on another rig: that rig's uncertainty and sensors with what this scenario
        sets on top: a base preset other than rig or none (a paper experiment's: fig6's step,
        fig7's friction) replaces the rig's components of its kinds, then the file's additions and
        replacements apply."""
        unc = rig.uncertainty
        for c in preset(self.base).components if self.base not in ("rig", "none") else ():
            unc = unc.replacing(c)
        for c in self.added:
            unc = unc + c
        for c in self.replaced:
            unc = unc.replacing(c)
        name = rig.name if self.base in ("rig", "none") and not (self.added or self.replaced) else f"{rig.name}+{self.name}"
        return replace(self, uncertainty=Uncertainty(unc.components, name), sensors=rig.sensors)


def _si(t: Table, key: str, default: tuple[float, ...] | None = (0.0,) * 6) -> tuple[float, ...]:
    """The 6-vector at `key` (`default` when absent; None: required), [m, m, m, deg, deg, deg] -> SI."""
    v = t.numbers(key, 6, default)
    return v[:3] + tuple(math.radians(x) for x in v[3:])


def _multisine(t: Table, duration_s: float) -> Multisine:
    """kind = "multisine": taper_s, offset_m_deg and a table per moving axis (x, y, z, roll, pitch,
    yaw) of frequencies_hz, amplitudes_m_deg (m or deg) and optionally phases_deg (else Schroeder's)."""
    t.only("kind", "taper_s", "offset_m_deg", *AXES)
    lines: list[tuple[tuple[float, float], ...]] = []
    phases: list[tuple[float, ...]] = []
    given = False
    for i, axis in enumerate(AXES):
        a = t.table(axis, ("frequencies_hz", "amplitudes_m_deg", "phases_deg"), optional=True)
        if "frequencies_hz" not in a:
            a.only()
            lines.append(())
            phases.append(())
            continue
        if not isinstance(a.data["frequencies_hz"], list):
            raise a.error("frequencies_hz must be a list of frequencies (Hz)", "frequencies_hz")
        n = len(a.data["frequencies_hz"])
        f = a.numbers("frequencies_hz", n, lo=1e-6)
        scale = 1.0 if i < 3 else math.pi / 180.0
        lines.append(tuple((fk, ak * scale) for fk, ak in zip(f, a.numbers("amplitudes_m_deg", n))))
        given = given or "phases_deg" in a
        phases.append(tuple(math.radians(v) for v in a.numbers("phases_deg", n, (0.0,) * n)) if "phases_deg" in a else ())
    taper = t.number("taper_s", 0.0, lo=0.0, hi=duration_s / 2)
    return Multisine(tuple(lines), duration_s, taper, _si(t, "offset_m_deg"), tuple(phases) if given else None)  # type: ignore[arg-type]


def _reference(t: Table, duration_s: float) -> ReferenceTrajectory:
    if t.text("kind", choices=("hold", "sinusoid", "multisine")) == "multisine":
        return _multisine(t, duration_s)
    t.only("kind", "pose_m_deg", "amplitude_m_deg", "frequency_hz", "phase_deg", "offset_m_deg")
    if t.text("kind") == "hold":
        return Hold(_si(t, "pose_m_deg"))  # type: ignore[arg-type]
    return Sinusoid(
        _si(t, "amplitude_m_deg", None),  # type: ignore[arg-type]
        t.number("frequency_hz"),
        tuple(math.radians(v) for v in t.numbers("phase_deg", 6, (0.0,) * 6)),  # type: ignore[arg-type]
        _si(t, "offset_m_deg"),  # type: ignore[arg-type]
    )


_KEYS = (
    "name", "description", "paper", "duration_s", "metric_from_s", "uncertainty", "commanded_axes",
    "start_on_reference", "reference", "initial", "uncertainty_add", "uncertainty_replace",
)  # fmt: skip


def scenario_from_dict(d: Mapping[str, Any] | Table, mech: MechanicalParams = MechanicalParams()) -> Scenario:
    """A `Scenario` from parsed TOML; the table's error naming the key."""
    t = Table.of(d).only(*_KEYS)
    name = t.text("name")
    duration = t.number("duration_s", above=0.0, below=1e5)
    metric_from = t.number("metric_from_s", 0.0, lo=0.0, below=duration)
    axes = t.texts("commanded_axes", (), AXES)
    if not axes:
        raise t.error(f"commanded_axes must name some of {', '.join(AXES)}", "commanded_axes")
    base = t.text("uncertainty", "rig", PRESETS)
    unc = preset(base)
    added = tuple(component_from_dict(item) for item in t.tables("uncertainty_add"))
    replaced = tuple(component_from_dict(item) for item in t.tables("uncertainty_replace"))
    for c in added:
        unc = unc + c
    for c in replaced:
        unc = unc.replacing(c)
    reference = _reference(t.table("reference"), duration)
    neutral = neutral_pose(mech)
    if t.flag("start_on_reference", False):
        pose, rate, _ = reference.offsets(np.zeros(1))
        start = pose[0].copy()
        start[0:3] += neutral[0:3]
        initial = InitialState(tuple(float(v) for v in start), tuple(float(v) for v in rate[0]))
    else:
        init = t.table("initial", ("pose_m_deg", "rate_m_deg_s"), optional=True)
        pose6 = np.asarray(_si(init, "pose_m_deg"))
        pose6[0:3] += neutral[0:3]
        initial = InitialState.from_euler(tuple(float(v) for v in pose6), _si(init, "rate_m_deg_s"))
    return Scenario(
        name=name,
        description=t.text("description", ""),
        duration_s=duration,
        reference=reference,
        initial=initial,
        uncertainty=unc,
        base=base,
        added=added,
        replaced=replaced,
        metric_from_s=metric_from,
        commanded_axes=axes,
        paper=t.text("paper") if "paper" in t else None,
    )


def load_scenario(path: str | Path) -> Scenario:
    """Load a scenario file; `ScenarioError` naming the file (and the line where known) on failure."""
    return load_toml(Path(path), ScenarioError, scenario_from_dict)


_ORDER = ("step-roll", "sine-roll", "circle", "robust-kinematic", "robust-dynamic", "friction", "inertia", "inertia-minus")


def _builtin_files() -> list[Path]:
    folder = resources.files("smp_flightsim.paper.scenarios")
    return sorted(Path(str(folder / p.name)) for p in folder.iterdir() if p.name.endswith(".toml"))


def builtin_scenario_names() -> list[str]:
    """The built-in scenarios' names in the order of the paper, without building them (for help texts)."""
    names = [read_toml(p, ScenarioError).text("name", p.stem) for p in _builtin_files()]
    return [n for n in _ORDER if n in names] + [n for n in names if n not in _ORDER]


def builtin_scenarios() -> dict[str, Scenario]:
    """The paper's experiments, by name, in the order of the paper."""
    found = {s.name: s for s in (load_scenario(p) for p in _builtin_files())}
    return {n: found[n] for n in _ORDER if n in found} | {n: s for n, s in found.items() if n not in _ORDER}


def excitation_scenarios() -> dict[str, Scenario]:
    """The scenarios that are tools rather than experiments (not in `suite`): `identification`."""
    folder = resources.files("smp_flightsim.paper.scenarios") / "excitation"
    found = (load_scenario(Path(str(folder / p.name))) for p in sorted(folder.iterdir(), key=lambda p: p.name) if p.name.endswith(".toml"))
    return {s.name: s for s in found}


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
