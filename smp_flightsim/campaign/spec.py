"""Campaign files: what a Monte Carlo campaign flies, with which controllers, and how each sample
draws the rig's uncertainty (the format: docs/campaign-format.md).

A sample i draws every parameter of `CATALOGUE` from its own generator,
`numpy.random.default_rng(SeedSequence([seed, i]))`, in the catalogue's order, whether the file
declares it or not, so that declaring one more parameter does not change the others' draws; a
draw is the distribution's inverse CDF (scipy.stats) at a uniform number. The same sample index
gives the same rig (drawn values and plant seed) to every case and controller: controllers are
compared on common random numbers.
"""

from __future__ import annotations

import functools
import hashlib
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from aircraft.maneuver import Maneuver, ManeuverError, resolve
from cueing.chain import CUEING_MODES
from smp_flightsim.closedloop.loop import substeps
from smp_flightsim.control.registry import FACTORIES
from smp_flightsim.files import Table, load_toml
from smp_flightsim.model.rig import BY_NAME, CATALOGUE, PARAMETER_OF, Parameter, RigError, apply_values
from smp_flightsim.model.rig import resolve as resolve_rig
from smp_flightsim.model.sensors import SensorParams
from smp_flightsim.model.uncertainty import Uncertainty
from smp_flightsim.paper.scenario import Scenario, ScenarioError, load_scenario, suite

NAME = re.compile(r"[A-Za-z0-9_.-]+")
MAX_SAMPLES = 100_000
DRAW_SCHEME = 1  # bump when `draw` or `CATALOGUE` changes what a sample index draws


class CampaignError(ValueError):
    """A campaign file that cannot be used; one line naming the file and what is wrong."""


DISTRIBUTION_KEYS = {"fixed": ("value",), "uniform": ("low", "high"), "normal": ("mean", "std", "low", "high")}


@dataclass(frozen=True)
class Distribution:
    """`fixed` (value), `uniform` (low, high) or `normal` (mean, std, truncated to [low, high]:
    every parameter is bounded), in the parameter's file unit."""

    kind: str
    value: float = 0.0
    mean: float = 0.0
    std: float = 0.0
    low: float = 0.0
    high: float = 0.0

    def ppf(self, u: np.ndarray) -> np.ndarray:
        """The inverse CDF at the uniform numbers u."""
        if self.kind == "fixed":
            return np.full(u.shape, self.value)
        return np.asarray(_frozen(self).ppf(u))

    def describe(self) -> dict[str, Any]:
        return {"distribution": self.kind} | {k: getattr(self, k) for k in DISTRIBUTION_KEYS[self.kind]}


@functools.cache
def _frozen(d: Distribution) -> Any:
    """The scipy.stats distribution of d, made once (making one costs about a millisecond)."""
    if d.kind == "uniform":
        return stats.uniform(loc=d.low, scale=d.high - d.low)
    return stats.truncnorm((d.low - d.mean) / d.std, (d.high - d.mean) / d.std, loc=d.mean, scale=d.std)


@dataclass(frozen=True)
class Campaign:
    """A parsed campaign file (see the module docstring and docs/campaign-format.md)."""

    name: str
    description: str
    source: str  # the file (absolute)
    maneuvers: tuple[Maneuver, ...]
    scenarios: tuple[Scenario, ...]
    controllers: tuple[str, ...]
    samples: int
    seed: int
    uncertainty: str  # the preset or rig description file (absolute) the maneuvers' samples start from (a scenario starts from its own)
    parameters: dict[str, Distribution]  # by the file's key (a parameter, or one entry's column), in the catalogue's order
    duration_s: float | None = None  # caps each maneuver's flight
    control_rate_hz: float = 50.0
    plant_rate_hz: float = 1000.0
    worst: int = 3  # worst samples listed per case and controller
    cueing: str = "one-to-one"  # how the maneuvers' attitude is cued (`cueing.chain.CUEING_MODES`, the default parameters)
    digest: str = ""  # of the file's bytes and `DRAW_SCHEME`: a re-fly checks it draws what the campaign drew

    @property
    def case_names(self) -> tuple[str, ...]:
        return tuple(m.name for m in self.maneuvers) + tuple(s.name for s in self.scenarios)

    @property
    def by_column(self) -> dict[str, Distribution]:
        """Each drawn column's distribution, in the catalogue's order (a parameter's own for all its entries)."""
        out = {}
        for p in CATALOGUE:
            for c in p.columns:
                dist = self.parameters.get(c, self.parameters.get(p.name))
                if dist is not None:
                    out[c] = dist
        return out

    @property
    def columns(self) -> tuple[str, ...]:
        """The drawn values' columns, in the catalogue's order."""
        return tuple(self.by_column)

    def describe(self) -> dict[str, Any]:
        return {
            "name": self.name, "description": self.description, "file": self.source, "seed": self.seed, "samples": self.samples,
            "maneuvers": [m.name for m in self.maneuvers], "scenarios": [s.name for s in self.scenarios],
            "controllers": list(self.controllers), "uncertainty": self.uncertainty, "duration_s": self.duration_s,
            "control_rate_hz": self.control_rate_hz, "plant_rate_hz": self.plant_rate_hz, "digest": self.digest,
            "cueing": self.cueing, "parameters": {k: d.describe() for k, d in self.parameters.items()},
        }  # fmt: skip


