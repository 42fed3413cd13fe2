"""Rig descriptions: the plant's uncertainty and sensors as one named thing, from a preset or a
TOML file in the units of the parameter catalogue (the format: docs/rig.md, Rig description files).

`CATALOGUE` is the one table of the rig's parameters: a campaign draws them (`campaign.spec`), a
rig description file sets them, `identify` estimates them, each under the same names and units
(the campaign's `samples.csv` columns: `wheel_slip_1`, `friction_n_m_roll`, `control_delay_ms`).
A file sets any of the columns at the top level; a component the catalogue cannot say (a scheduled
step, a window, translational friction) is a `[[components]]` table in the run log sidecar's SI
form. `dumps` writes any `Rig` so that `load` gives it back.

No TOML writer library: the files are flat keys of numbers and strings and arrays of such tables,
which `_value` spells in a few lines (a string as its JSON form, which is a TOML basic string).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from smp_flightsim.files import Table, load_toml
from smp_flightsim.model.sensors import SensorParams
from smp_flightsim.model.uncertainty import (
    PRESETS,
    Component,
    ControlDelay,
    CoulombFriction,
    CouplingError,
    EccentricMass,
    EllipsoidalSphere,
    InertiaMismatch,
    RandomSlip,
    Uncertainty,
    WheelSlip,
    component_from_dict,
)


class RigError(ValueError):
    """A rig description that cannot be used: one line naming the file (and the line) and the key."""


@dataclass(frozen=True)
class Parameter:
    """One rig parameter: `name` is its key (its unit in the name), `target` the uncertainty
    component or "sensors", `field` the field it sets, `entries` the labels of its entries (none
    for a scalar), `into` where they go in a 6-vector field (None: the field has exactly the
    entries), `si` the factor from the file's unit, and [low, high] the values allowed (file units)."""

    name: str
    target: type | str
    field: str
    entries: tuple[str, ...]
    into: slice | None
    si: float
    low: float
    high: float
    doc: str

    @property
    def size(self) -> int:
        return max(1, len(self.entries))

    @property
    def columns(self) -> tuple[str, ...]:
        return tuple(f"{self.name}_{e}" for e in self.entries) if self.entries else (self.name,)


ROT = ("roll", "pitch", "yaw")
DEG = math.pi / 180.0
CATALOGUE: tuple[Parameter, ...] = (
    Parameter("wheel_slip", WheelSlip, "fraction", ("1", "2", "3"), None, 1.0, 0.0, 0.5, "slip of each wheel, fraction of its rate"),
    Parameter("sphere_flattening", EllipsoidalSphere, "flattening", (), None, 1.0, 0.0, 0.2, "the sphere's flattening, fraction of its radius"),
    Parameter("coupling_error", CouplingError, "fraction", (), None, 1.0, -0.5, 0.5, "error of the translation-rotation coupling C, fraction"),
    Parameter("random_slip_deg_s", RandomSlip, "std", ROT, slice(3, 6), DEG, 0.0, 20.0, "random slip's standard deviation per body axis"),
    Parameter("random_slip_correlation_s", RandomSlip, "correlation_time_s", (), None, 1.0, 0.01, 100.0, "random slip's correlation time"),
    Parameter("friction_n_m", CoulombFriction, "torque", ROT, slice(3, 6), 1.0, 0.0, 50.0, "Coulomb friction torque per body axis"),
    Parameter("inertia_axial_kg_m2", InertiaMismatch, "axial_kg_m2", (), None, 1.0, -20.0, 50.0, "axial inertia beyond Table I's"),
    Parameter("inertia_transverse_kg_m2", InertiaMismatch, "transverse_kg_m2", (), None, 1.0, -20.0, 50.0, "transverse inertia beyond Table I's"),
    Parameter("mass_kg", InertiaMismatch, "mass_kg", (), None, 1.0, -50.0, 150.0, "mass beyond Table I's"),
    Parameter("com_offset_mm", EccentricMass, "offset_body_m", ("x", "y", "z"), None, 1e-3, -20.0, 20.0, "centre of mass offset, body axes"),
    Parameter("imu_angle_noise_deg", "sensors", "imu_angle_noise_rad", (), None, DEG, 0.0, 1.0, "AHRS angle noise per reading (std)"),
    Parameter("imu_rate_noise_deg_s", "sensors", "imu_rate_noise_rad_s", (), None, DEG, 0.0, 5.0, "AHRS rate noise per reading (std)"),
    Parameter("imu_angle_bias_deg", "sensors", "imu_angle_bias_rad", (), None, DEG, 0.0, 1.0, "std of the AHRS's per-run angle bias"),
    Parameter("imu_rate_bias_deg_s", "sensors", "imu_rate_bias_rad_s", (), None, DEG, 0.0, 2.0, "std of the AHRS's per-run rate bias"),
    Parameter("control_delay_ms", ControlDelay, "delay_s", (), None, 1e-3, 0.0, 100.0, "transport delay controller -> drives"),
)  # fmt: skip
BY_NAME = {p.name: p for p in CATALOGUE}
COLUMNS: tuple[str, ...] = tuple(c for p in CATALOGUE for c in p.columns)
PARAMETER_OF = {c: p for p in CATALOGUE for c in p.columns}


