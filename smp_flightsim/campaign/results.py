"""A campaign's results: the per-sample table (CSV), the summary (JSON: percentiles, limit hits,
failures, the worst samples with the command that re-flies each), the report printed on the
terminal, and PNG plots of the distributions per controller.

The table has no timing or host columns: whichever executor flew the samples, its rows are the
same bytes (floats as Python's shortest round-trip repr, which reads back as the same double).
Units: x, y, z in m; roll, pitch, yaw (the attitude error about the body axes) and attitude (its
geodesic angle) in deg; drawn values in the campaign file's units.
"""

from __future__ import annotations

import csv
import io
import json
import math
import shlex
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from smp_flightsim.campaign.run import SampleResult
from smp_flightsim.campaign.spec import Campaign
from smp_flightsim.closedloop.metrics import ALL_AXES
from smp_flightsim.files import write_atomic
from smp_flightsim.paper.experiments import slug

UNIT = {"x": "m", "y": "m", "z": "m", "roll": "deg", "pitch": "deg", "yaw": "deg", "attitude": "deg"}
PERCENTILES = (50, 95)
FORMAT = "smp-flightsim-campaign"
VERSION = 1
TABLE, SUMMARY, REPORT, PARTIAL = "samples.csv", "summary.json", "report.txt", "samples.partial.csv"


def is_output(name: str) -> bool:
    """Whether a file of this name is one a campaign writes in its results folder."""
    return name in (TABLE, SUMMARY, REPORT, PARTIAL) or name.endswith(".png")


def columns(campaign: Campaign) -> list[str]:
    errors = [f"{m}_{a}_{UNIT[a]}" for m in ("emax", "rmse") for a in ALL_AXES]
    return ["case", "controller", "sample", "plant_seed", *campaign.columns, *errors, "limit_steps", "failure"]


def _cell(v: float) -> str:
    return "" if math.isnan(v) else repr(float(v))


def ordered(campaign: Campaign, results: list[SampleResult]) -> list[SampleResult]:
    """The results in the campaign's order: case, controller, sample."""
    cases, ctrls = campaign.case_names, campaign.controllers
    return sorted(results, key=lambda r: (cases.index(r.case), ctrls.index(r.controller), r.sample))


def _row(campaign: Campaign, r: SampleResult) -> list[Any]:
    errors = [_cell(r.emax[a]) for a in ALL_AXES] + [_cell(r.rmse[a]) for a in ALL_AXES]
    return [r.case, r.controller, r.sample, r.plant_seed, *(_cell(r.values[c]) for c in campaign.columns), *errors, r.limit_steps, r.failure]


def table_csv(campaign: Campaign, results: list[SampleResult]) -> str:
    """The per-sample table, one row per flown sample, in `ordered` order."""
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    w.writerow(columns(campaign))
    w.writerows(_row(campaign, r) for r in ordered(campaign, results))
    return out.getvalue()


class PartialTable:
    """The table's rows in the order they finish, appended and flushed as they come
    (`samples.partial.csv`), so that a campaign killed outright keeps its flights; `write`
    removes it once the sorted table is in place."""

    def __init__(self, campaign: Campaign, out: Path) -> None:
        self.campaign = campaign
        self._file = open(out / PARTIAL, "w", newline="")
        self._csv = csv.writer(self._file, lineterminator="\n")
        self._csv.writerow(columns(campaign))

    def append(self, r: SampleResult) -> None:
        self._csv.writerow(_row(self.campaign, r))
        self._file.flush()

    def close(self) -> None:
        self._file.close()


def refly_command(campaign: Campaign, r: SampleResult) -> str:
    """The one command that re-flies sample r and writes its run log (from any folder; it
    refuses if the campaign file has changed since)."""
    return shlex.join(["smp-flightsim", "campaign", campaign.source, "--sample", str(r.sample), "--case", r.case, "--controller", r.controller,
                       "--digest", campaign.digest])  # fmt: skip


def _spread(values: list[float]) -> dict[str, float | None]:
    v = np.asarray([x for x in values if not math.isnan(x)])
    if len(v) == 0:
        return {f"p{p}": None for p in PERCENTILES} | {"max": None}
    return {f"p{p}": float(np.percentile(v, p)) for p in PERCENTILES} | {"max": float(v.max())}


