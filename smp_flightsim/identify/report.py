"""`launch.py identify --report DIR`: identify.json (every catalogue column: its estimate, 95 %
interval, observable and why not) and report.html, one static page with the fits that show what
the estimates rest on, each also a PNG:

- `commands`: the drive commands u1..u6 the measured motion implies under the identified model
  (Eq. 2, `compare.predictions`) against the log's (both as the triangle kernel around each
  instant averages them, at the identified delay), with the fit per cent;
- `rates`: the AHRS's body rates against the model's (the drive rate, the slip of stage 1 and the
  smoothed random slip of stage 2, through the AHRS's lag), and what is left;
- `noise`: the periodogram of stage 1's residual (averaged over log-spaced bands) against the
  spectrum stage 2 fitted (the random slip and the AHRS's noise).
"""

from __future__ import annotations

import html
import json
import math
from pathlib import Path

import numpy as np

from smp_flightsim.files import write_atomic
from smp_flightsim.identify import estimate as est
from smp_flightsim.identify.compare import CHANNELS, Model, fit_percent, predictions
from smp_flightsim.identify.result import Identified, describe
from smp_flightsim.identify.signals import VELOCITY_WHY
from smp_flightsim.model.params import MechanicalParams
from smp_flightsim.plots import Figure, html_image, html_table, render_png

AXES = ("roll", "pitch", "yaw")
FILES = ("identify.json", "report.html", "commands.png", "rates.png", "noise.png")
UNITS = ("N", "N", "N", "N m", "N m", "N m")


def figures(found: Identified, mech: MechanicalParams = MechanicalParams()) -> tuple[list[Figure], dict[str, float]]:
    """The figures of the first log, and the fit per cent of its commands and rates (neither for
    a rig's log, whose commands set velocities: `result.VELOCITY_WHY`)."""
    sig, kin, noise, dyn = found.signals[0], found.kinematics, found.noise, found.dynamics
    figs, fits = [], {}
    sharp = sig
    if dyn is not None:
        model_of = Model("identified", dyn.theta, dyn.mass, dyn.delay_s, np.array([*kin.slip, kin.flattening, kin.coupling]))
        sharp = model_of.instantaneous(sig)
        y, y_hat = predictions(sharp, model_of, kin.ahrs_delay_s, mech.gravity_m_s2)
        fits = {c: fit_percent(y[:, j], y_hat[:, j]) for j, c in enumerate(CHANNELS)}
        figs.append(Figure("commands", "Drive commands: the log's and the identified model's from the measured motion", sig.t[sig.inner],
                           tuple((f"{c} ({fits[c]:.1f} % fit)", UNITS[j], (("log", y[:, j]), ("model", y_hat[:, j]), ("error", y_hat[:, j] - y[:, j])))
                                 for j, c in enumerate(CHANNELS[:6]))))  # fmt: skip
    model = est.shift(sharp.omega_v + kin.slip_models[0] + noise.ou[0], sig.t, kin.ahrs_delay_s)
    inner = slice(2, len(sig.t) - 2)
    rates = Figure("rates", "AHRS body rates and the model's (drive rate, slip, random slip, AHRS lag)", sig.t[inner],
                   tuple((a, "deg/s", (("AHRS", np.degrees(sig.gyro[inner, i])), ("model", np.degrees(model[inner, i])),
                                       ("error", np.degrees(sig.gyro[inner, i] - model[inner, i])))) for i, a in enumerate(AXES)))  # fmt: skip
    r = kin.residuals[0]
    r = r[np.all(np.isfinite(r), axis=1)]
    n = len(r)
    gram = np.abs(np.fft.rfft(r - r.mean(axis=0), axis=0)[1 : (n - 1) // 2 + 1]) ** 2 / n
    w = 2 * np.pi * np.arange(1, len(gram) + 1) / n
    x = np.array([*(noise.ou_std / est.DEG) ** 2, math.log(noise.ou_tau_s), math.log(noise.rate_noise)])
    spectrum = np.exp(est.log_spectrum(x, w, est.AhrsFilter.of(sig), sig.dt)).T
    edges = np.unique(np.geomspace(1, len(w), 60).astype(int)) - 1
    banded = np.array([gram[a:b].mean(axis=0) for a, b in zip(edges[:-1], edges[1:])])
    f_hz = np.array([w[a:b].mean() for a, b in zip(edges[:-1], edges[1:])]) / (2 * np.pi * sig.dt)
    fitted = np.array([spectrum[a:b].mean(axis=0) for a, b in zip(edges[:-1], edges[1:])])
    scale = np.degrees(1.0) ** 2
    noise_fig = Figure("noise", "Stage 1's residual: its spectrum and the random slip plus AHRS noise fitted", f_hz,
                       tuple((a, "periodogram, (deg/s)^2", (("residual", banded[:, i] * scale), ("fitted", fitted[:, i] * scale))) for i, a in enumerate(AXES)),
                       x_label="frequency (Hz)", loglog=True)  # fmt: skip
    return [*figs, rates, noise_fig], fits


def write_report(found: Identified, paths: list[Path], out: Path) -> list[Path]:
    """identify.json, report.html and the PNGs in `out` (created; an earlier report's files removed first)."""
    out.mkdir(parents=True, exist_ok=True)
    for name in FILES:
        (out / name).unlink(missing_ok=True)
    write_atomic(out / "identify.json", json.dumps(describe(found.estimates, paths), indent=1) + "\n")
    figs, fits = figures(found)
    pngs = [(f, render_png(f, out / f"{f.name}.png")) for f in figs]
    e = html.escape
    rows = [["parameter", "estimate", "95 % interval", "observable"]]
    for c, x in found.estimates.items():
        known = math.isfinite(x.estimate)
        rows.append([c, f"{x.estimate:.4g}" if known else "-", f"[{x.ci_low:.4g}, {x.ci_high:.4g}]" if known else "-", "yes" if x.observable else "no: " + x.why])
    fit = (html_table([["channel", *CHANNELS], ["fit per cent", *(f"{fits[c]:.1f}" for c in CHANNELS)]]) if fits else
           f"<p>None: {e(VELOCITY_WHY)}.</p>")  # fmt: skip
    parts = [
        "<!DOCTYPE html>", "<html lang='en'><head><meta charset='utf-8'><title>Rig identification</title>",
        "<style>body{font-family:sans-serif;max-width:1000px;margin:2em auto;color:#222}table{border-collapse:collapse;font-size:0.9em}"
        "td,th{border:1px solid #bbb;padding:3px 6px;text-align:right}th{background:#eee}td:first-child{text-align:left}img{max-width:100%}</style></head><body>",
        "<h1>Rig identification</h1><p>" + "<br>".join(f"<code>{e(str(p))}</code>" for p in paths) + "</p>",
        "<h2>Parameters</h2><p>Units in the names (the campaign table's); inertia and mass beyond Table I's. Observable: the interval's "
        "half-width within 10 % of the estimate or the parameter's floor (docs/rig.md, Identifying a rig).</p>" + html_table(rows),
        f"<h2>Fit on <code>{e(str(paths[0]))}</code></h2><p>MATLAB's fit per cent, 100 (1 - |y - y_hat| / |y - mean y|), one control "
        "step ahead (the figures below; <code>launch.py identify --compare</code> judges other logs).</p>" + fit,
    ]  # fmt: skip
    parts += [html_image(f, png) for f, png in pngs]
    parts.append("</body></html>")
    write_atomic(out / "report.html", "\n".join(parts).encode())
    return [out / name for name in FILES if (out / name).exists()]

