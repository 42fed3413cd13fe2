"""PNG figures analogous to the paper's Figs. 5-10, drawn from a suite run (matplotlib, Agg).

They show the SO(3) controllers and `dob-smc-printed` (the paper's DOB-SMC as printed); the other
Euler forms are in the tables. Rotation errors are the attitude error about the body axes.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from smp_flightsim.closedloop.metrics import ALL_AXES, axis_errors  # noqa: E402
from smp_flightsim.control.registry import SO3_PAPER_CONTROLLERS  # noqa: E402
from smp_flightsim.paper.report import Results, controller_order  # noqa: E402

_ROT = ("roll", "pitch", "yaw")


def _save(fig: plt.Figure, title: str, path: Path) -> None:
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


_SHOWN = frozenset(SO3_PAPER_CONTROLLERS + ("dob-smc-printed", "dob-smc-no-init"))


def _controllers(results: Results, scenario: str) -> list[str]:
    return sorted({c for s, c in results if s == scenario and c in _SHOWN}, key=controller_order)


def _err(log, axis: str) -> np.ndarray:  # type: ignore[no-untyped-def]
    return axis_errors(log)[:, ALL_AXES.index(axis)]


def _tracking_and_error(results: Results, scenario: str, axes: tuple[str, ...], path: Path, title: str) -> None:
    ctrls = _controllers(results, scenario)
    if not ctrls:
        return
    fig, ax = plt.subplots(2, len(ctrls), figsize=(3.2 * len(ctrls), 5.5), sharex=True, squeeze=False)
    for j, c in enumerate(ctrls):
        log = results[(scenario, c)][1]
        t = log.data["time_s"]
        for a in axes:
            unit = "m" if a in ("x", "y", "z") else "deg"
            ax[0, j].plot(t, log.data[f"ref_{a}_{unit}"], "--", lw=1, label=f"{a} ref (ZYX)")
            ax[0, j].plot(t, log.data[f"{a}_{unit}"], lw=1, label=a)
            ax[1, j].plot(t, _err(log, a), lw=1, label=a)
        ax[0, j].set_title(c)
        ax[1, j].set_xlabel("time (s)")
    ax[0, 0].set_ylabel("pose (m or deg)")
    ax[1, 0].set_ylabel("error (m or deg)")
    ax[0, 0].legend(fontsize=7)
    ax[1, 0].legend(fontsize=7)
    _save(fig, title, path)


def _fig5(results: Results, path: Path) -> None:
    if ("sine-roll", "dob-smc") not in results:
        return
    log = results[("sine-roll", "dob-smc")][1]
    t = log.data["time_s"]
    fig, ax = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True)
    ax[0].plot(t, log.data["ref_roll_deg"], "--", label="reference")
    ax[0].plot(t, log.data["roll_deg"], label="DOB-SMC")
    ax[0].set_ylabel("roll (deg)")
    ax[0].legend()
    for i, a in enumerate(_ROT):
        ax[1].plot(t, np.degrees(log.data[f"dk{i + 4}"]), lw=1, label=f"true Delta_K {a}")
        ax[1].plot(t, np.degrees(log.data[f"dk_hat{i + 4}"]), "--", lw=1, label=f"estimate {a}")
    ax[1].set_ylabel("Delta_K (deg/s)")
    ax[1].set_xlabel("time (s)")
    ax[1].legend(fontsize=7, ncol=3)
    _save(fig, "Fig. 5 analogue: sine-roll tracking and the DOB estimate (rig preset)", path)


def _roll_error_panels(results: Results, scenarios: tuple[str, ...], path: Path, title: str) -> None:
    present = [s for s in scenarios if _controllers(results, s)]
    if not present:
        return
    fig, ax = plt.subplots(1, len(present), figsize=(5.5 * len(present), 4), squeeze=False)
    for j, s in enumerate(present):
        for c in _controllers(results, s):
            log = results[(s, c)][1]
            ax[0, j].plot(log.data["time_s"], _err(log, "roll"), lw=1, label=c)
        ax[0, j].set_title(s)
        ax[0, j].set_xlabel("time (s)")
        ax[0, j].set_ylabel("roll error (deg)")
        ax[0, j].legend(fontsize=7)
    _save(fig, title, path)


def _fig9(results: Results, path: Path) -> None:
    ctrls = _controllers(results, "step-roll")
    if not ctrls:
        return
    eff = [results[("step-roll", c)][0].effort for c in ctrls]
    x = np.arange(len(ctrls))
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.bar(x - 0.2, [e.rotational_transient for e in eff], 0.4, label="transient (< 30 s)")
    ax.bar(x + 0.2, [e.rotational_steady for e in eff], 0.4, label="steady (>= 30 s)")
    ax.set_xticks(x, ctrls)
    ax.set_yscale("log")
    ax.set_ylabel("sum ||u_rot||^2 dt ((N m)^2 s)")
    ax.legend()
    _save(fig, "Fig. 9 analogue: control effort on step-roll", path)


def _fig10(results: Results, path: Path) -> None:
    ctrls = _controllers(results, "circle")
    if not ctrls:
        return
    fig, ax = plt.subplots(2, len(ctrls), figsize=(3.2 * len(ctrls), 6), squeeze=False)
    for j, c in enumerate(ctrls):
        log = results[("circle", c)][1]
        ax[0, j].plot(log.data["ref_x_m"], log.data["ref_y_m"], "--", lw=1, label="reference")
        ax[0, j].plot(log.data["x_m"], log.data["y_m"], lw=1, label="actual")
        ax[0, j].set_aspect("equal")
        ax[0, j].set_title(c)
        for a in _ROT:
            ax[1, j].plot(log.data["time_s"], log.data[f"{a}_deg"], lw=1, label=a)
        ax[1, j].set_xlabel("time (s)")
    ax[0, 0].set_ylabel("y (m)")
    ax[1, 0].set_ylabel("coupled rotation (deg)")
    ax[0, 0].legend(fontsize=7)
    ax[1, 0].legend(fontsize=7)
    _save(fig, "Fig. 10 analogue: circle, position path and coupled rotation", path)


def write_figures(results: Results, out_dir: Path) -> list[Path]:
    """Write fig5.png ... fig10.png into out_dir; returns the paths written."""
    out_dir.mkdir(parents=True, exist_ok=True)
    jobs = [
        ("fig5.png", lambda p: _fig5(results, p)),
        ("fig6.png", lambda p: _roll_error_panels(results, ("robust-kinematic", "robust-dynamic"), p, "Fig. 6 analogue: constant uncertainties injected at 10 s")),
        ("fig7.png", lambda p: _roll_error_panels(results, ("friction", "inertia", "inertia-minus"), p, "Fig. 7 analogue: friction and inertia")),
        ("fig8-step.png", lambda p: _tracking_and_error(results, "step-roll", _ROT, p, "Fig. 8 analogue: 60 deg roll step")),
        ("fig8-sine.png", lambda p: _tracking_and_error(results, "sine-roll", _ROT, p, "Fig. 8 analogue: 30 deg roll sinusoid")),
        ("fig9.png", lambda p: _fig9(results, p)),
        ("fig10.png", lambda p: _fig10(results, p)),
    ]
    written = []
    for name, draw in jobs:
        path = out_dir / name
        draw(path)
        if path.exists():
            written.append(path)
    return written
