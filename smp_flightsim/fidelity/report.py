"""What the pilot perceives in the aircraft and on the platform over a run log (`launch.py report`).

Six channels at the pilot's head (`fidelity.motion`, cockpit axes forward-left-up): roll, pitch
and yaw (body rates, rad/s, through the semicircular-canal model) and surge, sway and heave
(specific force, m/s^2, through the otolith model; `cueing.perception`). Per channel:
- perceived error: the platform's perceived signal minus the aircraft's, RMS and largest;
- false cues: time (and episodes) in which both perceived signals exceed the channel's
  perception threshold with opposite signs (the pilot feels the motion reversed); spurious cues:
  the platform's exceeds it while the aircraft's does not. The specific-force channels are taken
  relative to sitting still upright (the perceived (0, 0, K g) of rest removed from both);
- motion delay: the time shift (s) that best explains the platform's signal as its reference
  delayed (least squares, `delay`): the body rate and the specific force the washout and the
  rotation stage asked of it (what the controller, the plant or the rig and, live, the link
  add; the washout reshapes the aircraft's translation on purpose and the rotation stage cuts
  rotation the rig cannot follow, which `launch.py omct` and the cue gap show). Judged against
  FAA 14 CFR Part 60's 150 ms (Levels C/D); not given where the reference hardly moves (its
  standard deviation below half the threshold).

The perception models start at rest (canals) and in the steady state of the first sample
(otoliths). The thresholds are parameters: the defaults are the values Reid & Nahon used to
judge washouts (UTIAS Report 307, 1986: 3.0, 3.6, 2.6 deg/s; 0.17, 0.17, 0.28 m/s^2), taken from
the washout literature, not re-derived here.

`analyse` is pure (a `HeadMotion` in, a `Report` out); `figures` gives the plotted series,
`write_report` the folder: report.html (one static page, the PNGs inlined), report.json (the
figures' series and every number) and a PNG per figure.
"""

from __future__ import annotations

import html
import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cueing.perception import CanalParams, OtolithParams, perceived_rotation, perceived_specific_force
from smp_flightsim.fidelity.motion import HeadMotion, on_step
from smp_flightsim.files import write_atomic
from smp_flightsim.model.params import GRAVITY_M_S2
from smp_flightsim.plots import Figure, html_image, html_table, plot_stride, render_png

CHANNELS = ("roll", "pitch", "yaw", "surge", "sway", "heave")
FAA_DELAY_S = 0.150  # 14 CFR Part 60, Levels C/D (docs/model.md, Washout values and the FAA delay limit)
REPORT_FORMAT, REPORT_VERSION = "smp-flightsim-report", 1
FIGURE_KINDS = ("rates", "specific-force")  # each plotted raw (its name) and perceived ("perceived-" + its name)
FIGURE_NAMES = tuple(n for kind in FIGURE_KINDS for n in (kind, f"perceived-{kind}"))


@dataclass(frozen=True)
class PerceptionParams:
    """The vestibular models, the perception thresholds per channel (rad/s for roll, pitch, yaw;
    m/s^2 for surge, sway, heave) and the delay search window (s)."""

    canal: CanalParams = field(default_factory=CanalParams)
    otolith: OtolithParams = field(default_factory=OtolithParams)
    rate_threshold_rad_s: tuple[float, float, float] = (math.radians(3.0), math.radians(3.6), math.radians(2.6))
    force_threshold_m_s2: tuple[float, float, float] = (0.17, 0.17, 0.28)
    max_lag_s: float = 0.5

    def __post_init__(self) -> None:
        values = (*self.rate_threshold_rad_s, *self.force_threshold_m_s2, self.max_lag_s)
        if len(self.rate_threshold_rad_s) != 3 or len(self.force_threshold_m_s2) != 3 or not all(v > 0 and math.isfinite(v) for v in values):
            raise ValueError("perception thresholds (three per kind) and the lag window must be positive")


@dataclass(frozen=True)
class Channel:
    """The figures of merit of one channel (SI: rad/s or m/s^2, s). `delay_s` None where the
    target hardly moves; `delay_note` says why or how it was found."""

    name: str
    unit: str
    threshold: float
    aircraft_peak: float
    platform_peak: float
    raw_error_max: float  # |platform - aircraft| before perception
    perceived_error_rms: float
    perceived_error_max: float
    perceived_error_max_at_s: float
    false_cue_s: float
    false_cue_episodes: int
    spurious_cue_s: float
    spurious_cue_episodes: int
    delay_s: float | None
    delay_note: str


