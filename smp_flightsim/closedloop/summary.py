"""The run summary that fly, simulate and replay print (and store in the sidecar): one code path,
so a replayed log prints exactly what its run printed."""

from __future__ import annotations

from typing import Any

import numpy as np

from smp_flightsim.closedloop.metrics import ALL_AXES, control_effort, tracking_errors
from smp_flightsim.model.params import MechanicalParams
from smp_flightsim.model.plant import LimitFlag, describe_flags
from smp_flightsim.runlog import RunLog

CUE_KEYS = ("cue_gap", "aircraft_rates", "drive_demand")  # the rotation stage's figures (`flight.cue_report`)


def stored_cue(meta: dict[str, Any]) -> dict[str, Any]:
    """The rotation stage's figures in a log's sidecar summary, from the run that made the log."""
    stored = meta.get("summary") or {}
    return {k: stored[k] for k in CUE_KEYS if k in stored}


def summarise(log: RunLog, t_from_s: float = 0.0, mech: MechanicalParams = MechanicalParams()) -> dict[str, Any]:
    """RMSE and e_Max per axis over t >= t_from_s, effort, and the limit hits recorded in the log."""
    errors = tracking_errors(log, t_from_s)
    duration = float(log.data["time_s"][-1])
    effort = control_effort(log, min(10.0, duration / 2), mech.mass_kg * mech.gravity_m_s2)
    flags = log.data["limit_flags"].astype(int)
    rows_with = {f.name: int(((flags & int(f)) != 0).sum()) for f in LimitFlag}  # type: ignore[misc]
    return stored_cue(log.meta) | {
        "metric_from_s": t_from_s,
        "rmse": {a: e.rmse for a, e in errors.items()},
        "emax": {a: e.emax for a, e in errors.items()},
        "effort_rotational_Nm2s": effort.rotational_transient + effort.rotational_steady,
        "effort_translational_N2s": effort.translational_transient + effort.translational_steady,
        "limit_rows": {k: v for k, v in rows_with.items() if v},
        "limit_flags_any": int(np.bitwise_or.reduce(flags)) if len(flags) else 0,
    }


def run_summary(log: RunLog, t_from_s: float = 0.0, extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """A simulated run's sidecar summary: `summarise` over t >= t_from_s, `extra` (the rotation
    stage's figures, ...), and the plant steps per limit that acted (the whole run)."""
    return summarise(log, t_from_s) | (extra or {}) | {"limit_counts": log.meta["limit_counts"]}


def render(summary: dict[str, Any]) -> str:
    lines = [f"errors over t >= {summary['metric_from_s']:g} s (roll, pitch, yaw: the attitude error about the body axes; attitude: its angle)",
             "axis     RMSE        e_Max"]  # fmt: skip
    for a in ALL_AXES:
        unit = "m" if a in ("x", "y", "z") else "deg"
        lines.append(f"{a:<8} {summary['rmse'][a]:<11.4g} {summary['emax'][a]:<11.4g} {unit}")
    lines.append(
        f"effort: rotational {summary['effort_rotational_Nm2s']:.4g} (N m)^2 s, "
        f"translational {summary['effort_translational_N2s']:.4g} N^2 s (without the weight)"
    )
    gap = summary.get("cue_gap")
    if gap:
        line = (f"cue gap (aircraft -> platform reference): max {gap['max_deg']:.3g} deg, RMS {gap['rms_deg']:.3g} deg, "
                f"above 1 deg for {gap['above_1deg_s']:.2f} s")  # fmt: skip
        if gap["max_deg"] > 0.0:
            line += f" in {gap['episodes']} episode{'s' if gap['episodes'] != 1 else ''}"
            if gap["released_at_s"] is None:
                line += "; the largest had not closed by the end"
            else:
                allow = "" if gap["limits_allow_s"] is None else f" (the limits allow {gap['limits_allow_s']:.2f} s)"
                line += (f"; in the largest the aircraft came back within the platform's reach at t = {gap['released_at_s']:.2f} s "
                         f"and the gap closed {gap['closed_in_s']:.2f} s later{allow}")  # fmt: skip
        lines.append(line)
    rates = summary.get("aircraft_rates")
    if rates:
        lines.append("aircraft body rates, peak (the platform's capability about that axis then): "
                     + ", ".join(f"{a} {r['peak_deg_s']:.1f} deg/s at {r['at_s']:.2f} s ({r['platform_deg_s']:.1f})" for a, r in rates.items()))
    hits = summary["limit_rows"]
    lines.append("limit hits (control steps): " + (", ".join(f"{k} {v}" for k, v in hits.items()) if hits else "none"))
    if summary["limit_flags_any"]:
        lines.append(f"limits that acted: {', '.join(describe_flags(summary['limit_flags_any']))}")
    return "\n".join(lines)
