"""Flying a maneuver end to end: JSBSim -> washout -> controller -> plant -> run log.

The flight trajectory (JSBSim's rate) is resampled onto the control grid (the attitude by
spherical linear interpolation between samples, scipy's `Slerp`; the body rates, their
derivatives and the specific force linearly) and run through the cueing chain for the SMP
(`cueing.chain`, `platform.platform_chain`: the washout, then the attitude made feasible at the
stage positions the translation puts it in), and the resulting reference pose, twist and twist
rate drive the closed loop. The platform starts on the reference (pose and rate).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from aircraft.ground import Impact
from aircraft.jsbsim_source import jsbsim_trajectory
from aircraft.maneuver import Maneuver
from aircraft.modes import ModeFit, fit_mode
from aircraft.trajectory import FlightTrajectory, continuous
from cueing.chain import CUE_QUAT, CUE_RATE, CUE_TILT, ChainResult, Cueing
from cueing.cue_gap import CueGapSummary, cue_gap_summary
from cueing.perceptual import SOLVED, Plan
from cueing.rotation import FeasibilityParams, RotationResult
from cueing.washout import CueSeries, WashoutParams, WashoutResult
from smp_flightsim.closedloop.logged import simulate_logged
from smp_flightsim.closedloop.loop import SimConfig, control_period, control_times, simulate
from smp_flightsim.closedloop.platform import platform_chain, platform_limits
from smp_flightsim.closedloop.summary import run_summary
from smp_flightsim.control.interface import Controller
from smp_flightsim.geometry.attitude import EULER_MARGIN_RAD, nearest_vertical
from smp_flightsim.model.params import MechanicalParams
from smp_flightsim.model.plant import InitialState, PlantParams, SimulatedPlant, neutral_pose
from smp_flightsim.model.sensors import SensorParams
from smp_flightsim.model.uncertainty import Uncertainty, preset
from smp_flightsim.pool import parallel_map
from smp_flightsim.runlog import RunLog


def _lin(t_s: np.ndarray, t: np.ndarray, a: np.ndarray) -> np.ndarray:
    return np.column_stack([np.interp(t_s, t, a[:, i]) for i in range(a.shape[1])])


def slerp(t_s: np.ndarray, t: np.ndarray, quat: np.ndarray) -> np.ndarray:
    """Unit quaternions (n, 4) at t_s between the samples quat (m, 4) at t (held outside them),
    sign-continuous."""
    clamped = np.clip(t_s, t[0], t[-1])
    if len(t) == 1:
        return np.tile(quat[0], (len(t_s), 1))
    return continuous(Slerp(t, Rotation.from_quat(quat, scalar_first=True))(clamped).as_quat(scalar_first=True))


@dataclass(frozen=True)
class CueReport:
    """The rotation stage's output over a flight and its cue-gap figures."""

    result: RotationResult
    gap: CueGapSummary
    params: FeasibilityParams
    plan: Plan | None = None  # the perceptual optimiser's, when it chose the attitude