@dataclass(frozen=True)
class Series:
    """One channel's signals over time (SI), raw and perceived, aircraft and platform, and the
    platform's reference (the delay's target)."""

    aircraft: np.ndarray
    platform: np.ndarray
    target: np.ndarray
    aircraft_perceived: np.ndarray
    platform_perceived: np.ndarray


@dataclass(frozen=True)
class Report:
    """The channels (None for the specific-force ones when the log has no aircraft specific
    force), their series and what the report could not do (`notes`)."""

    time_s: np.ndarray
    dt_s: float
    head_m: tuple[float, float, float]
    params: PerceptionParams
    channels: dict[str, Channel | None]
    series: dict[str, Series]
    notes: tuple[str, ...]


def _episodes(mask: np.ndarray) -> int:
    return int(np.count_nonzero(mask[1:] & ~mask[:-1]) + (1 if len(mask) and mask[0] else 0))


def delay(target: np.ndarray, output: np.ndarray, dt_s: float, max_lag_s: float) -> float:
    """The time shift tau (s, > 0: output behind target) that best explains the output as the
    target delayed, output(t) ~ target(t - tau), in least squares: Gauss-Newton from tau = 0 on
    the target linearly interpolated, clipped to +/- max_lag_s. (The peak of a cross-correlation
    is too flat on slow manoeuvres: a 30 s phugoid shifted by 150 ms correlates 0.9995.)"""
    t = np.arange(len(target)) * dt_s
    rate = np.gradient(target, dt_s)
    tau = 0.0
    for _ in range(8):
        shifted = np.interp(t - tau, t, target)
        slope = np.interp(t - tau, t, rate)
        keep = (t - tau >= 0) & (t - tau <= t[-1])
        den = float(np.dot(slope[keep], slope[keep]))
        if den <= 0.0:
            break
        step = float(np.dot(output[keep] - shifted[keep], slope[keep])) / den  # d/dtau of target(t - tau) is -slope
        tau = float(np.clip(tau - step, -max_lag_s, max_lag_s))
        if abs(step) < 1e-6:
            break
    return tau


def _channel(name: str, unit: str, thr: float, s: Series, t: np.ndarray, dt: float, rest: float, max_lag_s: float) -> Channel:
    err = s.platform_perceived - s.aircraft_perceived
    k = int(np.argmax(np.abs(err)))
    pa, pp = s.aircraft_perceived - rest, s.platform_perceived - rest
    felt_p, felt_a = np.abs(pp) > thr, np.abs(pa) > thr
    false = felt_p & felt_a & (np.sign(pp) != np.sign(pa))
    spurious = felt_p & ~felt_a
    if np.std(s.target) < 0.5 * thr:
        d, note = None, f"the reference hardly moves (standard deviation {np.std(s.target):.3g} {unit}, below half the threshold)"
    else:
        d = delay(s.target, s.platform, dt, max_lag_s)
        note = "against the platform's reference " + ("body rate" if unit == "rad/s" else "specific force")
        if abs(d) >= max_lag_s - dt:
            note += f"; at the edge of the +/- {max_lag_s:g} s search: the signals do not match within it"
    return Channel(name, unit, thr, float(np.max(np.abs(s.aircraft))), float(np.max(np.abs(s.platform))), float(np.max(np.abs(s.platform - s.aircraft))),
                   float(np.sqrt(np.mean(err**2))), float(abs(err[k])), float(t[k]), float(np.count_nonzero(false) * dt), _episodes(false),
                   float(np.count_nonzero(spurious) * dt), _episodes(spurious), d, note)  # fmt: skip