def worst(campaign: Campaign, results: list[SampleResult]) -> list[SampleResult]:
    """The campaign's `worst` samples of one case and controller: failures first, then the
    largest attitude e_Max."""
    ranked = sorted(results, key=lambda r: (not r.failure, -(0.0 if math.isnan(r.emax["attitude"]) else r.emax["attitude"]), r.sample))
    return ranked[: campaign.worst]


@dataclass(frozen=True)
class Outcome:
    """How the run went, for the summary (not in the table)."""

    executor: str
    wall_s: float
    flights: int  # tasks planned
    stopped: str | None  # why the run ended early ("interrupted", a worker died, ...), None when it did not


def summary(campaign: Campaign, results: list[SampleResult], skipped: tuple[tuple[str, str, str], ...], outcome: Outcome) -> dict[str, Any]:
    """The JSON summary: per case and controller the percentiles (numpy's linear interpolation,
    over the flights that finished: the failures are counted beside them), limit hits, failures
    and worst samples."""
    groups: dict[str, dict[str, list[SampleResult]]] = {}
    for r in ordered(campaign, results):
        groups.setdefault(r.case, {}).setdefault(r.controller, []).append(r)
    cases: dict[str, Any] = {}
    for case, ctrls in groups.items():
        for ctrl, rs in ctrls.items():
            cases.setdefault(case, {})[ctrl] = {
                "samples": len(rs),
                "failures": sum(1 for r in rs if r.failure),
                "limit_hits": sum(1 for r in rs if r.limit_steps > 0),
                "limit_steps": sum(r.limit_steps for r in rs),
                "emax": {a: _spread([r.emax[a] for r in rs]) for a in ALL_AXES},
                "rmse": {a: _spread([r.rmse[a] for r in rs]) for a in ALL_AXES},
                "worst": [{"sample": r.sample, "plant_seed": r.plant_seed, "emax_attitude_deg": None if math.isnan(r.emax["attitude"]) else r.emax["attitude"],
                           "failure": r.failure or None, "values": r.values, "command": refly_command(campaign, r)} for r in worst(campaign, rs)],
            }  # fmt: skip
    durations = {m.name: m.duration_s for m in campaign.maneuvers} | {s.name: s.duration_s for s in campaign.scenarios}
    sim_s = sum(durations[r.case] for r in results)
    return {
        "format": FORMAT, "version": VERSION, "campaign": campaign.describe(), "units": UNIT,
        "flights": {"planned": outcome.flights, "flown": len(results), "stopped": outcome.stopped},
        "executor": outcome.executor, "wall_s": outcome.wall_s, "simulated_s": sim_s,
        "sim_min_per_wall_min": sim_s / outcome.wall_s if outcome.wall_s > 0 else None,
        "skipped": [{"case": c, "controller": k, "why": why} for c, k, why in skipped],
        "cases": cases,
    }  # fmt: skip


def _three(s: dict[str, float | None], scale: float) -> str:
    return " / ".join("-" if s[k] is None else f"{s[k] * scale:.3g}" for k in ("p50", "p95", "max"))  # type: ignore[operator]