def apply_values(values: Mapping[str, float], base: Uncertainty, sensors: SensorParams = SensorParams()) -> tuple[Uncertainty, SensorParams]:
    """The uncertainty and sensors with `values` (file units, by column; a parameter's columns all
    given or none) in place: each replaces its field in the base's component of its kind (the
    base's other fields and window kept; a component the base lacks starts from its defaults)."""
    unc, sens = base, sensors
    for p in CATALOGUE:
        if p.columns[0] not in values:
            continue
        given = [values[c] * p.si for c in p.columns]
        if p.target == "sensors":
            sens = replace(sens, **{p.field: given[0]})
            continue
        current = unc.get(p.target)  # type: ignore[arg-type]
        component = current if current is not None else p.target()  # type: ignore[operator]
        old = getattr(component, p.field)
        if p.into is not None:
            new: Any = list(old)
            new[p.into] = given
            new = tuple(new)
        else:
            new = tuple(given) if p.entries else given[0]
        unc = unc.replacing(replace(component, **{p.field: new}))
    return unc, sens


@dataclass(frozen=True)
class Rig:
    """What the plant is: its uncertainty (Eqs. 1-2's Delta_K, Delta_D) and its sensors. `name`
    is the preset's or the file's `name`, `source` the file it was read from ("" for a preset)."""

    name: str
    uncertainty: Uncertainty
    sensors: SensorParams = field(default_factory=SensorParams)
    description: str = ""
    source: str = ""

    @property
    def locator(self) -> str:
        """What `resolve` finds it by from any folder (another process's too): the preset's name or the file's absolute path."""
        return str(Path(self.source).resolve()) if self.source else self.name

    def values(self) -> dict[str, float]:
        """The catalogue's columns this rig sets (file units), `catalogued`'s values."""
        return catalogued(self)[0]


def preset_rig(name: str) -> Rig:
    """The preset `name` as a rig (the default sensors); RigError naming the choices."""
    if name not in PRESETS:
        raise RigError(f"unknown rig {name!r}: neither a preset ({', '.join(PRESETS)}) nor a .toml file")
    return Rig(name, PRESETS[name])


def resolve(name: str, folder: Path | None = None) -> Rig:
    """A preset by name, else the rig description file `name` (relative to `folder` when given);
    RigError in one line otherwise."""
    if name in PRESETS:
        return preset_rig(name)
    path = Path(name)
    if folder is not None and not path.is_absolute():
        path = folder / path
    if not path.suffix == ".toml" and not path.exists():
        raise RigError(f"unknown rig {name!r}: neither a preset ({', '.join(PRESETS)}) nor a .toml file")
    if not path.is_file():
        raise RigError(f"{path}: no such rig description file")
    return load(path)


_KEYS = ("format", "name", "description")
FORMAT = "smp-flightsim-rig"