def analyse(motion: HeadMotion, params: PerceptionParams = PerceptionParams()) -> Report:
    """The report of `motion` (module docstring). ValueError when it has no aircraft rates (the
    run did not come from an aircraft) or its time grid is not uniform."""
    t = motion.time_s
    if motion.aircraft_rate_rad_s is None:
        raise ValueError("the log has no aircraft motion (a scenario, or a live run that never heard the aircraft): there is nothing to compare the platform with")
    steps = np.diff(t)
    dt = float(np.median(steps))
    if not (dt > 0 and np.all(on_step(steps, dt))):
        raise ValueError("the log's time grid is not uniform: the perception models need one step")
    notes = list(motion.notes)
    series: dict[str, Series] = {}
    channels: dict[str, Channel | None] = {}
    rot_a = perceived_rotation(motion.aircraft_rate_rad_s, dt, params.canal)
    rot_p = perceived_rotation(motion.platform_rate_rad_s, dt, params.canal)
    for i, name in enumerate(CHANNELS[0:3]):
        series[name] = Series(motion.aircraft_rate_rad_s[:, i], motion.platform_rate_rad_s[:, i], motion.reference_rate_rad_s[:, i], rot_a[:, i], rot_p[:, i])
        channels[name] = _channel(name, "rad/s", params.rate_threshold_rad_s[i], series[name], t, dt, 0.0, params.max_lag_s)
    if motion.aircraft_force_m_s2 is None:
        notes.append("the log has no aircraft specific force (from a flight log without accelerations, or written before those columns): "
                     "surge, sway and heave are not reported")  # fmt: skip
        channels.update({name: None for name in CHANNELS[3:6]})
    else:
        f_a = perceived_specific_force(motion.aircraft_force_m_s2, dt, params.otolith)
        f_p = perceived_specific_force(motion.platform_force_m_s2, dt, params.otolith)
        rest = np.array([0.0, 0.0, params.otolith.gain * GRAVITY_M_S2])  # the otoliths' steady output sitting still upright
        for i, name in enumerate(CHANNELS[3:6]):
            series[name] = Series(motion.aircraft_force_m_s2[:, i], motion.platform_force_m_s2[:, i], motion.reference_force_m_s2[:, i], f_a[:, i], f_p[:, i])
            channels[name] = _channel(name, "m/s^2", params.force_threshold_m_s2[i], series[name], t, dt, float(rest[i]), params.max_lag_s)
    return Report(t, dt, motion.head_m, params, channels, series, tuple(notes))


def force_error_rms(report: Report) -> float | None:
    """The perceived specific-force error as a vector, RMS over the run (m/s^2): sqrt(mean |e|^2)
    over surge, sway and heave; None without the aircraft's specific force."""
    names = CHANNELS[3:6]
    if not all(n in report.series for n in names):
        return None
    err = np.column_stack([report.series[n].platform_perceived - report.series[n].aircraft_perceived for n in names])
    return float(np.sqrt(np.mean(np.sum(err**2, axis=1))))


@dataclass(frozen=True)
class Comparison:
    """Two runs of one flight side by side (`compare`): their reports and labels."""

    a: Report
    b: Report
    label_a: str
    label_b: str


COMPARED_FIGURES = ("perceived_error_rms", "perceived_error_max", "false_cue_s", "spurious_cue_s", "delay_s")


def compare(a: Report, b: Report, label_a: str, label_b: str) -> Comparison:
    """The comparison of two reports on one flight; ValueError when their time grids differ (not
    the same flight, or not the same length)."""
    if len(a.time_s) != len(b.time_s) or abs(a.dt_s - b.dt_s) > 1e-9 or abs(float(a.time_s[0] - b.time_s[0])) > 1e-6:
        raise ValueError(f"the two logs are not on one time grid ({len(a.time_s)} rows every {a.dt_s * 1e3:g} ms against "
                         f"{len(b.time_s)} every {b.dt_s * 1e3:g} ms): compare two runs of the same flight")  # fmt: skip
    return Comparison(a, b, label_a, label_b)


def run_label(meta: dict[str, Any], fallback: str) -> str:
    """A run's short name in a comparison: its cueing mode (the log's metadata), else `fallback`."""
    cueing = meta.get("cueing")
    return str(cueing.get("mode")) if isinstance(cueing, dict) and cueing.get("mode") else fallback


def compare_runs(meta_a: dict[str, Any], a: Report, meta_b: dict[str, Any], b: Report) -> Comparison:
    """`compare` of two logs' reports (their metadata beside them), labelled by their cueing modes
    (A and B where both are alike); ValueError (one line) when they are not the same flight: another
    maneuver or aircraft, or another time grid."""
    same = [k for k in ("maneuver", "aircraft") if meta_a.get(k) != meta_b.get(k)]
    if same:
        raise ValueError(f"not the same flight ({same[0]} {meta_a.get(same[0])!r} against {meta_b.get(same[0])!r})")
    la, lb = run_label(meta_a, "A"), run_label(meta_b, "B")
    if la == lb:
        la, lb = f"{la} (A)", f"{lb} (B)"
    return compare(a, b, la, lb)


