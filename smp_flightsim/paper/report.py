"""The paper's tables from a suite run: Table IV and V as "sim | paper", robustness, effort, lag, T1.

`report(results)` builds the JSON-ready dictionary (shape documented in `launch.py paper
--help`); `render(report)` the text tables.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from smp_flightsim.closedloop.metrics import AxisError, finite_time_bound, reaching_time, tracking_errors
from smp_flightsim.model.params import MechanicalParams
from smp_flightsim.paper.experiments import RunScore
from smp_flightsim.paper.values import (
    SINE_DELAY_S,
    STEP_CONVERGENCE_S,
    TABLE_IV,
    TABLE_V_POSITION,
    TABLE_V_ROTATION,
    paper_key,
)
from smp_flightsim.runlog import RunLog

ROT = ("roll", "pitch", "yaw")
POS = ("x", "y", "z")
ROBUSTNESS = ("robust-kinematic", "robust-dynamic", "friction", "inertia", "inertia-minus")
Results = dict[tuple[str, str], tuple[RunScore, RunLog]]


def _cells(score: RunScore, axes: tuple[str, ...], unit: str) -> dict[str, dict[str, float]]:
    return {a: {f"rmse_{unit}": score.errors[a].rmse, f"emax_{unit}": score.errors[a].emax} for a in axes}


def t1_rows(results: Results, mech: MechanicalParams = MechanicalParams()) -> list[dict[str, Any]]:
    """Theorem 1's bound T1 beside the measured reaching time, for the DOB-SMC runs of step-roll
    (each with its own k1 and p, from its log's sidecar)."""
    rows = []
    for (scen, ctrl), (_, log) in results.items():
        if scen != "step-roll" or not ctrl.startswith("dob-smc"):
            continue
        gains = log.meta["controller"]["gains"]
        k1, p = gains["k1"]["orientation"], gains["p"]["orientation"]
        cols = ("sigma4", "sigma5", "sigma6")
        sigma0 = log.array(cols)[0]
        if np.any(np.isnan(sigma0)):
            continue
        bound = finite_time_bound(sigma0, mech.inertia_axial_kg_m2, k1, p) if np.linalg.norm(sigma0) > 0 else 0.0
        rows.append(
            {
                "controller": ctrl,
                "sigma0_norm": float(np.linalg.norm(sigma0)),
                "t1_bound_s": bound,
                "reaching_s": reaching_time(log, cols) if np.linalg.norm(sigma0) > 0 else 0.0,
            }
        )
    return rows


def report(results: Results) -> dict[str, Any]:
    """The JSON report of a suite run (see module docstring)."""
    by: dict[str, dict[str, RunScore]] = {}
    for (scen, ctrl), (score, _) in results.items():
        by.setdefault(scen, {})[ctrl] = score
    out: dict[str, Any] = {"table_iv": {}, "table_v": {"position": {}, "coupled_rotation": {}}, "robustness": {}, "effort": {}, "lag_s": {}}
    for key, scen in (("step", "step-roll"), ("sine", "sine-roll")):
        if scen in by:
            out["table_iv"][key] = {c: _cells(s, ROT, "deg") for c, s in by[scen].items()}
    if "circle" in by:
        out["table_v"]["position"] = {c: _cells(s, POS, "m") for c, s in by["circle"].items()}
        out["table_v"]["coupled_rotation"] = {c: _cells(s, ROT, "deg") for c, s in by["circle"].items()}
    for scen in ROBUSTNESS:
        if scen in by:
            out["robustness"][scen] = {c: _cells(s, ("roll",), "deg") for c, s in by[scen].items()}
    for scen, ctrls in by.items():
        out["effort"][scen] = {
            c: {
                "rotational_transient_Nm2s": s.effort.rotational_transient,
                "rotational_steady_Nm2s": s.effort.rotational_steady,
                "translational_transient_N2s": s.effort.translational_transient,
                "translational_steady_N2s": s.effort.translational_steady,
            }
            for c, s in ctrls.items()
        }
        lags = {c: {a: v for a, v in s.lag_s.items() if v is not None} for c, s in ctrls.items()}
        if any(lags.values()):
            out["lag_s"][scen] = lags
    out["convergence_s"] = {scen: {c: s.convergence_s for c, s in ctrls.items()} for scen, ctrls in by.items()}
    out["limit_steps"] = {scen: {c: s.limit_steps for c, s in ctrls.items()} for scen, ctrls in by.items()}
    out["t1"] = t1_rows(results)
    return out


def _fmt(v: float) -> str:
    if v == 0:
        return "0"
    return f"{v:.2g}" if abs(v) < 1e-2 else f"{v:.3g}"


def _pair(d: dict[str, float], unit: str) -> str:
    return f"{_fmt(d[f'rmse_{unit}'])}/{_fmt(d[f'emax_{unit}'])}"


def _table(title: str, header: list[str], rows: list[list[str]]) -> str:
    widths = [max(len(r[i]) for r in [header] + rows) for i in range(len(header))]
    lines = [title, "  ".join(h.ljust(w) for h, w in zip(header, widths)), "  ".join("-" * w for w in widths)]
    lines += ["  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in rows]
    return "\n".join(lines)


def _paper_cell(paper: dict[str, dict[str, tuple[float, float]]], ctrl: str, axis: str) -> str:
    key = paper_key(ctrl)
    if key is None or key not in paper:
        return "-"
    r, e = paper[key][axis]
    return f"{_fmt(r)}/{_fmt(e)}"


def render(rep: dict[str, Any]) -> str:
    """Text tables of a report."""
    parts = []
    rows = []
    for key, label in (("step", "step (after 30 s)"), ("sine", "sinusoid")):
        for ctrl, cells in rep["table_iv"].get(key, {}).items():
            rows.append([label, ctrl] + [f"{_pair(cells[a], 'deg')} | {_paper_cell(TABLE_IV[key], ctrl, a)}" for a in ROT])
    parts.append(_table("Table IV: orientation RMSE/e_Max (deg), each cell sim | paper", ["input", "controller", "roll", "pitch", "yaw"], rows))
    rows = []
    for ctrl, cells in rep["table_v"]["position"].items():
        rows.append(["position (m)", ctrl] + [f"{_pair(cells[a], 'm')} | {_paper_cell(TABLE_V_POSITION, ctrl, a)}" for a in POS])
    for ctrl, cells in rep["table_v"]["coupled_rotation"].items():
        rows.append(["coupled rotation (deg)", ctrl] + [f"{_pair(cells[a], 'deg')} | {_paper_cell(TABLE_V_ROTATION, ctrl, a)}" for a in ROT])
    parts.append(_table("Table V: circle RMSE/e_Max, each cell sim | paper (X,Y,Z or roll,pitch,yaw)", ["quantity", "controller", "X / roll", "Y / pitch", "Z / yaw"], rows))
    ctrls = sorted({c for v in rep["robustness"].values() for c in v}, key=controller_order)
    rows = [[scen] + [_pair(v[c]["roll"], "deg") if c in v else "-" for c in ctrls] for scen, v in rep["robustness"].items()]
    parts.append(_table("Robustness (Figs. 6-7): roll RMSE/e_Max (deg) after 10 s", ["scenario"] + ctrls, rows))
    rows = []
    for scen in ("step-roll", "sine-roll"):
        for c, e in sorted(rep["effort"].get(scen, {}).items(), key=lambda kv: controller_order(kv[0])):
            rows.append([scen, c, f"{e['rotational_transient_Nm2s']:.4g}", f"{e['rotational_steady_Nm2s']:.4g}"])
    parts.append(_table("Control effort (Fig. 9): sum ||u_rot||^2 dt, (N m)^2 s, transient | steady (split at 30 s / 10 s)", ["scenario", "controller", "transient", "steady"], rows))
    rows = []
    for scen, v in rep["lag_s"].items():
        for c, axes in sorted(v.items(), key=lambda kv: controller_order(kv[0])):
            paper = SINE_DELAY_S.get(paper_key(c) or "", math.nan) if scen == "sine-roll" else math.nan
            rows.append([scen, c, ", ".join(f"{a} {lag * 1000:.0f} ms" for a, lag in axes.items()), "-" if math.isnan(paper) else f"{paper * 1000:.0f} ms"])
    parts.append(_table("Lag of the response behind the reference (cross-correlation)", ["scenario", "controller", "sim", "paper (sine)"], rows))
    rows = []
    for c, conv in sorted(rep["convergence_s"].get("step-roll", {}).items(), key=lambda kv: controller_order(kv[0])):
        t = conv.get("roll")
        paper = STEP_CONVERGENCE_S.get(paper_key(c) or "")
        rows.append([c, "never" if t is None else f"{t:.1f} s", "-" if paper is None else f"< {paper:.0f} s"])
    parts.append(_table("Step convergence: time after which |e_roll| stays below 0.5 deg", ["controller", "sim", "paper"], rows))
    rows = [
        [r["controller"], f"{r['sigma0_norm']:.3g}", f"{r['t1_bound_s']:.3g} s", "-" if r["reaching_s"] is None else f"{r['reaching_s']:.2f} s"]
        for r in rep["t1"]
    ]
    parts.append(_table("Theorem 1 on step-roll: bound T1 (Eq. 7, exponent of Eq. 11) vs measured reaching time", ["controller", "|sigma(0)| rad/s", "T1 bound", "reached"], rows))
    return "\n\n".join(parts)


def _seed_cell(errors: list[AxisError]) -> dict[str, float]:
    """One axis's RMSE and e_Max over the seeds: median and worst."""
    r, e = np.array([x.rmse for x in errors]), np.array([x.emax for x in errors])
    return {"rmse_median": float(np.median(r)), "rmse_worst": float(r.max()), "emax_median": float(np.median(e)), "emax_worst": float(e.max())}


def seed_rows(scores: dict[tuple[str, str], list[RunScore]]) -> dict[str, dict[str, dict[str, dict[str, float]]]]:
    """{scenario: {controller: {axis: {rmse_median, rmse_worst, emax_median, emax_worst}}}} over the
    seeds of each pair, on the axes the paper reports (the commanded ones; the circle's X and Y and
    its coupled rotation); units as `report` (m for x, y, z; deg for the rotations)."""
    out: dict[str, dict[str, dict[str, dict[str, float]]]] = {}
    for (scen, ctrl), runs in scores.items():
        axes = ("x", "y", "roll", "pitch", "yaw") if scen == "circle" else tuple(runs[0].convergence_s)
        out.setdefault(scen, {})[ctrl] = {a: _seed_cell([s.errors[a] for s in runs]) for a in axes}
    return out


def seed_ordering(rows: dict[str, dict[str, dict[str, dict[str, float]]]], best: str, middle: str, worst: str) -> dict[str, dict[str, dict[str, bool]]]:
    """Whether best < middle < worst holds for the median and for the worst seed of RMSE and e_Max,
    on each scenario's axes in `seed_rows`."""
    out: dict[str, dict[str, dict[str, bool]]] = {}
    for scen, ctrls in rows.items():
        if all(c in ctrls for c in (best, middle, worst)):
            out[scen] = {a: {k: ctrls[best][a][k] < ctrls[middle][a][k] < ctrls[worst][a][k] for k in ctrls[best][a]} for a in ctrls[best]}
    return out


# The dutch roll is judged over its first 50 s, while it oscillates (as in the issue that set the goal).
FLIGHT_WINDOW_S = {"dutch-roll": 50.0}
FLIGHT_AXES = ("attitude", "x", "y", "z")


def flight_rows(logs: dict[tuple[str, str], list[RunLog]]) -> dict[str, dict[str, dict[str, dict[str, float]]]]:
    """`seed_rows` for flights: {flight: {controller: {axis: ...}}} over each pair's seeds, on the
    attitude (geodesic angle, deg) and X, Y, Z (m), over `FLIGHT_WINDOW_S` or the whole flight."""
    out: dict[str, dict[str, dict[str, dict[str, float]]]] = {}
    for (name, ctrl), runs in logs.items():
        errs = [tracking_errors(log, 0.0, FLIGHT_WINDOW_S.get(name, math.inf)) for log in runs]
        out.setdefault(name, {})[ctrl] = {a: _seed_cell([x[a] for x in errs]) for a in FLIGHT_AXES}
    return out


_SEED_PAPER = {"step-roll": TABLE_IV["step"], "sine-roll": TABLE_IV["sine"], "circle": TABLE_V_POSITION}


def render_seeds(rows: dict[str, dict[str, dict[str, dict[str, float]]]], n_seeds: int, title: str | None = None) -> str:
    """The seed statistics as a table, the paper's rig figures beside where it gives them."""
    table = []
    for scen, ctrls in rows.items():
        for ctrl, axes in sorted(ctrls.items(), key=lambda kv: controller_order(kv[0])):
            for a, c in axes.items():
                paper = _SEED_PAPER.get(scen)
                cell = _paper_cell(paper, ctrl, a) if paper is not None and a in next(iter(paper.values()), {}) else "-"
                table.append([scen, ctrl, a, f"{_fmt(c['rmse_median'])}/{_fmt(c['rmse_worst'])}", f"{_fmt(c['emax_median'])}/{_fmt(c['emax_worst'])}", cell])
    title = title or f"Over {n_seeds} seeds (0-{n_seeds - 1}): RMSE and e_Max as median/worst (m or deg; step after 30 s, robustness after 10 s); paper's rig RMSE/e_Max"
    return _table(title, ["scenario", "controller", "axis", "RMSE", "e_Max", "paper"], table)


CONTROLLER_ORDER = ("pid", "i-smc", "i-smc-encoder", "dob-smc-levant", "dob-smc", "dob-smc-no-init", "pid-euler", "i-smc-euler", "i-smc-encoder-euler",
                    "dob-smc-euler", "dob-smc-printed")  # fmt: skip


def controller_order(name: str) -> tuple[int, str]:
    return (CONTROLLER_ORDER.index(name) if name in CONTROLLER_ORDER else len(CONTROLLER_ORDER), name)


def ordering(results: Results, best: str = "dob-smc", middle: str = "i-smc", worst: str = "pid") -> dict[str, dict[str, dict[str, bool]]]:
    """Whether best < middle < worst holds in RMSE and e_Max on each scenario's commanded axes
    (for the circle, also the coupled rotation, as Table V reports it)."""
    out: dict[str, dict[str, dict[str, bool]]] = {}
    scenarios = sorted({s for s, _ in results})
    for scen in scenarios:
        if not all((scen, c) in results for c in (best, middle, worst)):
            continue
        sb, sm, sw = (results[(scen, c)][0] for c in (best, middle, worst))
        axes = sb.convergence_s.keys() if scen != "circle" else ("x", "y", "roll", "pitch", "yaw")
        out[scen] = {
            a: {
                "rmse": sb.errors[a].rmse < sm.errors[a].rmse < sw.errors[a].rmse,
                "emax": sb.errors[a].emax < sm.errors[a].emax < sw.errors[a].emax,
            }
            for a in axes
        }
    return out
