"""What the objective motion cueing test writes and prints (the package docstring): the JSON, the
gain/phase tables and the Bode plots."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from smp_flightsim.fidelity.omct.design import ROTATIONS, TRANSLATIONS, _axis, _kind
from smp_flightsim.fidelity.omct.measure import (
    AMPLITUDE_BOUND,
    CROSS,
    DIRECT,
    LINEAR_SHARE_WARN,
    RESOLVED_NOISE_SHARE,
    RESPONSES,
    OmctResult,
    Response,
    amplitude_warning,
    run_name,
    unwrapped_phase_deg,
)


def _signal(kind: str, axis: int) -> str:
    return f"body rate about {'xyz'[axis]}" if kind == "rate" else f"specific force at the pilot along {'xyz'[axis]}"


def _floats(a: np.ndarray) -> list[float]:
    return [float(v) for v in a]


def _finite_or_none(a: np.ndarray) -> list[float | None]:
    return [float(v) if math.isfinite(v) else None for v in a]


def to_json(r: OmctResult) -> dict[str, Any]:
    """The result as JSON: `frequencies_rad_s`, `responses` -> name -> `gain`, `phase_deg` (and
    their units, the expected curve, the raw and noise figures, whether resolved, the response at
    the small amplitude and the amplitude dependence, the aircraft's own for the cross-couplings),
    the inputs' amplitudes, the runs' timing, checks and method."""
    cfg = r.config
    responses: dict[str, Any] = {}
    for name, resp in r.responses.items():
        inp = RESPONSES[name][0]
        d: dict[str, Any] = {"gain": _floats(resp.gain), "phase_deg": _floats(resp.phase_deg), "units": resp.units,
                             "input": f"aircraft {_signal(_kind(inp), _axis(inp))}", "output": f"platform {_signal(*RESPONSES[name][1:])}",
                             "raw_gain": _floats(np.abs(resp.raw)), "raw_phase_deg": _floats(resp.raw_phase_deg),
                             "noise_gain": _floats(resp.noise), "resolved": [bool(v) for v in resp.resolved],
                             "small_amplitude_gain": _floats(np.abs(resp.small)), "small_amplitude_phase_deg": _floats(resp.small_phase_deg),
                             "small_amplitude_noise_gain": _floats(resp.small_noise),
                             "amplitude_dependence": _finite_or_none(resp.dependence),
                             "amplitude_dependence_noise": _finite_or_none(resp.dependence_noise),
                             "amplitude_dependence_resolved": [bool(v) for v in resp.dependence_resolved],
                             "amplitude_dependent": [bool(v) for v in resp.amplitude_dependent]}  # fmt: skip
        d["expected"] = resp.expected_label
        for key, curve in (("expected", resp.expected), ("aircraft", resp.aircraft)):
            if curve is not None:
                d |= {f"{key}_gain": _floats(np.abs(curve)), f"{key}_phase_deg": _floats(unwrapped_phase_deg(curve))}
        responses[name] = d
    inputs: dict[str, Any] = {}
    for name, amp in r.amplitudes.items():
        if name in ROTATIONS:
            inputs[name] = {"angle_amplitude_rad": _floats(amp), "rate_amplitude_rad_s": _floats(amp * r.frequencies_rad_s)}
        else:
            inputs[name] = {"specific_force_amplitude_m_s2": _floats(amp)}
    keys = list(r.measurements[0].shares_run)
    at_run = {k: max(r.measurements, key=lambda m: m.shares_run[k]) for k in keys}
    worst_window = {k: max(m.shares_window[k] for m in r.measurements) for k in keys}
    return {
        "test": "objective motion cueing test (ICAO Doc 9625; Hosman & Advani 2016): frequency response of washout, rotation stage, controller and plant",
        "frequencies_rad_s": _floats(r.frequencies_rad_s),
        "responses": responses,
        "controller": cfg.controller, "uncertainty": cfg.uncertainty, "seed": cfg.seed, "cueing": cfg.cueing.as_dict(),
        "control_rate_hz": cfg.control_rate_hz, "plant_rate_hz": cfg.plant_rate_hz,
        "washout": {"scale": list(cfg.washout.scale), "omega_n_rad_s": cfg.washout.omega_n_rad_s, "zeta": cfg.washout.zeta,
                    "omega_b_rad_s": cfg.washout.omega_b_rad_s},
        "axes": "cockpit body axes x forward, y left, z up; the pilot's head at the cockpit centre",
        "inputs": inputs,
        "amplitude_rule": {"translation_limit_share": cfg.limit_share, "rotation_share": cfg.rotation_share,
                           "max_angle_rad": cfg.max_angle_rad, "rotation_allowance_rad_s": list(r.allowance.rate_rad_s),
                           "rotation_allowance_rad_s2": list(r.allowance.accel_rad_s2),
                           "bound_covers": "the designed steady state, i.e. the measurement window (checks.limit_share_max_measured); "
                           "the start transient before it is not bounded (checks.limit_share_max_run)"},
        "amplitude_dependence": {"small_fraction": cfg.small_fraction, "bound": AMPLITUDE_BOUND,
                                 "flagged": [[n, w] for n, w in r.amplitude_dependent], "warning": amplitude_warning(r)},
        "runs": {"settle_s": [p.settle_s for p in r.plans], "measure_s": [p.measure_s for p in r.plans],
                 "periods": [p.periods for p in r.plans], "count": len(r.measurements)},
        "checks": {"limit_steps": sum(m.limit_steps for m in r.measurements),
                   "cue_gap_max_rad": max(m.cue_gap_max_rad for m in r.measurements),
                   "limit_share_max_measured": worst_window,
                   "limit_share_max_run": {k: m.shares_run[k] for k, m in at_run.items()},
                   "limit_share_max_run_in": {k: run_name(m) for k, m in at_run.items()},
                   "warnings": list(r.warnings), "exit_1_when": "a warning: a limit flag on any control step of any run, a cue gap, "
                   f"or a translational limit used beyond {LINEAR_SHARE_WARN:.0%} in a measurement window"},
        "method": {"gain_phase": "Fourier coefficient at w over whole periods after the settle, H = (Y - Y_null) / U with Y_null the "
                   "null run's (same seed, aircraft still); raw_* without that", "noise_gain": "the difference signal's amplitude at "
                   "the neighbouring whole-window frequencies w (M +/- 1, 2) / M, per unit input", "resolved": f"noise_gain <= "
                   f"{RESOLVED_NOISE_SHARE} gain", "acceleration": "the platform's inertial part of the specific force divided by "
                   "sinc(w dt) (head_motion's central differences)", "amplitude_dependence": "|H / H_small - 1|, H_small the same "
                   f"at small_fraction of the amplitude; its noise the two relative noise estimates in quadrature times |H / H_small|; "
                   f"with the gain resolved at both amplitudes: amplitude_dependent where it minus 3 noise estimates > {AMPLITUDE_BOUND}, "
                   f"resolved where so or where it plus 3 noise estimates <= {AMPLITUDE_BOUND}"},
    }  # fmt: skip


def _cell(v: float, ok: bool = True) -> str:
    """A gain to four digits, `*` when not resolved."""
    return f"{v:#.4g}" + ("" if ok else "*")


def _deg(v: float) -> str:
    return f"{round(v, 1) + 0.0:.1f}"  # + 0.0: no "-0.0"


def _dependence_cells(resp: Response) -> list[str]:
    """The amplitude dependence in %, `!` where flagged, `*` where the noise leaves its side of the bound open."""
    return [f"{100.0 * d:.1f}" + ("!" if bad else "" if ok else "*") if math.isfinite(d) else "-"
            for d, ok, bad in zip(resp.dependence, resp.dependence_resolved, resp.amplitude_dependent)]  # fmt: skip


def render_tables(r: OmctResult) -> str:
    """Markdown tables: the direct responses, the cross-couplings beside the aircraft's own, each
    with its amplitude dependence, the inputs' amplitudes and the designed translational response;
    `*` marks a figure not resolved from the platform's noise, `!` an amplitude dependence beyond
    `AMPLITUDE_BOUND`."""
    freqs = r.frequencies_rad_s
    lines: list[str] = []

    def table(title: str, headers: list[str], columns: list[list[str]]) -> None:
        lines.extend(["", title, "", "| " + " | ".join(headers) + " |", "|" + "---:|" * len(headers)])
        for k in range(len(freqs)):
            lines.append("| " + " | ".join([f"{freqs[k]:.3f}"] + [c[k] for c in columns]) + " |")

    cols: list[list[str]] = []
    for n in DIRECT:
        resp = r.responses[n]
        cols += [
            [_cell(g, ok) for g, ok in zip(resp.gain, resp.resolved)],
            [_deg(p) for p in resp.phase_deg],
            _dependence_cells(resp),
        ]
    table("Direct responses (rotation: rate in -> platform rate, 1:1 ideal; translation: specific force in -> platform specific "
          "force at the head, gain (m/s^2)/(m/s^2)); amp dep: |H / H_small - 1| in %",
          ["w rad/s"] + [f"{n} {h}" for n in DIRECT for h in ("gain", "phase deg", "amp dep %")], cols)  # fmt: skip
    cols = []
    for n in CROSS:
        resp = r.responses[n]
        assert resp.aircraft is not None
        cols += [[_cell(g, ok) for g, ok in zip(resp.gain, resp.resolved)], [_deg(p) for p in resp.phase_deg], _dependence_cells(resp),
                 [_cell(g) for g in np.abs(resp.aircraft)], [_deg(p) for p in unwrapped_phase_deg(resp.aircraft)]]  # fmt: skip
    table("Cross-couplings (gain in (m/s^2)/(rad/s) for rotation in, (rad/s)/(m/s^2) for translation in), beside the aircraft's own; "
          "amp dep: |H / H_small - 1| in %",
          ["w rad/s"] + [f"{n} {h}" for n in CROSS for h in ("gain", "phase deg", "amp dep %", "aircraft gain", "aircraft phase deg")], cols)  # fmt: skip
    cols, heads = [], []
    for n, amp in r.amplitudes.items():
        if n in ROTATIONS:
            heads += [f"{n} deg", f"{n} deg/s"]
            cols += [[f"{math.degrees(a):.3g}" for a in amp], [f"{math.degrees(a * w):.3g}" for a, w in zip(amp, freqs)]]
        else:
            heads.append(f"{n} m/s^2")
            cols.append([f"{a:.3g}" for a in amp])
    for n in TRANSLATIONS:
        e = r.responses[n].expected
        assert e is not None
        heads += [f"{n} design gain", f"{n} design phase deg"]
        cols += [[_cell(g) for g in np.abs(e)], [_deg(p) for p in unwrapped_phase_deg(e)]]
    table("Input amplitudes (rotation: angle and rate; translation: specific force) and the washout's designed response",
          ["w rad/s"] + heads, cols)  # fmt: skip
    lines.append("")
    lines.append(f"* gain: the platform's noise at that frequency (estimated beside it, null run removed) is above {RESOLVED_NOISE_SHARE:.0%} "
                 f"of the gain: an estimate, not resolved; amp dep: within three noise estimates of {AMPLITUDE_BOUND:.0%}, which side "
                 "is not known")  # fmt: skip
    lines.append(f"! the response at {r.config.small_fraction:g} of the amplitude differs from it by more than {AMPLITUDE_BOUND:.0%} and "
                 "three noise estimates: amplitude-dependent, the platform is not linear there")  # fmt: skip
    return "\n".join(lines[1:])


COMPARED = (*DIRECT, "pitch->surge", "roll->sway")  # beside one to one (the rotations' cross-couplings are tilt coordination's)


def render_comparison(r: OmctResult, baseline: OmctResult) -> str:
    """A markdown table per response: the gain and phase of r's cueing beside the baseline's (one to one)."""
    freqs, mode, base = r.frequencies_rad_s, r.config.cueing.mode, baseline.config.cueing.mode
    lines = ["", f"{mode} beside {base}: gain, phase (deg)", "",
             "| w (rad/s) | " + " | ".join(f"{n} {mode} | {n} {base}" for n in COMPARED) + " |", "|" + "---:|" * (1 + 2 * len(COMPARED))]
    for k in range(len(freqs)):
        cells = [f"{_cell(r.responses[n].gain[k])}, {_deg(r.responses[n].phase_deg[k])} | {_cell(baseline.responses[n].gain[k])}, "
                 f"{_deg(baseline.responses[n].phase_deg[k])}" for n in COMPARED]
        lines.append(f"| {freqs[k]:.3f} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def write_bode(r: OmctResult, out_dir: Path, baseline: OmctResult | None = None) -> list[Path]:
    """omct-direct.png (the direct responses with the ideal and designed curves) and omct-cross.png
    (the cross-couplings with the aircraft's own) in out_dir (matplotlib, Agg); hollow markers:
    not resolved from the noise; crosses: the response at the small amplitude; grey, the
    `baseline`'s (one to one) when given."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    freqs = r.frequencies_rad_s
    dense = np.logspace(np.log10(freqs[0]) - 0.1, np.log10(freqs[-1]) + 0.1, 200)
    paths = []
    for fname, names, title in (
        ("omct-direct.png", DIRECT, "OMCT direct responses"),
        ("omct-cross.png", CROSS, "OMCT cross-couplings"),
    ):
        fig = Figure(figsize=(3.2 * len(names), 6.0))
        axes = fig.subplots(2, len(names), squeeze=False, sharex=True)
        for j, n in enumerate(names):
            resp = r.responses[n]
            ga, pa = axes[0, j], axes[1, j]
            if n in TRANSLATIONS:
                e = np.asarray(r.config.washout.designed_response(RESPONSES[n][2], dense))
                ga.plot(dense, np.abs(e), "k--", lw=1, label="washout design")
                pa.plot(dense, unwrapped_phase_deg(e), "k--", lw=1)
            elif resp.expected is not None:
                ga.plot(freqs, np.abs(resp.expected), "k--", lw=1, label=resp.expected_label)
                pa.plot(freqs, unwrapped_phase_deg(resp.expected), "k--", lw=1)
            ok = resp.resolved
            small = f"at {r.config.small_fraction:g} of the amplitude"
            ga.plot(freqs, np.abs(resp.small), "x", color="tab:orange", ms=5, label=small)
            pa.plot(freqs, resp.small_phase_deg, "x", color="tab:orange", ms=5)
            if baseline is not None:
                ga.plot(freqs, baseline.responses[n].gain, "s-", color="0.55", ms=3, lw=1, label=baseline.config.cueing.mode)
                pa.plot(freqs, baseline.responses[n].phase_deg, "s-", color="0.55", ms=3, lw=1)
            ga.plot(freqs, resp.gain, "-", color="tab:blue", lw=1)
            pa.plot(freqs, resp.phase_deg, "-", color="tab:blue", lw=1)
            for ax, y in ((ga, resp.gain), (pa, resp.phase_deg)):
                ax.plot(freqs[ok], y[ok], "o", color="tab:blue", label="measured")
                if (~ok).any():
                    ax.plot(freqs[~ok], y[~ok], "o", mfc="none", color="tab:blue", label="not resolved from noise")
            ga.set_xscale("log")
            ga.set_yscale("linear" if n in ROTATIONS else "log")
            ga.set_title(f"{n}  {resp.units}", fontsize=9)
            pa.set_xlabel("w (rad/s)")
            ga.grid(True, which="both", alpha=0.3)
            pa.grid(True, which="both", alpha=0.3)
            ga.legend(fontsize=7)
        axes[0, 0].set_ylabel("gain")
        axes[1, 0].set_ylabel("phase (deg)")
        fig.suptitle(f"{title}: {r.config.controller}, uncertainty {r.config.uncertainty}, seed {r.config.seed}, cueing {r.config.cueing.mode}")
        fig.tight_layout()
        path = out_dir / fname
        fig.savefig(path, dpi=110)
        paths.append(path)
    return paths