def comparison_rows(c: Comparison) -> list[list[str]]:
    """Per channel, A and B side by side (display units), header first; the specific-force vector last."""
    la, lb = c.label_a, c.label_b
    rows = [["channel", "unit", f"perceived error RMS {la} / {lb}", f"max {la} / {lb}", f"false cues s {la} / {lb}",
             f"spurious cues s {la} / {lb}", f"delay ms {la} / {lb}"]]  # fmt: skip
    for name in CHANNELS:
        ca, cb = c.a.channels.get(name), c.b.channels.get(name)
        if ca is None or cb is None:
            rows.append([name, "m/s^2", *(["n/a"] * 5)])
            continue
        unit, scale = _UNITS_SHOWN[ca.unit]
        rows.append([name, unit, f"{_fmt(ca.perceived_error_rms, scale)} / {_fmt(cb.perceived_error_rms, scale)}",
                     f"{_fmt(ca.perceived_error_max, scale)} / {_fmt(cb.perceived_error_max, scale)}", f"{ca.false_cue_s:.2f} / {cb.false_cue_s:.2f}",
                     f"{ca.spurious_cue_s:.2f} / {cb.spurious_cue_s:.2f}", f"{_fmt(ca.delay_s, 1e3)} / {_fmt(cb.delay_s, 1e3)}"])  # fmt: skip
    va, vb = force_error_rms(c.a), force_error_rms(c.b)
    rows.append(["specific force (vector)", "m/s^2", f"{_fmt(va)} / {_fmt(vb)}", "", "", "", ""])
    return rows


def comparison_json(c: Comparison, meta_b: dict[str, Any]) -> dict[str, Any]:
    """The comparison for report.json: B's log, labels, and per channel each figure for A and B."""
    def figures_of(ch: Channel | None) -> dict[str, float | None] | None:
        return None if ch is None else {k: _num(getattr(ch, k)) for k in COMPARED_FIGURES}

    return {"log": meta_b, "label_a": c.label_a, "label_b": c.label_b,
            "channels": {n: {"a": figures_of(c.a.channels.get(n)), "b": figures_of(c.b.channels.get(n))} for n in CHANNELS},
            "specific_force_error_rms_m_s2": {"a": force_error_rms(c.a), "b": force_error_rms(c.b)}}  # fmt: skip


def headline(report: Report) -> list[str]:
    """The sentences a reader needs first: delays over the limit, false and spurious cues, and the specific-force
    mismatch one-to-one attitude with a few decimetres of travel cannot avoid."""
    out = []
    over = [c for c in report.channels.values() if c is not None and c.delay_s is not None and c.delay_s > FAA_DELAY_S]
    if over:
        out.append("Motion delay above FAA Part 60's 150 ms on " + ", ".join(f"{c.name} ({c.delay_s * 1e3:.0f} ms)" for c in over) + ".")
    false = [c for c in report.channels.values() if c is not None and c.false_cue_s > 0]
    if false:
        out.append("False (reversed) cues on " + ", ".join(f"{c.name} {c.false_cue_s:.2f} s in {c.false_cue_episodes} episode(s)" for c in false) + ".")
    spurious = [c for c in report.channels.values() if c is not None and c.spurious_cue_s > 0]
    if spurious:
        out.append("Spurious cues (felt on the platform, not in the aircraft) on "
                   + ", ".join(f"{c.name} {c.spurious_cue_s:.2f} s in {c.spurious_cue_episodes} episode(s)" for c in spurious) + ".")
    forces = [c for n, c in report.channels.items() if n in CHANNELS[3:6] and c is not None]
    worst = max(forces, key=lambda c: c.raw_error_max, default=None)
    if worst is not None and worst.raw_error_max > 0.1 * GRAVITY_M_S2:
        out.append(f"Specific-force mismatch: on {worst.name} the aircraft's reached {worst.aircraft_peak / GRAVITY_M_S2:.2f} g and the platform's "
                   f"{worst.platform_peak / GRAVITY_M_S2:.2f} g, {worst.raw_error_max / GRAVITY_M_S2:.2f} g apart at most: a few decimetres of travel cannot present a sustained load "
                   "factor, and with the attitude one to one the platform presents gravity tilted as the aircraft's attitude, not where its load points.")  # fmt: skip
    if not out:
        out.append("No delay above 150 ms, no reversed or spurious cue, and the specific force within 0.1 g.")
    return out


