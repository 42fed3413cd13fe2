"""What `identify` makes of its estimates: every catalogue column's `Estimate` (`identify.json`)
and the rig description file of the observable ones (`model.rig`)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from smp_flightsim.identify import estimate as est
from smp_flightsim.identify.signals import AHRS_WHY, VELOCITY_WHY, IdentifyError, Signals, check_excited, read_signals
from smp_flightsim.model.params import MechanicalParams
from smp_flightsim.model.rig import COLUMNS, PARAMETER_OF, Rig, apply_values, catalogued, dumps
from smp_flightsim.model.uncertainty import Uncertainty

AXES = ("roll", "pitch", "yaw")
DYNAMIC = ("friction_n_m_roll", "friction_n_m_pitch", "friction_n_m_yaw", "inertia_axial_kg_m2", "inertia_transverse_kg_m2", "mass_kg",
           "com_offset_mm_x", "com_offset_mm_y", "com_offset_mm_z", "control_delay_ms")  # fmt: skip
BIAS_WHY = ("the per-run bias is one draw per log, so its spread (the catalogue's parameter) needs many runs; "
            "within a run it is not told apart from the random slip's mean")  # fmt: skip


@dataclass(frozen=True)
class Identified:
    """Everything `identify` found: every catalogue column's estimate and the stages' results (for the report's fits)."""

    estimates: dict[str, est.Estimate]
    signals: list[Signals]  # as read (the drive rate not yet made instantaneous)
    kinematics: est.Kinematics
    noise: est.Noise
    dynamics: est.Dynamics | None  # None for a rig's logs (`VELOCITY_WHY`)


def identify_logs(paths: list[Path], mech: MechanicalParams = MechanicalParams()) -> Identified:
    """The rig from the logs (module docstring of `estimate`); IdentifyError (one line) when they cannot identify."""
    if not paths:
        raise IdentifyError("identify needs at least one run log")
    sigs = raw = [read_signals(p, mech) for p in paths]
    rates = {s.dt for s in sigs}
    if len(rates) > 1:
        raise IdentifyError(f"the logs have different control rates ({', '.join(f'{1 / r:g}' for r in sorted(rates))} Hz)")
    if len({s.forces for s in sigs}) > 1:
        raise IdentifyError("the logs mix the simulated plant's and a rig's: identify them apart (a rig's commands set velocities, not forces)")
    for s in sigs:
        check_excited(s)
    kin = est.kinematics(sigs)
    noise = est.noise(sigs, kin)
    kin = est.kinematics(sigs, noise.whitening)
    noise = est.noise(sigs, kin)
    if not sigs[0].forces:
        # Eq. (2) does not hold for u: the kinematics and the noise only, on the drive rate made
        # instantaneous with the nominal model the set-points integrate (hardware/setpoints.py)
        sigs = est.sharpened(sigs, mech.inertia_axial_kg_m2, mech.inertia_transverse_kg_m2, 0.0)
        kin = est.kinematics(sigs, noise.whitening)
        noise = est.noise(sigs, kin)
        return Identified(_columns(kin, noise, None, mech, all(x.ahrs_known for x in sigs)), raw, kin, noise, None)
    dyn = est.dynamics(sigs, kin, noise, mech)
    # once more on the drive rate at the instants, which needs the inertia and delay just found
    sigs = est.sharpened(sigs, float(dyn.theta[0]), float(dyn.theta[1]), dyn.delay_s)
    kin = est.kinematics(sigs, noise.whitening)
    noise = est.noise(sigs, kin)
    dyn = est.dynamics(sigs, kin, noise, mech)
    return Identified(_columns(kin, noise, dyn, mech, all(x.ahrs_known for x in sigs)), raw, kin, noise, dyn)


def identify(paths: list[Path], mech: MechanicalParams = MechanicalParams()) -> tuple[dict[str, est.Estimate], list[Signals]]:
    """Every catalogue column's estimate from the logs, and the logs' signals (`identify_logs`)."""
    found = identify_logs(paths, mech)
    return found.estimates, found.signals


def _columns(kin: est.Kinematics, noise: est.Noise, dyn: est.Dynamics | None, mech: MechanicalParams, ahrs_known: bool = True) -> dict[str, est.Estimate]:
    out: dict[str, est.Estimate] = {}
    kin_half = est.Z95 * np.sqrt(np.diag(kin.cov))
    for i in range(3):
        out[f"wheel_slip_{i + 1}"] = est.judged(f"wheel_slip_{i + 1}", float(kin.slip[i]), float(kin_half[i]))
    out["sphere_flattening"] = est.judged("sphere_flattening", kin.flattening, float(kin_half[3]))
    out["coupling_error"] = est.judged("coupling_error", kin.coupling, float(kin_half[4]))
    for i, a in enumerate(AXES):
        ci = np.degrees(noise.ou_std_ci[i])
        out[f"random_slip_deg_s_{a}"] = est.judged(f"random_slip_deg_s_{a}", math.degrees(noise.ou_std[i]), 0.0, interval=(ci[0], ci[1]))
    out["random_slip_correlation_s"] = est.judged("random_slip_correlation_s", noise.ou_tau_s, noise.ou_tau_half)
    if dyn is None:
        out |= {c: est.unobservable(VELOCITY_WHY) for c in DYNAMIC}
    else:
        out |= _dynamic_columns(dyn, mech)
    if ahrs_known:
        out["imu_angle_noise_deg"] = est.judged("imu_angle_noise_deg", math.degrees(noise.angle_noise), math.degrees(noise.angle_noise_half))
        out["imu_rate_noise_deg_s"] = est.judged("imu_rate_noise_deg_s", math.degrees(noise.rate_noise), math.degrees(noise.rate_noise_half))
    else:
        out["imu_angle_noise_deg"] = out["imu_rate_noise_deg_s"] = est.unobservable(AHRS_WHY)
    out["imu_angle_bias_deg"] = est.unobservable(BIAS_WHY)
    out["imu_rate_bias_deg_s"] = est.unobservable(BIAS_WHY)
    return {c: out[c] for c in COLUMNS}


def _dynamic_columns(dyn: est.Dynamics, mech: MechanicalParams) -> dict[str, est.Estimate]:
    """Stage 3's columns (`DYNAMIC`)."""
    out: dict[str, est.Estimate] = {}
    half = est.Z95 * np.sqrt(np.diag(dyn.cov))
    for i, a in enumerate(AXES):
        out[f"friction_n_m_{a}"] = est.judged(f"friction_n_m_{a}", float(dyn.theta[5 + i]), float(half[5 + i]))
    out["inertia_axial_kg_m2"] = est.judged("inertia_axial_kg_m2", float(dyn.theta[0]) - mech.inertia_axial_kg_m2, float(half[0]))
    out["inertia_transverse_kg_m2"] = est.judged("inertia_transverse_kg_m2", float(dyn.theta[1]) - mech.inertia_transverse_kg_m2, float(half[1]))
    out["mass_kg"] = est.judged("mass_kg", dyn.mass - mech.mass_kg, dyn.mass_half)
    for i, a in enumerate("xyz"):
        out[f"com_offset_mm_{a}"] = est.judged(f"com_offset_mm_{a}", 1e3 * float(dyn.theta[2 + i]) / dyn.mass, 1e3 * float(half[2 + i]) / dyn.mass)
    at_edge = dyn.delay_s >= est.MAX_DELAY_S
    out["control_delay_ms"] = est.judged("control_delay_ms", 1e3 * dyn.delay_s, 1e3 * max(dyn.delay_s - dyn.delay_low_s, dyn.delay_high_s - dyn.delay_s),
                                          "the delay lies at the searched range's end (100 ms)" if at_edge else "")  # fmt: skip
    return out


def describe(estimates: dict[str, est.Estimate], paths: list[Path]) -> dict[str, object]:
    """identify.json: {"parameters": {column: {estimate, ci_low, ci_high, observable[, why]}}, "logs": [...]}."""
    def clean(d: dict[str, object]) -> dict[str, object]:
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in d.items()}

    return {"parameters": {c: clean(e.describe()) for c, e in estimates.items()}, "logs": [str(p) for p in paths],
            "units": {c: PARAMETER_OF[c].doc for c in estimates}}  # fmt: skip


