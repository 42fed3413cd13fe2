"""Regression on e_Max: run the suite (the paper's scenarios and the flight maneuvers), compare each
scenario or flight x controller x axis with a baseline.

Baseline file (JSON): {"format": "smp-flightsim-regress-baseline", "version": 1,
"emax": {scenario: {controller: {axis: value}}}} with values in m (x, y, z) and deg (roll, pitch,
yaw: the attitude error about the body axes; attitude: the geodesic angle), e_Max over each
scenario's metric window. A value regresses when now > baseline (1 + tolerance) + floor, with
floors of 0.01 deg and 0.1 mm so that noise-level errors on uncommanded axes do not flap.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from smp_flightsim.metrics import ALL_AXES

FORMAT = "smp-flightsim-regress-baseline"
VERSION = 1
FLOOR = {"x": 1e-4, "y": 1e-4, "z": 1e-4, "roll": 0.01, "pitch": 0.01, "yaw": 0.01, "attitude": 0.01}
Table = dict[str, dict[str, dict[str, float]]]


class BaselineError(ValueError):
    """A baseline file that cannot be used (one-line message naming the file)."""


@dataclass(frozen=True)
class Row:
    scenario: str
    controller: str
    axis: str
    baseline: float | None
    now: float
    verdict: str  # "ok", "improved", "REGRESSED", "NOT IN BASELINE"

    @property
    def failed(self) -> bool:
        return self.verdict in ("REGRESSED", "NOT IN BASELINE")


def load_baseline(path: Path) -> Table:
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
    if data.get("version") != VERSION:
        raise BaselineError(f"{path}: unsupported baseline version {data.get('version')!r}")
    table = data.get("emax")
    if not isinstance(table, dict):
        raise BaselineError(f"{path}: missing 'emax' table")
    for scen, ctrls in table.items():
        if not isinstance(ctrls, dict):
            raise BaselineError(f"{path}: emax.{scen} must map controllers to axes")
        for ctrl, axes in ctrls.items():
            if not isinstance(axes, dict):
                raise BaselineError(f"{path}: emax.{scen}.{ctrl} must map axes to numbers")
            for axis, v in axes.items():
                if axis not in ALL_AXES or not isinstance(v, (int, float)) or isinstance(v, bool) or not v >= 0:
                    raise BaselineError(f"{path}: emax.{scen}.{ctrl}.{axis} must be a known axis with a number >= 0")
    return table


def save_baseline(path: Path, table: Table) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    doc: dict[str, Any] = {"format": FORMAT, "version": VERSION, "units": "m for x y z, deg for roll pitch yaw attitude", "emax": table}
    path.write_text(json.dumps(doc, indent=2, sort_keys=True) + "\n")


def compare(baseline: Table, now: Table, tolerance: float) -> list[Row]:
    rows = []
    for scen, ctrls in now.items():
        for ctrl, axes in ctrls.items():
            for axis, value in axes.items():
                base = baseline.get(scen, {}).get(ctrl, {}).get(axis)
                if base is None:
                    verdict = "NOT IN BASELINE"
                elif value > base * (1 + tolerance) + FLOOR[axis]:
                    verdict = "REGRESSED"
                elif value < base * (1 - tolerance) - FLOOR[axis]:
                    verdict = "improved"
                else:
                    verdict = "ok"
                rows.append(Row(scen, ctrl, axis, base, value, verdict))
    return rows


def render(rows: list[Row]) -> str:
    header = ("scenario", "controller", "axis", "baseline", "now", "change", "verdict")
    lines = []
    for r in rows:
        change = "-" if not r.baseline else f"{(r.now - r.baseline) / r.baseline * 100:+.1f} %"
        base = "-" if r.baseline is None else f"{r.baseline:.4g}"
        lines.append((r.scenario, r.controller, r.axis, base, f"{r.now:.4g}", change, r.verdict))
    widths = [max(len(x[i]) for x in [header, *lines]) for i in range(len(header))]
    out = ["  ".join(h.ljust(w) for h, w in zip(header, widths)), "  ".join("-" * w for w in widths)]
    out += ["  ".join(c.ljust(w) for c, w in zip(line, widths)).rstrip() for line in lines]
    return "\n".join(out)