@dataclass(frozen=True)
class Sample:
    """One draw of the rig: its index, the plant's noise seed and the declared parameters' values
    (file units, by column)."""

    index: int
    plant_seed: int
    values: dict[str, float]


def draw(campaign: Campaign, index: int) -> Sample:
    """Sample `index` of the campaign (module docstring)."""
    rng = np.random.default_rng(np.random.SeedSequence([campaign.seed, index]))
    plant_seed = int(rng.integers(0, 2**31 - 1))
    values: dict[str, float] = {}
    dists = campaign.by_column
    for p in CATALOGUE:
        u = rng.random(p.size)
        for c, ui in zip(p.columns, u):
            if c in dists:
                values[c] = float(dists[c].ppf(np.array([ui]))[0])
    return Sample(index, plant_seed, values)


def apply(sample: Sample, base: Uncertainty, sensors: SensorParams = SensorParams()) -> tuple[Uncertainty, SensorParams]:
    """The uncertainty and sensors of one sample (`model.rig.apply_values` of its drawn values)."""
    unc, sens = apply_values(sample.values, base, sensors)
    return Uncertainty(unc.components, f"{base.name}+sample"), sens


# --- the file --------------------------------------------------------------------------------------

_KEYS = ("name", "description", "seed", "samples", "controllers", "maneuvers", "scenarios", "uncertainty", "duration_s",
         "control_rate_hz", "plant_rate_hz", "worst", "parameters", "cueing")  # fmt: skip


def _distribution(p: Parameter, t: Table) -> Distribution:
    kind = t.text("distribution", choices=DISTRIBUTION_KEYS)
    needed = DISTRIBUTION_KEYS[kind]
    t.only("distribution", *needed)
    for key in needed:
        if key not in t:
            raise t.error(f"a {kind} distribution needs {key}" + (
                f" ({p.name} must lie in [{p.low:g}, {p.high:g}], so a normal distribution is truncated to [low, high] within it)"
                if kind == "normal" and key in ("low", "high") else ""))  # fmt: skip
    if kind == "fixed":
        dist = Distribution(kind, value=t.number("value"))
        lo = hi = dist.value
    else:
        low = t.number("low")
        normal = {"mean": t.number("mean"), "std": t.number("std", above=0.0)} if kind == "normal" else {}
        dist = Distribution(kind, low=low, high=t.number("high", above=low), **normal)
        lo, hi = dist.low, dist.high
    if lo < p.low or hi > p.high:
        raise t.error(f"{p.name} must lie in [{p.low:g}, {p.high:g}] ({p.doc}), this distribution reaches [{lo:g}, {hi:g}]")
    return dist


def _names(t: Table, key: str, default: tuple[str, ...] | None = (), choices: Iterable[str] | None = None) -> tuple[str, ...]:
    names = t.texts(key, default, choices)
    twice = [n for i, n in enumerate(names) if n in names[:i]]
    if twice:
        raise t.error(f"{key} names {twice[0]!r} twice", key)
    return names


def _relative(name: str, folder: Path) -> str:
    """A file named in the campaign is relative to the campaign file's folder."""
    if name.endswith(".toml") and not Path(name).is_absolute():
        return str(folder / name)
    return name