def report(campaign: Campaign, doc: dict[str, Any]) -> str:
    """The report printed on the terminal (and kept as report.txt)."""
    f = doc["flights"]
    lines = [f"campaign {campaign.name}: {f['flown']} of {f['planned']} flights ({len(campaign.case_names)} cases x "
             f"{len(campaign.controllers)} controllers x {campaign.samples} samples, seed {campaign.seed}) on {doc['executor']} in "
             f"{doc['wall_s']:.1f} s: {doc['simulated_s'] / 60:.1f} simulated min, "
             f"{doc['sim_min_per_wall_min'] or 0:.0f} simulated min per wall min" + (f"; STOPPED EARLY: {f['stopped']}" if f["stopped"] else "")]  # fmt: skip
    header = ("case", "controller", "n", "failed", "limit hit", "attitude e_Max deg p50/p95/max", "attitude RMSE deg p50/p95/max",
              "position e_Max mm p50/p95/max (worst of x, y, z)")  # fmt: skip
    rows = []
    for case, ctrls in doc["cases"].items():
        for ctrl, s in ctrls.items():
            pos = {k: max((s["emax"][a][k] for a in ("x", "y", "z") if s["emax"][a][k] is not None), default=None) for k in ("p50", "p95", "max")}
            rows.append((case, ctrl, str(s["samples"]), str(s["failures"]), str(s["limit_hits"]), _three(s["emax"]["attitude"], 1.0),
                         _three(s["rmse"]["attitude"], 1.0), _three(pos, 1000.0)))  # fmt: skip
    widths = [max(len(x[i]) for x in [header, *rows]) for i in range(len(header))]
    lines += ["", "  ".join(h.ljust(w) for h, w in zip(header, widths)).rstrip(), "  ".join("-" * w for w in widths)]
    lines += ["  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in rows]
    lines.append("(percentiles over the flights that finished; position e_Max: the largest of the x, y and z percentiles, the JSON has each axis)")
    if campaign.worst:
        lines += ["", f"worst {campaign.worst} samples per case and controller (failures first, then attitude e_Max), each with the command that re-flies it:"]
        for case, ctrls in doc["cases"].items():
            for ctrl, s in ctrls.items():
                for w in s["worst"]:
                    what = f"FAILED: {w['failure']}" if w["failure"] else f"{w['emax_attitude_deg']:.3g} deg"
                    lines.append(f"  {case} {ctrl} sample {w['sample']}: {what}\n    {w['command']}")
    for s in doc["skipped"]:
        lines.append(f"skipped {s['case']} x {s['controller']}: {s['why']}")
    return "\n".join(lines)


def plot(campaign: Campaign, results: list[SampleResult], out: Path) -> list[Path]:
    """One PNG per case: the attitude e_Max, attitude RMSE and position e_Max (worst of x, y, z)
    of its samples per controller, as box plots with every sample drawn over them (on a log
    scale when the values span more than a factor of 20)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths: list[Path] = []
    names: set[str] = set()
    for case in campaign.case_names:
        rs = [r for r in results if r.case == case and not r.failure]
        ctrls = [c for c in campaign.controllers if any(r.controller == c for r in rs)]
        if not ctrls:
            continue
        failed = {c: sum(1 for r in results if r.case == case and r.controller == c and r.failure) for c in ctrls}
        labels = [f"{c}\n{sum(1 for r in rs if r.controller == c)} ok" + (f", {failed[c]} failed" if failed[c] else "") for c in ctrls]
        panels = (("attitude e_Max (deg)", lambda r: r.emax["attitude"]), ("attitude RMSE (deg)", lambda r: r.rmse["attitude"]),
                  ("position e_Max (mm, worst of x, y, z)", lambda r: 1000.0 * max(r.emax[a] for a in ("x", "y", "z"))))  # fmt: skip
        fig, axes = plt.subplots(1, 3, figsize=(4.0 * 3, 3.8), squeeze=False)
        for ax, (title, value) in zip(axes[0], panels):
            data = [[value(r) for r in rs if r.controller == c] for c in ctrls]
            ax.boxplot(data, showfliers=False)
            ax.set_xticks(range(1, len(ctrls) + 1), labels, fontsize=8)
            for i, d in enumerate(data, start=1):
                jitter = np.linspace(-0.15, 0.15, len(d)) if len(d) > 1 else np.zeros(1)
                ax.plot(i + jitter, d, ".", ms=3, alpha=0.5)
            flat = [v for d in data for v in d]
            if flat and min(flat) > 0 and max(flat) > 20 * min(flat):
                ax.set_yscale("log")  # the controllers' errors differ by orders of magnitude
                title += ", log scale"
            ax.set_title(title, fontsize=9)
            ax.grid(alpha=0.3)
        fig.suptitle(f"{campaign.name}: {case}")
        fig.tight_layout()
        name = slug(case)
        while name in names:  # two case names with one slug
            name += "_"
        names.add(name)
        path = out / f"{name}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        paths.append(path)
    return paths


def write(campaign: Campaign, results: list[SampleResult], doc: dict[str, Any], out: Path) -> list[Path]:
    """samples.csv, summary.json, report.txt and the PNGs in `out` (each file whole or not at
    all), then the partial table goes; the paths written."""
    out.mkdir(parents=True, exist_ok=True)
    table, summ, rep = out / TABLE, out / SUMMARY, out / REPORT
    write_atomic(table, table_csv(campaign, results))
    write_atomic(summ, json.dumps(doc, indent=2, allow_nan=False) + "\n")
    write_atomic(rep, report(campaign, doc) + "\n")
    paths = [table, summ, rep, *plot(campaign, results, out)]
    (out / PARTIAL).unlink(missing_ok=True)
    return paths