# --- figures -----------------------------------------------------------------------------------------

_UNITS_SHOWN = {"rad/s": ("deg/s", 180.0 / math.pi), "m/s^2": ("m/s^2", 1.0)}


def figures(report: Report) -> list[Figure]:
    """The plotted figures (in display units: deg/s, m/s^2): raw and perceived, rotation and specific force."""
    out = []
    for kind, names in zip(FIGURE_KINDS, (CHANNELS[0:3], CHANNELS[3:6])):
        names = tuple(n for n in names if n in report.series)
        if not names:
            continue
        unit, scale = _UNITS_SHOWN["rad/s" if kind == "rates" else "m/s^2"]
        what = "body rate" if kind == "rates" else "specific force at the head"
        raw = tuple((n, f"{what} ({unit})", (("aircraft", report.series[n].aircraft * scale), ("platform", report.series[n].platform * scale))) for n in names)
        felt = tuple((n, f"perceived ({unit})", (("aircraft", report.series[n].aircraft_perceived * scale), ("platform", report.series[n].platform_perceived * scale),
                                                  ("error", (report.series[n].platform_perceived - report.series[n].aircraft_perceived) * scale))) for n in names)  # fmt: skip
        out.append(Figure(kind, f"{what[0].upper()}{what[1:]}: aircraft and platform", report.time_s, raw))
        out.append(Figure(f"perceived-{kind}", f"Perceived {'rotation (semicircular canals)' if kind == 'rates' else 'specific force (otoliths)'}",
                          report.time_s, felt))  # fmt: skip
    return out


def _num(v: float | None) -> float | None:
    return None if v is None or not math.isfinite(v) else float(v)


def as_json(report: Report, meta: dict[str, Any], figs: Sequence[Figure]) -> dict[str, Any]:
    """The report as JSON: what was flown, the parameters, the channels, the headline and the
    figures' series (every `stride`-th sample)."""
    stride = plot_stride(len(report.time_s))
    return {
        "format": REPORT_FORMAT,
        "version": REPORT_VERSION,
        "log": meta,
        "head_m": list(report.head_m),
        "dt_s": report.dt_s,
        "params": asdict(report.params),
        "faa_delay_limit_s": FAA_DELAY_S,
        "headline": headline(report),
        "notes": list(report.notes),
        "channels": {n: None if c is None else {k: _num(v) if isinstance(v, float) else v for k, v in asdict(c).items()} for n, c in report.channels.items()},
        "specific_force_error_rms_m_s2": force_error_rms(report),
        "figures": [{"name": f.name, "title": f.title, "stride": stride, "time_s": f.time_s[::stride].tolist(),
                     "panels": [{"title": t, "y_label": y, "series": [{"label": lab, "y": v[::stride].tolist()} for lab, v in lines]}
                                for t, y, lines in f.panels]} for f in figs],
    }  # fmt: skip


def _fmt(v: float | None, scale: float = 1.0, digits: int = 3) -> str:
    return "n/a" if v is None else f"{v * scale:.{digits}g}"


def table_rows(report: Report) -> list[list[str]]:
    """The per-channel table (display units), header first."""
    rows = [["channel", "unit", "aircraft peak", "platform peak", "perceived error RMS", "perceived error max (at s)", "false cues s (episodes)",
             "spurious cues s (episodes)", "motion delay ms (<= 150)"]]  # fmt: skip
    for name, c in report.channels.items():
        if c is None:
            rows.append([name, "m/s^2", *(["n/a"] * 7)])
            continue
        unit, scale = _UNITS_SHOWN[c.unit]
        verdict = "" if c.delay_s is None else (" ok" if c.delay_s <= FAA_DELAY_S else " OVER")
        rows.append([name, unit, _fmt(c.aircraft_peak, scale), _fmt(c.platform_peak, scale), _fmt(c.perceived_error_rms, scale),
                     f"{_fmt(c.perceived_error_max, scale)} ({c.perceived_error_max_at_s:.2f})", f"{c.false_cue_s:.2f} ({c.false_cue_episodes})",
                     f"{c.spurious_cue_s:.2f} ({c.spurious_cue_episodes})", _fmt(c.delay_s, 1e3, 3) + verdict])  # fmt: skip
    return rows