def rig_from_table(t: Table, source: str = "", default_name: str = "rig") -> Rig:
    """A `Rig` from a parsed rig description (module docstring); the table's error naming the key."""
    t.only(*_KEYS, *COLUMNS, "components")
    if t.text("format", FORMAT) != FORMAT:
        raise t.error(f"format must be {FORMAT!r}", "format")
    values: dict[str, float] = {}
    for p in CATALOGUE:
        present = [c for c in p.columns if c in t]
        if present and len(present) < len(p.columns):
            missing = [c for c in p.columns if c not in t]
            raise t.error(f"{present[0]} needs the other entries of {p.name} too: {', '.join(missing)}", present[0])
        for c in present:
            values[c] = t.number(c, lo=p.low, hi=p.high)
    extras: list[Component] = []
    for item in t.tables("components"):
        try:
            extras.append(component_from_dict(item))
        except RigError:
            raise
        except ValueError as exc:
            raise item.error(str(exc)) from None
    name = t.text("name", default_name)
    try:
        unc = Uncertainty(tuple(extras), name)
        unc, sensors = apply_values(values, unc)
    except ValueError as exc:
        raise t.error(str(exc)) from None
    return Rig(name, Uncertainty(unc.components, name), sensors, t.text("description", ""), source)


def load(path: str | Path) -> Rig:
    """Read a rig description file; RigError naming the file, the line and the key."""
    path = Path(path)
    return load_toml(path, RigError, lambda t: rig_from_table(t, str(path), path.stem))


def catalogued(rig: Rig) -> tuple[dict[str, float], list[Component]]:
    """The rig as the catalogue's columns (file units) and the components it cannot say: one that
    is scheduled, or sets a field or entry outside the catalogue (such as friction on the
    translations or a friction smoothing of its own), goes whole into the second list."""
    values: dict[str, float] = {}
    extras: list[Component] = []
    for p in CATALOGUE:
        if p.target == "sensors":
            values[p.name] = getattr(rig.sensors, p.field) / p.si
    for c in rig.uncertainty.components:
        params = [p for p in CATALOGUE if p.target is type(c)]
        if not params or not _sayable(c, params):
            extras.append(c)
            continue
        for p in params:
            v = getattr(c, p.field)
            entries = v[p.into] if p.into is not None else v if p.entries else (v,)
            values.update(zip(p.columns, (float(x) / p.si for x in entries)))
    return {k: values[k] for k in COLUMNS if k in values}, extras


def _sayable(c: Component, params: list[Parameter]) -> bool:
    """Whether the catalogue says all of c: always on, and every field outside it at its default."""
    if c.start_s != 0.0 or c.stop_s != math.inf:
        return False
    covered = {p.field: p for p in params}
    for f in fields(c):
        if f.name in ("start_s", "stop_s"):
            continue
        p = covered.get(f.name)
        v = getattr(c, f.name)
        if p is None:
            if v != f.default:
                return False
        elif p.into is not None and any(x != 0.0 for i, x in enumerate(v) if i not in range(*p.into.indices(len(v)))):
            return False
    return True


def _value(v: Any) -> str:
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, tuple | list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, float) and math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return repr(float(v)) if isinstance(v, float) else repr(v)


def dumps(rig: Rig, comments: Mapping[str, str] | None = None, header: str = "") -> str:
    """The rig description file of `rig` (`load` reads it back); `comments` go after a column's
    line, `header` (lines) at the top."""
    values, extras = catalogued(rig)
    notes = comments or {}
    lines = [f"# {line}" if line else "#" for line in header.splitlines()]
    lines += [f"format = {_value(FORMAT)}", f"name = {_value(rig.name)}"]
    if rig.description:
        lines.append(f"description = {_value(rig.description)}")
    lines.append("")
    for p in CATALOGUE:
        for col in p.columns:
            if col in values:
                lines.append(f"{col} = {_value(values[col])}" + (f"  # {notes[col]}" if col in notes else ""))
            elif col in notes:
                lines.append(f"# {col}: {notes[col]}")
    for c in extras:
        lines += ["", "[[components]]", f"kind = {_value(type(c).__name__)}"]
        lines += [f"{f.name} = {_value(getattr(c, f.name))}" for f in fields(c) if getattr(c, f.name) != f.default]
    return "\n".join(lines) + "\n"