def identified_rig(estimates: dict[str, est.Estimate], name: str) -> tuple[Rig, dict[str, str]]:
    """The rig description of the observable estimates (a vector parameter needs all its entries;
    the others are left out, so the file keeps the sensors' defaults and no such component), and
    a comment per column for the file."""
    values: dict[str, float] = {}
    for c, e in estimates.items():
        p = PARAMETER_OF[c]
        if all(estimates[col].observable for col in p.columns):
            values[c] = float(min(max(e.estimate, p.low), p.high))
    def build() -> Rig:
        unc, sensors = apply_values(values, Uncertainty((), name))
        return Rig(name, Uncertainty(unc.components, name), sensors, "identified by launch.py identify")

    identified = set(values)
    # a column whose component the identified ones bring in needs a value: its estimate, said so
    needed = [c for c in catalogued(build())[0] if c not in identified and PARAMETER_OF[c].target != "sensors"]
    values |= {c: float(min(max(estimates[c].estimate, PARAMETER_OF[c].low), PARAMETER_OF[c].high)) for c in needed if math.isfinite(estimates[c].estimate)}
    rig = build()
    written = catalogued(rig)[0]
    notes: dict[str, str] = {}
    for c, e in estimates.items():
        p = PARAMETER_OF[c]
        interval = f"95 % interval [{e.ci_low:.4g}, {e.ci_high:.4g}]" + ("" if p.low <= e.estimate <= p.high else f" (clipped to the range [{p.low:g}, {p.high:g}])")
        if c in identified:
            notes[c] = interval
            continue
        why = next(estimates[col].why for col in p.columns if not estimates[col].observable)
        if p.target == "sensors":
            notes[c] = f"not identified (the sensors' default is kept): {why}"
        elif c in values:
            notes[c] = f"not identified, its estimate written as its component needs one ({interval}): {why}"
        elif c in written:
            notes[c] = f"not identified (its component's default, {written[c]:g}, stands: the component's other parameters are identified): {why}"
        else:
            notes[c] = f"not identified: {why}"
    return rig, notes


def rig_text(estimates: dict[str, est.Estimate], name: str, paths: list[Path]) -> str:
    rig, notes = identified_rig(estimates, name)
    header = f"rig description {name!r}, identified from {', '.join(str(p) for p in paths)}\nunits as in the names; inertia and mass beyond Table I's"
    return dumps(rig, notes, header)
