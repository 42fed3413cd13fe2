"""Regression on e_Max over seeds: run the suite (the paper's scenarios and the flight maneuvers)
with each of `SEEDS` and compare each scenario or flight x controller x axis with a baseline.

Baseline file (JSON), version 2: {"format": "smp-flightsim-regress-baseline", "version": 2,
"seeds": [0, ...], "emax": {scenario: {controller: {axis: {"median": m, "spread": s}}}}} with the
median and the spread (largest minus smallest) of e_Max over the seeds, in m (x, y, z) and deg
(roll, pitch, yaw: the attitude error about the body axes; attitude: the geodesic angle), e_Max
over each scenario's metric window. A check is the median over the seeds now; it regresses when
now > median + spread + tolerance * median + floor: the band is the baseline's own seed spread
(a last-bit change of a flight's input moves a median by up to 16 %, about as much as the seeds
spread), plus the relative tolerance, plus floors of 0.01 deg and 0.1 mm so that noise-level errors
on uncommanded axes do not flap. Version 1 ({axis: value} from seed 0) is still read, as a median
with no spread. "rig" (optional; absent: the rig preset) names the rig the suite flew on
(`rig_identity`): a baseline judges only runs on that rig.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from smp_flightsim.closedloop.metrics import ALL_AXES
from smp_flightsim.files import write_atomic
from smp_flightsim.model.rig import Rig, dumps

FORMAT = "smp-flightsim-regress-baseline"
VERSION = 2
READS = (1, 2)
SEEDS = (0, 1, 2, 3, 4)
FLOOR = {"x": 1e-4, "y": 1e-4, "z": 1e-4, "roll": 0.01, "pitch": 0.01, "yaw": 0.01, "attitude": 0.01}
Cell = dict[str, float]  # {"median": m, "spread": s}
Table = dict[str, dict[str, dict[str, Cell]]]


def cell(values: list[float]) -> Cell:
    """The median and the spread (largest minus smallest) of one check's e_Max over the seeds."""
    v = np.asarray(values, dtype=np.float64)
    return {"median": float(np.median(v)), "spread": float(np.ptp(v))}


class BaselineError(ValueError):
    """A baseline file that cannot be used (one-line message naming the file)."""


@dataclass(frozen=True)
class Row:
    scenario: str
    controller: str
    axis: str
    baseline: float | None  # the baseline's median over the seeds
    spread: float | None  # and its spread
    now: float  # the median now
    verdict: str  # "ok", "improved", "REGRESSED", "NOT IN BASELINE"

    @property
    def failed(self) -> bool:
        return self.verdict in ("REGRESSED", "NOT IN BASELINE")


def load_baseline(path: Path) -> Table:
    """The baseline's e_Max table (`read_baseline`)."""
    return read_baseline(path)[0]


def read_baseline(path: Path) -> tuple[Table, str]:
    """The baseline's e_Max table and the rig it was measured on; BaselineError naming the file."""
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise BaselineError(f"{path}: baseline not found (create it with --update-baseline)") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise BaselineError(f"{path}: cannot read ({exc})") from None
    except json.JSONDecodeError as exc:
        raise BaselineError(f"{path}:{exc.lineno}: not valid JSON ({exc.msg})") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise BaselineError(f"{path}: not a {FORMAT} file")
    version = data.get("version")
    if version not in READS:
        raise BaselineError(f"{path}: unsupported baseline version {version!r} (this reader knows {', '.join(map(str, READS))})")
    table = data.get("emax")
    if not isinstance(table, dict):
        raise BaselineError(f"{path}: missing 'emax' table")
    rig = data.get("rig", "rig")
    if not isinstance(rig, str):
        raise BaselineError(f"{path}: rig must name the rig the baseline was measured on, got {rig!r}")
    number = lambda v: isinstance(v, (int, float)) and not isinstance(v, bool) and v >= 0  # noqa: E731
    out: Table = {}
    for scen, ctrls in table.items():
        if not isinstance(ctrls, dict):
            raise BaselineError(f"{path}: emax.{scen} must map controllers to axes")
        for ctrl, axes in ctrls.items():
            if not isinstance(axes, dict):
                raise BaselineError(f"{path}: emax.{scen}.{ctrl} must map axes to {'numbers' if version == 1 else 'median and spread'}")
            for axis, v in axes.items():
                if version == 1:
                    v = {"median": v, "spread": 0.0} if number(v) else None
                if axis not in ALL_AXES or not (isinstance(v, dict) and set(v) == {"median", "spread"} and all(number(x) for x in v.values())):
                    raise BaselineError(f"{path}: emax.{scen}.{ctrl}.{axis} must be a known axis with "
                                        + ("a number >= 0" if version == 1 else "a median and a spread >= 0"))  # fmt: skip
                out.setdefault(scen, {}).setdefault(ctrl, {})[axis] = {"median": float(v["median"]), "spread": float(v["spread"])}
    return out, rig


def rig_identity(rig: Rig) -> str:
    """What a baseline names its rig by: the preset's name, or a file's name and the digest of
    what it describes (so a re-identified rig is another rig)."""
    if not rig.source:
        return rig.name
    return f"{rig.name} {hashlib.sha256(dumps(rig).encode()).hexdigest()[:12]}"


def save_baseline(path: Path, table: Table, rig: str = "rig") -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    doc: dict[str, Any] = {"format": FORMAT, "version": VERSION, "seeds": list(SEEDS), "units": "m for x y z, deg for roll pitch yaw attitude",
                           "emax": table}  # fmt: skip
    if rig != "rig":
        doc["rig"] = rig
    write_atomic(path, json.dumps(doc, indent=2, sort_keys=True) + "\n")


def compare(baseline: Table, now: Table, tolerance: float) -> list[Row]:
    """One row per check of `now`: its median against the baseline's band (module docstring)."""
    rows = []
    for scen, ctrls in now.items():
        for ctrl, axes in ctrls.items():
            for axis, value in axes.items():
                base = baseline.get(scen, {}).get(ctrl, {}).get(axis)
                m = value["median"]
                if base is None:
                    verdict = "NOT IN BASELINE"
                elif m > base["median"] + base["spread"] + tolerance * base["median"] + FLOOR[axis]:
                    verdict = "REGRESSED"
                elif m < base["median"] - base["spread"] - tolerance * base["median"] - FLOOR[axis]:
                    verdict = "improved"
                else:
                    verdict = "ok"
                rows.append(Row(scen, ctrl, axis, None if base is None else base["median"], None if base is None else base["spread"], m, verdict))
    return rows


def render(rows: list[Row]) -> str:
    header = ("scenario", "controller", "axis", "baseline median", "spread", "now median", "change", "verdict")
    lines = []
    for r in rows:
        change = "-" if not r.baseline else f"{(r.now - r.baseline) / r.baseline * 100:+.1f} %"
        base = "-" if r.baseline is None else f"{r.baseline:.4g}"
        spread = "-" if r.spread is None else f"{r.spread:.3g}"
        lines.append((r.scenario, r.controller, r.axis, base, spread, f"{r.now:.4g}", change, r.verdict))
    widths = [max(len(x[i]) for x in [header, *lines]) for i in range(len(header))]
    out = ["  ".join(h.ljust(w) for h, w in zip(header, widths)), "  ".join("-" * w for w in widths)]
    out += ["  ".join(c.ljust(w) for c, w in zip(line, widths)).rstrip() for line in lines]
    return "\n".join(out)