def campaign_from_dict(d: Mapping[str, Any] | Table, source: str, folder: Path = Path(".")) -> Campaign:
    """A `Campaign` from parsed TOML; the table's error naming the key."""
    t = Table.of(d).only(*_KEYS)
    name = t.text("name")
    if not NAME.fullmatch(name):
        raise t.error(f"name must be letters, digits, '.', '_' or '-' (it names the results folder), got {name!r}", "name")
    samples, seed, worst = t.integer("samples", lo=1, hi=MAX_SAMPLES), t.integer("seed", 0, lo=0), t.integer("worst", 3, 0, 100)
    controllers = _names(t, "controllers", None, FACTORIES)
    if not controllers:
        raise t.error("controllers must name at least one controller", "controllers")
    try:
        base = resolve_rig(t.text("uncertainty", "rig"), folder).locator
    except RigError as exc:
        raise t.error(f"uncertainty: {exc}", "uncertainty") from None
    duration = t.number("duration_s", above=0.0, hi=3600.0) if "duration_s" in t else None
    maneuvers = []
    for case in _names(t, "maneuvers"):
        try:
            m = resolve(_relative(case, folder))
            maneuvers.append(m if duration is None else m.with_overrides(duration_s=min(duration, m.duration_s)))
        except (ManeuverError, OSError) as exc:
            raise t.error(f"maneuvers: {exc}", "maneuvers") from None
    scenarios = []
    for case in _names(t, "scenarios"):
        try:
            scenarios.append(load_scenario(_relative(case, folder)) if case.endswith(".toml") else suite([case])[0])
        except ScenarioError as exc:
            raise t.error(f"scenarios: {exc}", "scenarios") from None
    if not maneuvers and not scenarios:
        raise t.error("a campaign needs maneuvers or scenarios to fly")
    names = [m.name for m in maneuvers] + [s.name for s in scenarios]
    if len(set(names)) != len(names):
        raise t.error(f"two cases share a name: {', '.join(sorted({n for n in names if names.count(n) > 1}))}")
    params = t.table("parameters", [*BY_NAME, *(c for p in CATALOGUE if p.entries for c in p.columns)], optional=True)
    for p in CATALOGUE:
        both = [c for c in p.columns if c in params and p.entries]
        if p.name in params and both:
            raise params.error(f"{p.name} and {both[0]} both set {both[0]}: give the parameter or its entries", both[0])
        if both and len(both) < p.size:
            raise params.error(f"{both[0]} needs its parameter's other entries ({', '.join(c for c in p.columns if c not in both)}): "
                               f"all of them or {p.name} for all", both[0])  # fmt: skip
    rates = {"control_rate_hz": t.number("control_rate_hz", 50.0, above=0.0), "plant_rate_hz": t.number("plant_rate_hz", 1000.0, above=0.0)}
    substeps(rates["plant_rate_hz"], rates["control_rate_hz"])
    return Campaign(
        name=name, description=t.text("description", ""), source=source, maneuvers=tuple(maneuvers),
        scenarios=tuple(scenarios), controllers=controllers, samples=samples, seed=seed, uncertainty=base,
        parameters={k: _distribution(PARAMETER_OF.get(k, p), params.table(k)) for p in CATALOGUE for k in (p.name, *p.columns) if k in params and (k == p.name or p.entries)},
        duration_s=duration, worst=worst, cueing=t.text("cueing", "one-to-one", CUEING_MODES), **rates,
    )  # fmt: skip


def load_campaign(path: str | Path) -> Campaign:
    """Load a campaign file; `CampaignError` naming the file (and the line where known)."""
    path = Path(path)
    def build(t: Table) -> Campaign:
        c = campaign_from_dict(t, str(path.resolve()), path.parent)
        rig_bytes = Path(c.uncertainty).read_bytes() if c.uncertainty.endswith(".toml") else b""
        return replace(c, digest=file_digest(path.read_bytes() + rig_bytes))

    return load_toml(path, CampaignError, build)


def file_digest(data: bytes) -> str:
    """12 hex digits naming a campaign file's contents and the draw scheme."""
    return hashlib.sha256(data + f"\ndraw scheme {DRAW_SCHEME}".encode()).hexdigest()[:12]
