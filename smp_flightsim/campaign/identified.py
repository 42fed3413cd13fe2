"""Identification and campaigns: rigs drawn from a campaign's table flown through the excitation
and identified again (`study`, what the tests and `bench.identify_rigs` judge identify by), and the
campaign that draws around an identified rig (`campaign_text`, `launch.py identify --campaign`).

A drawn rig is the campaign's sample (`spec.draw`: its values and its plant seed) on the campaign's
base; it flies the `identification` scenario under DOB-SMC on simulated time, and `identify` sees
only its log. Each catalogue column is judged against the drawn truth: inside its interval, and
within its tolerance (`identify.estimate.TOLERANCE`).
"""

from __future__ import annotations

import json
import math
import os
import re
from dataclasses import dataclass
from pathlib import Path

from smp_flightsim.campaign.spec import Campaign, Sample, apply, draw
from smp_flightsim.closedloop.logged import simulate_logged
from smp_flightsim.closedloop.loop import SimConfig
from smp_flightsim.closedloop.summary import run_summary
from smp_flightsim.control.registry import make_controller
from smp_flightsim.identify.estimate import TOLERANCE, Estimate
from smp_flightsim.identify.result import identify
from smp_flightsim.model.plant import PlantParams
from smp_flightsim.model.rig import CATALOGUE, PARAMETER_OF, resolve
from smp_flightsim.model.sensors import SensorParams
from smp_flightsim.model.uncertainty import Uncertainty
from smp_flightsim.paper.scenario import excitation_scenarios


def fly_excitation(uncertainty: Uncertainty, sensors: SensorParams, seed: int, path: Path, controller: str = "dob-smc") -> Path:
    """The identification scenario flown on the simulated plant (lock-step, seeded) into the run log `path`."""
    scen = excitation_scenarios()["identification"]
    plant = PlantParams(uncertainty=uncertainty, sensors=sensors)
    meta = {"scenario": scen.name, "maneuver": None, "aircraft": None}
    simulate_logged(make_controller(controller), scen.reference, plant, SimConfig(scen.duration_s, 50.0, seed), scen.initial, path, meta,
                    lambda log: run_summary(log, 0.0))  # fmt: skip
    return path


@dataclass(frozen=True)
class Judged:
    """One column of one drawn rig: the truth, the estimate, and how it fared."""

    index: int
    column: str
    truth: float
    estimate: Estimate

    @property
    def in_interval(self) -> bool:
        return self.estimate.ci_low <= self.truth <= self.estimate.ci_high

    @property
    def in_tolerance(self) -> bool:
        rel, floor = TOLERANCE[self.column]
        return abs(self.estimate.estimate - self.truth) <= max(rel * abs(self.truth), floor)


def fly_sample(campaign: Campaign, index: int, folder: Path) -> tuple[Sample, Path]:
    """Sample `index` of the campaign (its values on the campaign's base) flown through the excitation into `folder`."""
    base = resolve(campaign.uncertainty, Path(campaign.source).parent)
    sample = draw(campaign, index)
    unc, sensors = apply(sample, base.uncertainty, base.sensors)
    return sample, fly_excitation(unc, sensors, sample.plant_seed, folder / f"rig-{index}.csv")


def judge(sample: Sample, found: dict[str, Estimate]) -> list[Judged]:
    """Every drawn column of the sample against what identify found."""
    return [Judged(sample.index, c, v, found[c]) for c, v in sample.values.items()]


def study(campaign: Campaign, indices: list[int], folder: Path) -> list[Judged]:
    """Samples `indices` of the campaign flown (logs in `folder`) and identified, every drawn column judged."""
    out = []
    for i in indices:
        sample, log = fly_sample(campaign, i, folder)
        out += judge(sample, identify([log])[0])
    return out


def campaign_text(estimates: dict[str, Estimate], rig_file: Path, campaign_file: Path, logs: list[Path], samples: int = 100) -> str:
    """The campaign file `campaign_file` on the identified rig (`rig_file`, named relative to the
    campaign's folder) whose [parameters] draw each observable
    column from a normal of its estimate and interval (std = half-width / 1.96), truncated to the
    interval widened threefold and to the catalogue's range; the others are left to the rig file
    (which leaves them out: not identified), each said in a comment."""
    name = re.sub(r"[^A-Za-z0-9_.-]", "-", campaign_file.stem) or "identified"
    rig = os.path.relpath(rig_file.resolve(), campaign_file.resolve().parent)
    lines = [f"# Campaign around the rig identified from {', '.join(str(p) for p in logs)} (launch.py identify --campaign).",
             "# Each identified parameter is drawn from a normal of its estimate and 95 % interval (std = half-width / 1.96),",
             "# truncated to three half-widths and to its range. Format: docs/campaign-format.md.",
             f"# Run: python launch.py campaign {campaign_file}", f"name = {json.dumps(name)}",
             f"description = {json.dumps('the suite flights on the identified rig, drawn within its intervals')}",
             "seed = 1", f"samples = {samples}", 'controllers = ["dob-smc"]', 'maneuvers = ["phugoid", "dutch-roll", "loop"]',
             f"uncertainty = {json.dumps(rig)}", "", "[parameters]"]  # fmt: skip
    for p in CATALOGUE:
        cols = [estimates[c] for c in p.columns]
        if not all(e.observable for e in cols):
            why = next(e.why for e in cols if not e.observable)
            lines.append(f"# {p.name}: not drawn ({why})")
            continue
        for c, e in zip(p.columns, cols):
            half = max(e.estimate - e.ci_low, e.ci_high - e.estimate)
            mean = min(max(e.estimate, p.low), p.high)
            if not half > 0:
                lines.append(f"{c} = {{ distribution = \"fixed\", value = {mean!r} }}")
                continue
            low, high = max(mean - 3 * half, p.low), min(mean + 3 * half, p.high)
            std = half / 1.959963984540054
            lines.append(f"{c} = {{ distribution = \"normal\", mean = {mean!r}, std = {std!r}, low = {low!r}, high = {high!r} }}")
    return "\n".join(lines) + "\n"


def coverage(rows: list[Judged]) -> dict[str, object]:
    """The study's summary: per column how many were observable, inside their interval and within
    tolerance, and the share inside over all observable ones."""
    per: dict[str, dict[str, int]] = {}
    for r in rows:
        d = per.setdefault(r.column, {"rigs": 0, "observable": 0, "in_interval": 0, "in_tolerance": 0})
        d["rigs"] += 1
        if r.estimate.observable:
            d["observable"] += 1
            d["in_interval"] += r.in_interval
            d["in_tolerance"] += r.in_tolerance
    seen = sum(d["observable"] for d in per.values())
    inside = sum(d["in_interval"] for d in per.values())
    return {"columns": {c: per[c] for c in sorted(per, key=list(PARAMETER_OF).index)}, "observable": seen,
            "in_interval_share": inside / seen if seen else math.nan,
            "in_tolerance": sum(d["in_tolerance"] for d in per.values())}  # fmt: skip