@dataclass(frozen=True)
class TabulatedReference:
    """The reference on a time grid (pose (n, 7) with translation about neutral, twist and its
    derivative (n, 6)), as the loop's `ReferenceTrajectory`; other grids interpolate (`slerp`).
    `cue` (n, `cueing.chain.CUE_WIDTH`), when the reference comes from an aircraft: its attitude
    and body rates after the frame change and the cue gap (`reference.CuedTrajectory`);
    `rotation`, the rotation stage's output and its cue-gap figures when computed here."""

    time_s: np.ndarray
    pose: np.ndarray
    rate: np.ndarray
    accel: np.ndarray
    cue: np.ndarray | None = None
    rotation: CueReport | None = None

    def _same_grid(self, t_s: np.ndarray) -> bool:
        return len(t_s) == len(self.time_s) and np.allclose(t_s, self.time_s, rtol=0, atol=1e-9)

    def offsets(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if self._same_grid(t_s):
            return self.pose, self.rate, self.accel
        pose = np.hstack([_lin(t_s, self.time_s, self.pose[:, 0:3]), slerp(t_s, self.time_s, self.pose[:, 3:7])])
        return pose, _lin(t_s, self.time_s, self.rate), _lin(t_s, self.time_s, self.accel)

    def cue_at(self, t_s: np.ndarray) -> np.ndarray | None:
        if self.cue is None or self._same_grid(t_s):
            return self.cue
        return np.hstack([slerp(t_s, self.time_s, self.cue[:, CUE_QUAT]), _lin(t_s, self.time_s, self.cue[:, CUE_QUAT.stop :])])


def cue_series(tr: FlightTrajectory, t_s: np.ndarray) -> CueSeries:
    """The trajectory resampled at t_s (attitude by `slerp`, the rest linearly; held outside it)."""
    r = Rotation.from_quat(slerp(t_s, tr.time_s, tr.quaternion_wxyz), scalar_first=True).as_matrix()
    g = np.interp(t_s, tr.time_s, tr.gravity_m_s2)
    return CueSeries(r, _lin(t_s, tr.time_s, tr.specific_force_body_m_s2), g, _lin(t_s, tr.time_s, tr.body_rates_rad_s),
                     _lin(t_s, tr.time_s, tr.body_accel_rad_s2))  # fmt: skip


# The flights `paper` and `regress` judge every controller on.
SUITE_FLIGHTS = ("phugoid", "dutch-roll", "loop")


@dataclass(frozen=True)
class FlightSpec:
    maneuver: Maneuver
    washout: WashoutParams = field(default_factory=WashoutParams)
    uncertainty: Uncertainty = field(default_factory=lambda: preset("rig"))
    control_rate_hz: float = 50.0
    plant_rate_hz: float = 1000.0
    seed: int = 0
    cueing: Cueing = field(default_factory=Cueing)
    sensors: SensorParams = field(default_factory=SensorParams)

    def plant(self) -> PlantParams:
        """The simulated plant this flight flies on."""
        return PlantParams(uncertainty=self.uncertainty, sensors=self.sensors, plant_rate_hz=self.plant_rate_hz)

    def config(self, duration_s: float | None = None) -> SimConfig:
        """The closed loop's length (the maneuver's, or `duration_s`: a flight cut at an impact), rate and seed."""
        return SimConfig(self.maneuver.duration_s if duration_s is None else duration_s, self.control_rate_hz, self.seed)


@dataclass(frozen=True)
class FlightRun:
    trajectory: FlightTrajectory
    mode: ModeFit | None
    mode_error: str | None
    washout: WashoutResult
    reference: TabulatedReference
    log: RunLog


def feasible_reference(t: np.ndarray, pose: np.ndarray, rate: np.ndarray, accel: np.ndarray, mech: MechanicalParams = MechanicalParams(),
                       feasibility: FeasibilityParams = FeasibilityParams(), specific_force: np.ndarray | None = None) -> TabulatedReference:  # fmt: skip
    """The platform reference from a washout's output on the uniform grid t (pose (n, 7) with
    translation about neutral and the aircraft's attitude one to one, twist and its derivative
    (n, 6)): the chain's rotation stage on it (`cueing.chain.CueChain.make_feasible`), the
    aircraft's specific force (n, 3) in the platform's body axes kept beside it (NaN when not given)."""
    dt = float(t[1] - t[0]) if len(t) > 1 else 0.02
    return _tabulated(t, platform_chain(WashoutParams(), dt, feasibility, mech).make_feasible(pose, rate, accel, specific_force), feasibility)


def reference_from_trajectory(tr: FlightTrajectory, params: WashoutParams, duration_s: float, control_rate_hz: float = 50.0,
                              plant_rate_hz: float = 1000.0, cueing: Cueing = Cueing()) -> tuple[WashoutResult, TabulatedReference]:  # fmt: skip
    """A flight trajectory on the control grid through the cueing chain (`cueing.chain`, the
    attitude cued by `cueing`): the washout's output and the platform reference, with the
    aircraft's specific force unless the trajectory's was made up (`meta["specific_force_assumed"]`:
    not logged). ValueError when a tilting mode needs the specific force the trajectory lacks."""
    dt = control_period(plant_rate_hz, control_rate_hz)
    t = control_times(duration_s, dt)
    res = platform_chain(params, dt, cueing=cueing).run(cue_series(tr, t), specific_force_known=not tr.meta.get("specific_force_assumed"))
    assert res.washout is not None
    return res.washout, _tabulated(t, res, FeasibilityParams())


def _tabulated(t: np.ndarray, res: ChainResult, feasibility: FeasibilityParams) -> TabulatedReference:
    """The chain's output on the grid t as the loop's reference, with the cue-gap figures (of the
    rotation stage against what it was asked: the mode's attitude)."""
    gap = cue_gap_summary(t, res.rotation, res.asked_quat, res.asked_rate, res.capability, feasibility)
    return TabulatedReference(t, res.pose, res.rate, res.accel, res.cue, CueReport(res.rotation, gap, feasibility, res.plan))


AXES = ("roll", "pitch", "yaw")


def cue_report(ref: TabulatedReference) -> dict[str, Any]:
    """What the rotation stage did, for the summary: the cue gap (`cueing.cue_gap.CueGapSummary`)
    and per body axis the aircraft's peak rate (deg/s), when, and the platform's capability about
    that axis then and its least over the run (deg/s, the full wheel limits)."""
    if ref.rotation is None or ref.cue is None:
        return {}
    rates = np.degrees(np.abs(ref.cue[:, CUE_RATE]))
    cap = np.degrees(ref.rotation.result.axis_capability_rad_s)
    peaks = rates.argmax(axis=0)
    p = ref.rotation.params
    demand = ref.rotation.result.demand
    tilt = np.degrees(ref.cue[:, CUE_TILT])
    plan = ref.rotation.plan
    return {
        "cue_gap": ref.rotation.gap.as_dict(),
        "tilt": {"max_deg": float(tilt.max()), "mean_deg": float(tilt.mean())},
        "optimiser": None if plan is None else {"passes": plan.passes, "converged": plan.converged, "objective": plan.objective,
                                                "last_step_rad": plan.last_step_rad, "status": plan.status, "solve_s": plan.solve_s,
                                                "knots": len(plan.knot_s)},
        "drive_demand": {"rate_share_max": float(demand[:, 0].max()), "accel_share_max": float(demand[:, 1].max()),
                         "rate_share_allowed": 1.0 - p.rate_margin, "accel_share_allowed": 1.0 - p.accel_margin},
        "aircraft_rates": {a: {"peak_deg_s": float(rates[k, i]), "at_s": float(ref.time_s[k]), "platform_deg_s": float(cap[k, i]),
                               "platform_least_deg_s": float(cap[:, i].min())} for i, (a, k) in enumerate(zip(AXES, peaks))},
    }  # fmt: skip


def optimiser_warning(summary: dict[str, Any]) -> str | None:
    """The one-line warning when the perceptual optimiser did not converge (it stopped at its pass
    limit, or its solver failed: the tilt is the best it had); None otherwise."""
    opt = summary.get("optimiser")
    if not opt or opt["converged"]:
        return None
    why = f"its solver failed on pass {opt['passes']} ({opt['status']})" if opt["status"] not in SOLVED else f"it stopped at its {opt['passes']}-pass limit"
    return f"the perceptual optimiser did not converge ({why}): the platform was given the best tilt it had"


def cue_warning(report: dict[str, Any]) -> str | None:
    """The one-line warning when the cue gap exceeded 1 deg; None otherwise."""
    gap = report.get("cue_gap")
    if not gap or gap["max_deg"] <= 1.0:
        return None
    fast = [f"{a} {r['peak_deg_s']:.0f} deg/s against {r['platform_deg_s']:.0f}" for a, r in report["aircraft_rates"].items()
            if r["peak_deg_s"] > r["platform_deg_s"]]  # fmt: skip
    need = report["drive_demand"]
    why = ", ".join(fast) if fast else (f"{need['rate_share_max']:.0%} of the wheel-rate limit with the translation's share"
                                        if need["rate_share_max"] > need["rate_share_allowed"] else
                                        f"{need['accel_share_max']:.0%} of the wheel acceleration limit")  # fmt: skip
    return (f"the aircraft outran the platform ({why}; the reference may use {need['rate_share_allowed']:.0%} and "
            f"{need['accel_share_allowed']:.0%}): the platform followed a feasible attitude, the cue gap was above 1 deg for "
            f"{gap['above_1deg_s']:.2f} s, at most {gap['max_deg']:.1f} deg")  # fmt: skip


def cueing_line(mode: str, summary: dict[str, Any]) -> str | None:
    """What a tilting mode did, in one line (None one to one)."""
    if mode == "one-to-one" or "tilt" not in summary:
        return None
    tilt, opt = summary["tilt"], summary.get("optimiser")
    line = f"cueing {mode}: the cockpit up to {tilt['max_deg']:.1f} deg off the aircraft's attitude (mean {tilt['mean_deg']:.1f})"
    if opt is not None:
        line += (f"; optimiser {opt['passes']} passes over {opt['knots']} knots, {opt['solve_s']:.2f} s in the solver, "
                 + ("converged" if opt["converged"] else f"NOT converged (the solver failed on pass {opt['passes']}: {opt['status']}; the best tilt before it)"
                    if opt["status"] not in SOLVED else f"NOT converged (stopped at the pass limit, last step {opt['last_step_rad']:.1e} rad: the best tilt so far)"))
    return line


class PreparedFlight(NamedTuple):
    """A maneuver flown in JSBSim and through the cueing chain, ready for the platform: the
    aircraft's trajectory, its mode fit (or why none), the washout's output, the reference and the
    cued flight's length (the maneuver's, or up to the aircraft's impact with the ground)."""

    trajectory: FlightTrajectory
    mode: ModeFit | None
    mode_error: str | None
    washout: WashoutResult
    reference: TabulatedReference
    duration_s: float


def impact_of(tr: FlightTrajectory) -> Impact | None:
    """The trajectory's impact with the ground (`aircraft.ground`), if it ended in one."""
    d = tr.meta.get("impact")
    return None if not d else Impact(float(d["at_s"]), str(d["reason"]))


def prepare(spec: FlightSpec) -> PreparedFlight:
    """JSBSim and the cueing chain: the trajectory, its mode fit and the platform reference, up to
    the aircraft's impact with the ground when it has one (the cued flight ends there)."""
    m = spec.maneuver
    tr = jsbsim_trajectory(m)
    try:
        mode, mode_error = fit_mode(tr, m.mode_name, m.mode_signal, m.mode_fit_from_s), None
    except (ValueError, RuntimeError) as exc:
        mode, mode_error = None, str(exc)
    impact = impact_of(tr)
    duration = m.duration_s if impact is None else min(m.duration_s, impact.at_s)
    res, ref = reference_from_trajectory(tr, spec.washout, duration, spec.control_rate_hz, spec.plant_rate_hz, spec.cueing)
    return PreparedFlight(tr, mode, mode_error, res, ref, duration)


def euler_singularity(controller: Controller[Any], ref: TabulatedReference) -> str | None:
    """Why `controller` cannot fly `ref`, when it is one of the paper's Euler-angle forms and the
    reference's ZYX pitch comes within `EULER_MARGIN_RAD` of +/-90 deg; None otherwise."""
    if not getattr(controller, "euler_form", False):
        return None
    k, pitch = nearest_vertical(ref.pose[:, 3:7])
    margin = 90.0 - math.degrees(pitch)
    if margin >= math.degrees(EULER_MARGIN_RAD):
        return None
    return (f"{controller.name} is one of the paper's forms on ZYX Euler angles, which are singular at pitch +/-90 deg, and this "
            f"reference comes within {margin:.1f} deg of it (t = {ref.time_s[k]:.1f} s): it cannot track there (the SO(3) controllers can: dob-smc)")  # fmt: skip


def initial_state(ref: TabulatedReference, plant: PlantParams) -> InitialState:
    """The platform starts on the reference; ValueError when the platform cannot (the flight
    starts faster than the drives or outside the workspace)."""
    start = ref.pose[0].copy()
    start[0:3] += neutral_pose(plant.mechanical)[0:3]
    start[3:7] /= np.linalg.norm(start[3:7])
    initial = InitialState(tuple(start), tuple(ref.rate[0]))
    try:
        SimulatedPlant(plant).reset(initial)
    except ValueError as exc:
        raise ValueError(f"the platform cannot start on this flight's reference: {exc}") from None
    return initial


def flight_metadata(spec: FlightSpec, tr: FlightTrajectory, mode: ModeFit | None) -> dict[str, Any]:
    m = spec.maneuver
    return {
        "scenario": None,
        "maneuver": m.name,
        "maneuver_source": m.source,
        "aircraft": m.aircraft,
        "flight": tr.meta,
        "washout": {"scale": list(spec.washout.scale), "omega_n_rad_s": spec.washout.omega_n_rad_s, "zeta": spec.washout.zeta,
                    "omega_b_rad_s": spec.washout.omega_b_rad_s, "limits": {"position_m": list(platform_limits().position_m)}},
        "mode": None if mode is None else {"name": mode.name, "signal": mode.signal, "period_s": mode.period_s, "damping_ratio": mode.damping_ratio},
        "cueing": spec.cueing.as_dict(),
    }  # fmt: skip


def _flown(spec: FlightSpec, p: PreparedFlight) -> SimConfig:
    """The closed loop of `spec` on the prepared flight: no longer than either (an impact ends it)."""
    return spec.config(min(spec.maneuver.duration_s, p.duration_s))


def simulate_flight(spec: FlightSpec, controller: Controller[Any], prepared: PreparedFlight | None = None, initial: InitialState | None = None,
                    on_row: Any = None) -> FlightRun:  # fmt: skip
    """Fly `spec` with `controller` on the simulated plant, unlogged (from `initial`, by default on
    the reference; JSBSim and the washout again unless `prepared`)."""
    p, plant = prepared or prepare(spec), spec.plant()
    log = simulate(controller, p.reference, plant, _flown(spec, p), initial or initial_state(p.reference, plant), on_row=on_row)
    return FlightRun(p.trajectory, p.mode, p.mode_error, p.washout, p.reference, log)


def _simulate_one(job: tuple[FlightSpec, Controller[Any], PreparedFlight]) -> RunLog:
    spec, controller, prepared = job
    return simulate_flight(spec, controller, prepared).log


def simulate_flights(specs: list[FlightSpec], controllers: list[Controller[Any]], jobs: int = 2,
                     seeds: tuple[int, ...] = (0,)) -> dict[tuple[str, str], list[RunLog]]:  # fmt: skip
    """Every flight with every controller and each seed (JSBSim once per flight), in `jobs`
    processes; keyed by (maneuver, controller) names, the logs in the order of `seeds`. An
    Euler-form controller is left out of a flight through the vertical (`euler_singularity`)."""
    work = [(replace(spec, seed=k), c, prepared) for spec in specs for prepared in [prepare(spec)] for c in controllers
            if not euler_singularity(c, prepared.reference) for k in seeds]  # fmt: skip
    logs = parallel_map(_simulate_one, work, jobs)
    out: dict[tuple[str, str], list[RunLog]] = {}
    for (spec, c, _), log in zip(work, logs):
        out.setdefault((spec.maneuver.name, c.name), []).append(log)
    return out


def simulate_flight_logged(spec: FlightSpec, controller: Controller[Any], path: Path, on_row: Any = None, prepared: PreparedFlight | None = None,
                           initial: InitialState | None = None) -> tuple[FlightRun, dict[str, Any]]:  # fmt: skip
    """`simulate_flight` into the run log at `path` with the flight's metadata and summary (what
    `launch.py fly` and the viewer's Fly button do). ValueError (before anything is written) when
    the platform cannot start on the reference; OSError when the log cannot be written. `initial`
    is the one `initial_state` already gave, if the caller checked it."""
    p, plant = prepared or prepare(spec), spec.plant()
    initial = initial or initial_state(p.reference, plant)
    meta = flight_metadata(spec, p.trajectory, p.mode)
    singular = euler_singularity(controller, p.reference)
    if singular:
        meta["warnings"] = [singular]
    washout = p.washout.final_state
    extra = cue_report(p.reference) | {"washout_velocity_exceeded_samples": washout.exceed_velocity,
                                       "washout_acceleration_exceeded_samples": washout.exceed_acceleration}  # fmt: skip
    impact = impact_of(p.trajectory)
    if impact is not None:
        extra["impact"] = impact.summary(spec.maneuver.duration_s)
    run = simulate_logged(controller, p.reference, plant, _flown(spec, p), initial, path, meta, lambda log: run_summary(log, 0.0, extra), on_row)
    return FlightRun(p.trajectory, p.mode, p.mode_error, p.washout, p.reference, run.log), run.summary