def html_page(report: Report, meta: dict[str, Any], pngs: Sequence[tuple[Figure, bytes]], comparison: tuple[Comparison, dict[str, Any]] | None = None) -> str:
    """One static page (no server, no script): what was flown, the headline, the table (and the
    comparison with a second run when given), the notes and the figures inlined as PNG."""
    e = html.escape
    rows = table_rows(report)
    flown = ", ".join(f"{k} {e(str(v))}" for k, v in meta.items() if v not in (None, "") and k != "log")
    parts = [
        "<!DOCTYPE html>", "<html lang='en'><head><meta charset='utf-8'>", f"<title>Motion fidelity: {e(str(meta.get('log', '')))}</title>",
        "<style>body{font-family:sans-serif;max-width:1000px;margin:2em auto;color:#222}table{border-collapse:collapse;font-size:0.9em}"
        "td,th{border:1px solid #bbb;padding:3px 6px;text-align:right}th{background:#eee}td:first-child{text-align:left}"
        "img{max-width:100%}.note{color:#a40}</style></head><body>",
        f"<h1>Motion fidelity</h1><p><code>{e(str(meta.get('log', '')))}</code><br>{flown}; head at {e(str(list(report.head_m)))} m from the "
        "cockpit centre (forward, left, up)</p>",
        "<h2>In short</h2><ul>" + "".join(f"<li>{e(s)}</li>" for s in headline(report)) + "</ul>",
        "<h2>Per channel</h2>" + html_table(rows),
        "<p>Perceived: through the semicircular-canal and otolith models (Reid &amp; Nahon 1985; Young &amp; Meiry 1968). False cues: both "
        "perceived signals above the threshold with opposite signs; spurious: the platform's above it while the aircraft's is not (specific "
        "force relative to sitting still upright). Motion delay: the platform against its reference (what the washout and the rotation "
        "stage asked of it); limit 150 ms (FAA 14 CFR Part 60, Levels C/D).</p>",
    ]  # fmt: skip
    if comparison is not None:
        cmp, meta_b = comparison
        parts.append(f"<h2>Against {e(cmp.label_b)}</h2><p>{e(cmp.label_a)}: this log; {e(cmp.label_b)}: <code>{e(str(meta_b.get('log', '')))}</code> "
                     "(the same flight)</p>" + html_table(comparison_rows(cmp)))  # fmt: skip
    parts += [f"<p class='note'>{e(n)}</p>" for n in report.notes]
    for c in report.channels.values():
        if c is not None:
            parts.append(f"<p><b>{e(c.name)}</b> delay: {e(c.delay_note)}</p>")
    for fig, png in pngs:
        parts.append(html_image(fig, png))
    parts.append("</body></html>")
    return "\n".join(parts)


REPORT_FILES = ("report.html", "report.json")


def write_report(report: Report, meta: dict[str, Any], out: Path, comparison: tuple[Comparison, dict[str, Any]] | None = None) -> list[Path]:
    """Write report.html, report.json and a PNG per figure in `out` (created; an earlier report's
    files removed first), with the comparison (and the second log's description) when given; the
    paths written."""
    out.mkdir(parents=True, exist_ok=True)
    for name in (*REPORT_FILES, *(f"{f}.png" for f in FIGURE_NAMES)):
        (out / name).unlink(missing_ok=True)
    figs = figures(report)
    pngs = [(f, render_png(f, out / f"{f.name}.png")) for f in figs]
    doc = as_json(report, meta, figs)
    if comparison is not None:
        doc["compare"] = comparison_json(*comparison)
    write_atomic(out / "report.json", (json.dumps(doc, allow_nan=False) + "\n").encode())
    write_atomic(out / "report.html", html_page(report, meta, pngs, comparison).encode())
    return [out / "report.html", out / "report.json", *(out / f"{f.name}.png" for f in figs)]
