"""The Objective Motion Cueing Test (OMCT): the frequency response of the whole motion system.

The test (ICAO Doc 9625, Manual of Criteria for the Qualification of Flight Simulation Training
Devices, Vol. I; designed and evaluated by R. Hosman and S. Advani, "Design and evaluation of the
objective motion cueing test and criterion", The Aeronautical Journal, 2016): one sine at a time
into the motion cueing's input, at the 12 frequencies 10^(k/5) rad/s, k = -5..6 (0.100 to 15.85
rad/s), and the motion measured at the pilot; gain and phase per frequency. Here the whole chain
is the product's: a synthetic aircraft motion (`aircraft.trajectory.FlightTrajectory`) through the
washout and the rotation feasibility stage (`flight.reference_from_trajectory`), the controller
and the simulated plant (`loop.simulate`), the motion at the pilot's head from the log
(`fidelity.motion.head_motion`, the head at the cockpit centre).

Axes and units: inputs and outputs in the cockpit's body axes, forward-left-up (the aircraft's
forward-right-down turned by `cueing.washout.aircraft_to_platform_axes`), so that one-to-one
rotation is gain 1, phase 0. Rates rad/s, specific force m/s^2 (gravity included), phase in
degrees only in `*_deg` names.
- Rotational inputs ("roll", "pitch", "yaw"): the aircraft turns about that body axis about the
  pilot, angle Theta sin(w t) (rate Theta w cos(w t), the input), no translation (specific force
  R^T (-g) in the aircraft's axes); the run starts on that motion.
- Translational inputs ("surge", "sway", "heave"): the aircraft stays level, inertial acceleration
  A sin(w t) along that axis; the input is its specific force at the pilot.
- Responses: "roll", "pitch", "yaw" (rate in -> platform rate out), "surge", "sway", "heave"
  (specific force in -> platform specific force at the head out), and the cross-couplings
  "pitch->surge", "roll->sway" (rate in -> specific force out, (m/s^2)/(rad/s): tilting presents
  gravity, as the aircraft's own pitch does) and "surge->pitch", "sway->roll" (specific force in ->
  rate out, (rad/s)/(m/s^2): ~0 on the SMP, which has no tilt coordination).

Amplitudes (`input_amplitude`): per frequency, a stated share of what the chain allows, off every
limit: translation `limit_share` (10 %) of the tightest of the washout's input clip
(`Washout.input_limit`, where tanh(x) departs from x by 0.3 %) and the position box, velocity and
acceleration limits (`flight.platform_limits`), judged on the designed filter's steady state;
rotation `rotation_share` (25 %) of what the rotation stage may use of the wheels' rate and
acceleration about that axis at neutral (`model.capability`, `FeasibilityParams` margins), and at
most `max_angle_rad` (3 deg, where gravity's sin(theta) departs from theta by 0.05 %). The bound
holds in the measurement window (the steady state; measured there the binding limit's peak is
within 0.5 % of its share); the start transient, in the settle, is not bounded by it: heave at
3.98 rad/s reaches 13.5 % of the position limit (the JSON's `checks` give both peaks). Every
run is checked (`check`): no limit flag on any control step, no cue gap, no translational limit
beyond `LINEAR_SHARE_WARN` (20 %) in the measurement window; the command exits 1 otherwise.

Amplitude dependence: the controlled platform is not linear (the DOB-SMC's k1 <sigma>^p and
rho_D sgn(sigma) terms; the rig preset's Coulomb friction, 1.5 N m per rotational axis), so every
input is flown again at `small_fraction` (a quarter) of its amplitude and each point reports
|H / H_small - 1| with its noise estimate (`Response.dependence`). A point is flagged (`!`) when
its gain is resolved at both amplitudes and the dependence exceeds `AMPLITUDE_BOUND` (2 %) by more
than three noise estimates; `*` when the noise leaves its side of the bound open. A flagged point
is the platform's property, not a failure of the test: a warning, exit status 0. Measured
(dob-smc, rig, seed 0): flagged at 10 rad/s roll, pitch, yaw 3.2..3.6 %, surge, sway 8.8..9.1 %
(heave 2.1 +/- 0.3 %, open), at 15.85 rad/s roll, pitch, yaw 6.3..6.5 %, surge, sway, heave
11.6..16.7 %, and the rotational cross-couplings with their rotations; at or below 6.31 rad/s
every decided point is within 1.2 % (open: surge and sway below 1.6 rad/s and heave at 2.5, in
the noise, and roll, roll->sway, surge, sway at 6.31, 1.4..3.5 % within three noise estimates of
2 %; the translational cross-couplings, noise, everywhere).
The amplitudes, decided by measurement at 15.85 rad/s: the rotation's gain falls with the
amplitude without levelling off (roll 1.078, 1.047, 1.017, 0.967, 0.907 at 25, 12.5, 6.25, 3.1,
1.6 % of the allowance: the controller's peak shrinks, then the friction takes over; with
uncertainty "none" it levels off at 1.04 below 6 %), so no smaller amplitude gives a small-signal
response, and the dependence over a quarter is least at 25 % (6.3 %; 8.8 % at 12.5 %, 12.6 % at
6.25 %): the rule keeps 25 %. Translation does level off at small amplitudes (at 15.85 rad/s
below 2.5 % of the limits, 1.10 of the design against 0.92..0.97 at 10 %; at 10 rad/s below
1.25 %, 0.95..0.96 and phase 0 against 0.93..0.95 and -5..-6 deg), but there the low frequencies
drown in the noise (at 2.5 % the surge's is 17 % and 31 % of the designed gain at 0.1 and 0.16
rad/s): the rule keeps 10 %, and the JSON's `small_amplitude_*` (2.5 %) is the small-signal
response at 15.85 rad/s.

Timing (`Plan`): the washout's slowest pole (0.25 rad/s by default) and the controller settle over
`settle_time_constants` (5) of the slowest time constant rounded up to whole periods; then the
measurement over whole periods, at least `min_periods` (10: 628 s at 0.1 rad/s) and
`min_measure_s` (40 s).

Measurement (`fourier_coefficient`): the complex amplitude at w of every input and output over
the measurement window, H = Y / U. The platform's own motion at w (sensor noise, random slip:
the attitude's tilt noise times g dominates the translational outputs at low frequency) is taken
out by a null run per frequency: the same seed, the aircraft still and level, the same window;
H = (Y - Y_null) / U, exact for a linear system whose noise does not depend on the input, and
`raw` keeps Y / U. `noise` estimates what is left: the difference signal's rms amplitude at the
six neighbouring whole-window frequencies w (M +/- 1, 2, 3) / M (no input there; within 30 % of w),
per unit input. The platform's acceleration in `head_motion` is the central difference of its
logged velocity, which scales a sine's by sinc(w dt) = sin(w dt) / (w dt) exactly (no phase); the
inertial part of the specific force's coefficient (all but R^T g e_z) is divided by it.

Reference curves: rotation 1:1; translation the washout's design H(s) = scale s^2 / (s^2 + 2 zeta
w_n s + w_n^2) * s / (s + w_b) (`WashoutParams.designed_response`), continuous; the cross-couplings the
aircraft's own (the same analysis on its specific force and rates). The washout runs discretised
by zero-order hold at the control step: its position and velocity outputs lag the continuous
design by half a step (w dt / 2: 0.6, 2.3, 5.7, 9.1 deg at 1, 3.98, 10, 15.85 rad/s and 50 Hz),
its acceleration output (the controller's feed-forward, from the state and the held input at the
sample) only 0.4 deg at 15.85 rad/s, with 5 % more gain. Measured against the continuous design
(dob-smc, rig, seed 0): -0.4..-0.9 deg at 1 rad/s, -2.5..-2.6 at 3.98, -4.2..-5.9 at 6.31 and 10
(the half step and up to 1 deg more), and only -1.7..-3.4 at 15.85: there the platform's phase is
nearer the acceleration output's than the position's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from aircraft.trajectory import FlightTrajectory
from cueing.rotation import FeasibilityParams
from cueing.washout import Washout, WashoutParams, aircraft_to_platform_axes
from smp_flightsim.closedloop.flight import initial_state, reference_from_trajectory
from smp_flightsim.closedloop.loop import SimConfig, simulate, substeps
from smp_flightsim.closedloop.platform import platform_limits, rotation_capability
from smp_flightsim.control.registry import make_controller
from smp_flightsim.fidelity.motion import head_motion, specific_force_at_head
from smp_flightsim.model.params import GRAVITY_M_S2, MechanicalParams
from smp_flightsim.model.plant import PlantParams, describe_flags, neutral_pose
from smp_flightsim.model.uncertainty import preset
from smp_flightsim.pool import parallel_map
from smp_flightsim.runlog.columns import QUAT

FREQUENCIES_RAD_S: tuple[float, ...] = tuple(10.0 ** (k / 5.0) for k in range(-5, 7))
ROTATIONS = ("roll", "pitch", "yaw")
TRANSLATIONS = ("surge", "sway", "heave")
INPUTS = ROTATIONS + TRANSLATIONS
# name -> (input, output: "rate" or "force", output axis 0..2 forward-left-up)
RESPONSES: dict[str, tuple[str, str, int]] = {
    "roll": ("roll", "rate", 0), "pitch": ("pitch", "rate", 1), "yaw": ("yaw", "rate", 2),
    "surge": ("surge", "force", 0), "sway": ("sway", "force", 1), "heave": ("heave", "force", 2),
    "pitch->surge": ("pitch", "force", 0), "roll->sway": ("roll", "force", 1),
    "surge->pitch": ("surge", "rate", 1), "sway->roll": ("sway", "rate", 0),
}  # fmt: skip
DIRECT = INPUTS
CROSS = ("pitch->surge", "roll->sway", "surge->pitch", "sway->roll")
UNITS = {"rate": "rad/s", "force": "m/s^2"}
NEIGHBOURS = (-3, -2, -1, 1, 2, 3)  # the noise bins, whole-window frequencies w (M + k) / M
RESOLVED_NOISE_SHARE = 0.1  # a gain is resolved when its noise estimate is at most this share of it
AMPLITUDE_BOUND = 0.02  # |H / H_small - 1| beyond this by more than 3 noise estimates: flagged amplitude-dependent
LINEAR_SHARE_WARN = 0.2  # a translational limit used beyond this in the measurement window is warned about (tanh: > 1 %)
TRANSLATION_LIMITS = ("washout_input", "position", "velocity", "acceleration")


def _kind(name: str) -> str:
    return "rate" if name in ROTATIONS else "force"


def _axis(name: str) -> int:
    return INPUTS.index(name) % 3


@dataclass(frozen=True)
class OmctConfig:
    """What is tested and how (module docstring). `frequencies_rad_s` may be cut down (tests); the
    command runs all 12."""

    controller: str = "dob-smc"
    uncertainty: str = "rig"
    seed: int = 0
    washout: WashoutParams = field(default_factory=WashoutParams)
    frequencies_rad_s: tuple[float, ...] = FREQUENCIES_RAD_S
    control_rate_hz: float = 50.0
    plant_rate_hz: float = 1000.0
    limit_share: float = 0.1
    rotation_share: float = 0.25
    max_angle_rad: float = math.radians(3.0)
    small_fraction: float = 0.25
    settle_time_constants: float = 5.0
    min_periods: int = 10
    min_measure_s: float = 40.0

    def __post_init__(self) -> None:
        if not self.frequencies_rad_s or not all(0.0 < w < math.pi * self.control_rate_hz for w in self.frequencies_rad_s):
            raise ValueError("OMCT frequencies must be positive and below the control rate's Nyquist frequency")
        if any(s <= 0.0 for s in self.washout.scale):
            raise ValueError("the OMCT needs a positive washout scale on every axis (a zero scale has no response to measure)")
        if not (0.0 < self.limit_share <= 1.0 and 0.0 < self.rotation_share <= 1.0 and self.max_angle_rad > 0.0):
            raise ValueError("OMCT shares must lie in (0, 1] and the largest angle be positive")
        if not 0.0 < self.small_fraction < 1.0:
            raise ValueError("the OMCT's small-amplitude runs need a fraction of the amplitude in (0, 1)")
        if self.min_periods <= max(NEIGHBOURS) or self.settle_time_constants < 0.0 or self.min_measure_s < 0.0:
            raise ValueError(
                f"the OMCT measures over more than {max(NEIGHBOURS)} periods (its noise bins need them) after a settle >= 0"
            )

    @property
    def dt_s(self) -> float:
        return substeps(self.plant_rate_hz, self.control_rate_hz) / self.plant_rate_hz


@dataclass(frozen=True)
class Plan:
    """One frequency's run: settle (s, whole periods), then `periods` periods measured."""

    omega_rad_s: float
    settle_s: float
    periods: int

    @property
    def period_s(self) -> float:
        return 2.0 * math.pi / self.omega_rad_s

    @property
    def measure_s(self) -> float:
        return self.periods * self.period_s

    def duration_s(self, dt_s: float) -> float:
        """The run: settle and measurement and two steps, so that the window's last sample has
        a neighbour on each side (central differences)."""
        return self.settle_s + self.measure_s + 2.0 * dt_s


def plan(omega_rad_s: float, cfg: OmctConfig) -> Plan:
    """The settle and measurement of one frequency (module docstring)."""
    period = 2.0 * math.pi / omega_rad_s
    settle = math.ceil(cfg.settle_time_constants / cfg.washout.slowest_decay_rad_s() / period - 1e-9) * period
    return Plan(omega_rad_s, settle, max(cfg.min_periods, math.ceil(cfg.min_measure_s / period - 1e-9)))


@dataclass(frozen=True)
class RotationAllowance:
    """The largest body rate (rad/s) and acceleration (rad/s^2) about each cockpit axis the rotation
    stage may use at neutral (the wheels' limits less `FeasibilityParams`' margins)."""

    rate_rad_s: tuple[float, float, float]
    accel_rad_s2: tuple[float, float, float]


def rotation_allowance(mech: MechanicalParams = MechanicalParams(),
                       feasibility: FeasibilityParams = FeasibilityParams()) -> RotationAllowance:  # fmt: skip
    """`RotationAllowance` from the wheels' rate map at neutral (`model.capability`); at neutral
    the body axes are the base frame's."""
    cap = rotation_capability(mech, neutral_pose(mech)[None, 0:3], np.zeros((1, 3)))
    per_unit = np.abs(cap.actuator_map[0])  # wheel rates per unit body rate about each axis (columns)
    rate = np.min(cap.rate_limit[:, None] / per_unit, axis=0) * (1.0 - feasibility.rate_margin)
    accel = np.min(cap.accel_limit[:, None] / per_unit, axis=0) * (1.0 - feasibility.accel_margin)
    return RotationAllowance(tuple(float(v) for v in rate), tuple(float(v) for v in accel))  # type: ignore[arg-type]


def input_amplitude(name: str, omega_rad_s: float, cfg: OmctConfig, washout: Washout, allowance: RotationAllowance) -> float:
    """The input's amplitude at w (module docstring): for a rotation the angle Theta (rad), for a
    translation the specific force A (m/s^2)."""
    i = _axis(name)
    if name in ROTATIONS:
        return min(cfg.max_angle_rad, cfg.rotation_share * allowance.rate_rad_s[i] / omega_rad_s,
                   cfg.rotation_share * allowance.accel_rad_s2[i] / omega_rad_s**2)  # fmt: skip
    acc = abs(cfg.washout.designed_response(i, omega_rad_s))
    lim = washout.limits
    return cfg.limit_share * min(float(washout.input_limit[i]) / cfg.washout.scale[i], lim.acceleration_m_s2[i] / acc,
                                 lim.velocity_m_s[i] * omega_rad_s / acc, lim.position_m[i] * omega_rad_s**2 / acc)  # fmt: skip


def aircraft_motion(name: str | None, omega_rad_s: float, amplitude: float, time_s: np.ndarray,
                    gravity_m_s2: float = GRAVITY_M_S2) -> FlightTrajectory:  # fmt: skip
    """The aircraft's motion for one input (None: still and level, the null run), in JSBSim's
    conventions (NED, forward-right-down, specific force at the pilot with gravity: level reads
    (0, 0, -g)); the input axis is the cockpit's, turned into the aircraft's by F."""
    t = np.asarray(time_s, dtype=np.float64)
    n = len(t)
    zero = np.zeros((n, 3))
    quat, rates, accel, a_ned, vel, pos = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)), zero, zero, zero, zero, zero
    if name is not None:
        e = np.zeros(3)
        e[_axis(name)] = 1.0
        axis = aircraft_to_platform_axes(e)
        sin, cos = np.sin(omega_rad_s * t), np.cos(omega_rad_s * t)
        if name in ROTATIONS:
            half = 0.5 * amplitude * sin
            quat = np.column_stack([np.cos(half), np.outer(np.sin(half), axis)])
            rates, accel = np.outer(amplitude * omega_rad_s * cos, axis), np.outer(-amplitude * omega_rad_s**2 * sin, axis)
        else:  # level: body axes are NED's
            a_ned = np.outer(amplitude * sin, axis)
            vel = np.outer(amplitude * (1.0 - cos) / omega_rad_s, axis)
            pos = np.outer(amplitude * (t / omega_rad_s - sin / omega_rad_s**2), axis)
    down = np.array([0.0, 0.0, gravity_m_s2])
    f_body = Rotation.from_quat(quat, scalar_first=True).inv().apply(a_ned - down)
    nan = np.full(n, np.nan)
    return FlightTrajectory(t, pos, vel, quat, rates, accel, f_body, np.full(n, gravity_m_s2), nan, nan, nan.copy(),
                            {"source": "omct", "input": name, "omega_rad_s": omega_rad_s, "amplitude": amplitude})  # fmt: skip


def fourier_coefficient(t_s: np.ndarray, y: np.ndarray, omega_rad_s: float) -> complex | np.ndarray:
    """The complex amplitude c of y's component at w over the samples, y ~ m + Re(c e^{j w t})
    (a sin(w t + phi) gives a e^{j (phi - pi/2)}), by least squares on [1, cos, sin]: over whole
    periods the Fourier coefficient (2 / N) sum y e^{-j w t}, and exact for a sinusoid plus a
    constant also when a period is not a whole number of samples. y (n,) -> () or (n, k) -> (k,)."""
    wt = omega_rad_s * np.asarray(t_s, dtype=np.float64)
    basis = np.column_stack([np.ones_like(wt), np.cos(wt), np.sin(wt)])
    coef = np.linalg.lstsq(basis, np.asarray(y, dtype=np.float64), rcond=None)[0]
    return coef[1] - 1j * coef[2]


def bin_frequencies(p: Plan) -> np.ndarray:
    """w, then the noise bins w (M + k) / M for k in `NEIGHBOURS` (rad/s)."""
    return p.omega_rad_s * np.array([1.0] + [(p.periods + k) / p.periods for k in NEIGHBOURS])


@dataclass(frozen=True)
class Case:
    """One run: an input (None: the null run) at one frequency with its amplitude, `fraction` of
    the amplitude rule's (1, or `OmctConfig.small_fraction` for the linearity check)."""

    input: str | None
    fraction: float
    amplitude: float
    plan: Plan
    config: OmctConfig


@dataclass(frozen=True)
class CaseMeasurement:
    """One run (its input, fraction and amplitude, `Case`): the coefficients at `bin_frequencies`
    (rows) of the aircraft's and the platform's rates (columns 0-2, rad/s) and specific force (3-5,
    m/s^2), cockpit axes; its checks: control steps with a limit flag and which, the largest cue gap
    (rad), and the peak share of each limit (name -> share) over the run and over the measurement
    window."""

    input: str | None
    fraction: float
    amplitude: float
    omega_rad_s: float
    aircraft: np.ndarray  # (1 + len(NEIGHBOURS), 6) complex
    platform: np.ndarray  # (1 + len(NEIGHBOURS), 6) complex
    limit_steps: int
    limits_hit: tuple[str, ...]
    cue_gap_max_rad: float
    shares_run: dict[str, float]
    shares_window: dict[str, float]


def _coefficients(t: np.ndarray, y: np.ndarray, bins: np.ndarray) -> np.ndarray:
    return np.array([fourier_coefficient(t, y, w) for w in bins])


def force_coefficients(
    t_s: np.ndarray, force: np.ndarray, gravity: np.ndarray, bins_rad_s: np.ndarray, dt_s: float
) -> np.ndarray:
    """(bins, 3) the coefficients of the platform's specific force (n, 3) at each bin frequency,
    its inertial part (force - gravity, the latter R^T g e_z) divided by sinc(w dt): what
    central differences of the velocity (`head_motion`) took off a sine's acceleration."""
    sinc = np.sin(bins_rad_s * dt_s) / (bins_rad_s * dt_s)
    g = _coefficients(t_s, gravity, bins_rad_s)
    return g + (_coefficients(t_s, force, bins_rad_s) - g) / sinc[:, None]


def measure(case: Case) -> CaseMeasurement:
    """Fly one case through the product's chain and analyse it (module docstring); a pure task
    (`parallel_map`)."""
    cfg, p = case.config, case.plan
    dt = cfg.dt_s
    duration = p.duration_s(dt)
    grid = np.arange(int(math.floor(duration / dt + 1e-9))) * dt
    tr = aircraft_motion(case.input, p.omega_rad_s, case.amplitude, grid)
    res, ref = reference_from_trajectory(tr, cfg.washout, duration, cfg.control_rate_hz, cfg.plant_rate_hz)
    plant = PlantParams(uncertainty=preset(cfg.uncertainty), plant_rate_hz=cfg.plant_rate_hz)
    config = SimConfig(duration, cfg.control_rate_hz, cfg.seed)
    log = simulate(make_controller(cfg.controller), ref, plant, config, initial_state(ref, plant))
    hm = head_motion(log)
    if hm.aircraft_rate_rad_s is None or hm.aircraft_force_m_s2 is None or len(hm.time_s) != len(log.data["time_s"]):
        raise AssertionError("the run log lost some of the aircraft's motion (aircraft_* columns or rows)")
    t = hm.time_s
    win = (t >= p.settle_s - 1e-9) & (t < p.settle_s + p.measure_s - 1e-9)
    tw = t[win]
    bins = bin_frequencies(p)
    aircraft = _coefficients(tw, np.hstack([hm.aircraft_rate_rad_s, hm.aircraft_force_m_s2])[win], bins)
    n = len(t)
    gravity = specific_force_at_head(log.array(QUAT), np.zeros((n, 3)), hm.platform_rate_rad_s, np.zeros((n, 3)))  # R^T g e_z
    force = force_coefficients(tw, hm.platform_force_m_s2[win], gravity[win], bins, dt)
    platform = np.hstack([_coefficients(tw, hm.platform_rate_rad_s[win], bins), force])
    flags = np.nan_to_num(log.data["limit_flags"]).astype(np.int64)
    wo = Washout(cfg.washout, platform_limits(), dt)
    lim = wo.limits
    down = np.array([0.0, 0.0, GRAVITY_M_S2])
    a_ned = Rotation.from_quat(tr.quaternion_wxyz, scalar_first=True).apply(tr.specific_force_body_m_s2) + down
    series = {  # each (n, 3) in its limit's units, and the limit; the washout's input as it scales it (heading 0)
        "washout_input": (np.asarray(cfg.washout.scale) * aircraft_to_platform_axes(a_ned), wo.input_limit),
        "position": (res.pose[:, 0:3], np.asarray(lim.position_m)),
        "velocity": (res.rate[:, 0:3], np.asarray(lim.velocity_m_s)),
        "acceleration": (res.accel[:, 0:3], np.asarray(lim.acceleration_m_s2)),
    }  # fmt: skip
    assert ref.rotation is not None
    demand = ref.rotation.result.demand
    shares_run = {k: float(np.max(np.abs(v) / lim_k)) for k, (v, lim_k) in series.items()}
    shares_run |= {"wheel_rate": float(demand[:, 0].max()), "wheel_accel": float(demand[:, 1].max())}
    shares_window = {k: float(np.max(np.abs(v[win]) / lim_k)) for k, (v, lim_k) in series.items()}
    shares_window |= {"wheel_rate": float(demand[win, 0].max()), "wheel_accel": float(demand[win, 1].max())}
    mask = int(np.bitwise_or.reduce(flags))
    return CaseMeasurement(case.input, case.fraction, case.amplitude, p.omega_rad_s, aircraft, platform, int(np.count_nonzero(flags)), tuple(describe_flags(mask)),
                           float(np.max(ref.rotation.result.gap_rad)), shares_run, shares_window)  # fmt: skip


def unwrapped_phase_deg(h: np.ndarray) -> np.ndarray:
    """The phase (deg) of responses h over increasing frequency, continuous from the highest
    frequency's (in (-180, 180]) down; 0 where h is 0."""
    return np.where(np.asarray(h) == 0, 0.0, np.degrees(np.unwrap(np.angle(np.asarray(h))[::-1])[::-1]))


def phase_near_deg(h: np.ndarray, reference_deg: np.ndarray | None) -> np.ndarray:
    """The phase (deg) of h on the branch nearest reference_deg (so that a noisy point cannot
    wander by whole turns); in (-180, 180] without a reference."""
    wrapped = np.degrees(np.angle(np.asarray(h)))
    return wrapped if reference_deg is None else wrapped + 360.0 * np.round((reference_deg - wrapped) / 360.0)


@dataclass(frozen=True)
class Response:
    """One response over the frequencies: h (null run removed), raw (not), noise (its estimate,
    per unit input), expected (the ideal, designed or aircraft's response; None where that is
    0, the translational cross-couplings), aircraft (the aircraft's own, for a cross-coupling);
    small and small_noise the same as h and noise at `OmctConfig.small_fraction` of the
    amplitude; units of the gain."""

    name: str
    units: str
    h: np.ndarray
    raw: np.ndarray
    noise: np.ndarray
    expected: np.ndarray | None
    expected_label: str
    aircraft: np.ndarray | None
    small: np.ndarray
    small_noise: np.ndarray

    @property
    def dependence(self) -> np.ndarray:
        """|h / small - 1|, the amplitude dependence (0 where both are 0, inf where only small is)."""
        d = np.abs(self.h - self.small)
        return np.divide(d, np.abs(self.small), out=np.where(d == 0.0, 0.0, np.inf), where=self.small != 0)

    @property
    def dependence_noise(self) -> np.ndarray:
        """The noise estimate of `dependence`: h's and small's relative noise estimates added in
        quadrature, times |h / small| (inf where small is 0)."""
        a = np.abs(self.small)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(a > 0, np.hypot(self.noise / a, np.abs(self.h) * self.small_noise / a**2), np.inf)

    @property
    def amplitude_dependent(self) -> np.ndarray:
        """Where the gain is resolved at both amplitudes and `dependence` is beyond
        `AMPLITUDE_BOUND` by more than three of its noise estimates (flagged `!`)."""
        return self._both_resolved & (self.dependence - 3.0 * self.dependence_noise > AMPLITUDE_BOUND)

    @property
    def dependence_resolved(self) -> np.ndarray:
        """Where the noise does not decide the dependence's side of the bound: flagged, or the gain
        resolved at both amplitudes and the dependence within `AMPLITUDE_BOUND` by more than three
        noise estimates (else `*`)."""
        return self.amplitude_dependent | (
            self._both_resolved & (self.dependence + 3.0 * self.dependence_noise <= AMPLITUDE_BOUND)
        )

    @property
    def _both_resolved(self) -> np.ndarray:
        return self.resolved & (self.small_noise <= RESOLVED_NOISE_SHARE * np.abs(self.small))

    @property
    def gain(self) -> np.ndarray:
        return np.abs(self.h)

    @property
    def expected_phase_deg(self) -> np.ndarray | None:
        return None if self.expected is None else unwrapped_phase_deg(self.expected)

    @property
    def phase_deg(self) -> np.ndarray:
        """On the branch of the expected curve's phase (`phase_near_deg`)."""
        return phase_near_deg(self.h, self.expected_phase_deg)

    @property
    def raw_phase_deg(self) -> np.ndarray:
        return phase_near_deg(self.raw, self.expected_phase_deg)

    @property
    def small_phase_deg(self) -> np.ndarray:
        return phase_near_deg(self.small, self.expected_phase_deg)

    @property
    def resolved(self) -> np.ndarray:
        """Where the noise estimate is at most `RESOLVED_NOISE_SHARE` of the gain."""
        return self.noise <= RESOLVED_NOISE_SHARE * self.gain


@dataclass(frozen=True)
class OmctResult:
    """The test's outcome: per frequency its `Plan`, per input its amplitudes (rad for a rotation's
    angle, m/s^2; the rule's, the small runs' are `small_fraction` of them), per name its
    `Response`, every run's `CaseMeasurement`, the checks' warnings (`check`: each makes the
    command exit 1)."""

    config: OmctConfig
    plans: tuple[Plan, ...]
    amplitudes: dict[str, np.ndarray]
    responses: dict[str, Response]
    measurements: tuple[CaseMeasurement, ...]
    warnings: tuple[str, ...]
    allowance: RotationAllowance

    @property
    def frequencies_rad_s(self) -> np.ndarray:
        return np.array([p.omega_rad_s for p in self.plans])

    @property
    def amplitude_dependent(self) -> list[tuple[str, float]]:
        """(response, w rad/s) of every point flagged amplitude-dependent (`Response.amplitude_dependent`)."""
        return [
            (n, float(w))
            for n, resp in self.responses.items()
            for w, bad in zip(self.frequencies_rad_s, resp.amplitude_dependent)
            if bad
        ]


def amplitude_warning(r: OmctResult) -> str | None:
    """One line on the points flagged amplitude-dependent, None when there are none: a property of
    the controlled platform, not a failure of the test (the command's exit status stays 0)."""
    bad = r.amplitude_dependent
    if not bad:
        return None
    points = len(r.responses) * len(r.plans)
    where = ", ".join(f"{n} at {w:.3g}" for n, w in bad)
    return (f"{len(bad)} of {points} points depend on the input's amplitude by more than {AMPLITUDE_BOUND:.0%} (|H / H_small - 1|, "
            f"H_small at {r.config.small_fraction:g} of the amplitude; marked !): {where} rad/s. The controlled platform is not linear "
            "there (the figures are the response at the stated amplitudes); a property of the controller and plant, not a failure of "
            "the test: the exit status stays 0 for it")  # fmt: skip


def cases(cfg: OmctConfig, allowance: RotationAllowance) -> list[Case]:
    """Every run: per frequency a null run and each input at the rule's amplitude and at
    `small_fraction` of it, the longest first (balances the pool)."""
    wo = Washout(cfg.washout, platform_limits(), cfg.dt_s)
    out = []
    for w in cfg.frequencies_rad_s:
        p = plan(w, cfg)
        out.append(Case(None, 1.0, 0.0, p, cfg))
        for name in INPUTS:
            a = input_amplitude(name, w, cfg, wo, allowance)
            out.extend(Case(name, f, f * a, p, cfg) for f in (1.0, cfg.small_fraction))
    return sorted(out, key=lambda c: -c.plan.duration_s(cfg.dt_s))


def _column(kind: str, axis: int) -> int:
    return axis + (3 if kind == "force" else 0)


def _response(runs: list[CaseMeasurement], null: list[CaseMeasurement], ucol: int, col: int) -> tuple[np.ndarray, ...]:
    """Per frequency (runs and their null runs): u (the input's coefficient, column ucol), y (the
    output's at every bin, column col, (n_freq, bins)), h = (y - y_null) / u at w and its noise
    estimate (the difference's rms over the noise bins, per unit input)."""
    u = np.array([m.aircraft[0, ucol] for m in runs])
    y = np.array([m.platform[:, col] for m in runs])
    d = y - np.array([m.platform[:, col] for m in null])
    return u, y, d[:, 0] / u, np.sqrt(np.mean(np.abs(d[:, 1:]) ** 2, axis=1)) / np.abs(u)


def assemble(cfg: OmctConfig, measured: list[CaseMeasurement], allowance: RotationAllowance) -> OmctResult:
    """The responses and checks from the runs' measurements (module docstring)."""
    by = {(m.input, m.fraction, m.omega_rad_s): m for m in measured}
    freqs, small = cfg.frequencies_rad_s, cfg.small_fraction
    amplitudes = {name: np.array([by[(name, 1.0, w)].amplitude for w in freqs]) for name in INPUTS}
    null = [by[(None, 1.0, w)] for w in freqs]
    responses: dict[str, Response] = {}
    for rname, (inp, kind, axis) in RESPONSES.items():
        col, ucol = _column(kind, axis), _column(_kind(inp), _axis(inp))
        u, y, h, noise = _response([by[(inp, 1.0, w)] for w in freqs], null, ucol, col)
        _, _, h_small, noise_small = _response([by[(inp, small, w)] for w in freqs], null, ucol, col)
        aircraft = np.array([by[(inp, 1.0, w)].aircraft[0, col] for w in freqs]) / u if rname in CROSS else None
        if rname in ROTATIONS:
            expected, label = np.ones(len(freqs), dtype=complex), "ideal 1:1"
        elif rname in TRANSLATIONS:
            expected, label = np.asarray(cfg.washout.designed_response(axis, np.array(freqs))), "washout design (continuous)"
        elif inp in ROTATIONS:
            expected, label = aircraft, "the aircraft's own"
        else:
            expected, label = None, "none: the aircraft's own is 0"
        units = f"({UNITS[kind]})/({UNITS[_kind(inp)]})"
        responses[rname] = Response(rname, units, h, y[:, 0] / u, noise, expected, label, aircraft, h_small, noise_small)
    plans = tuple(plan(w, cfg) for w in freqs)
    return OmctResult(cfg, plans, amplitudes, responses, tuple(measured), tuple(check(measured)), allowance)


def check(measured: list[CaseMeasurement]) -> list[str]:
    """One line per run that hit a limit (a limit flag on any control step), cut the aircraft's
    rotation (cue gap) or used a translational limit beyond `LINEAR_SHARE_WARN` while measured:
    the conditions that make the command exit 1."""
    out = []
    for m in sorted(measured, key=lambda m: (m.omega_rad_s, INPUTS.index(m.input) if m.input else -1, -m.fraction)):
        what = _run_name(m)
        if m.limit_steps:
            out.append(f"{what}: a platform limit acted on {m.limit_steps} control steps ({', '.join(m.limits_hit)})")
        if m.cue_gap_max_rad > 1e-9:
            gap = math.degrees(m.cue_gap_max_rad)
            out.append(f"{what}: the rotation stage cut the aircraft's motion (cue gap up to {gap:.3g} deg)")
        over = ", ".join(f"{k} {v:.0%}" for k, v in m.shares_window.items() if v > LINEAR_SHARE_WARN and k in TRANSLATION_LIMITS)
        if over:
            out.append(f"{what}: beyond {LINEAR_SHARE_WARN:.0%} of a limit while measured ({over})")
    return out


def run_omct(cfg: OmctConfig = OmctConfig(), jobs: int = 2) -> OmctResult:
    """The test: every case in `jobs` processes (module docstring)."""
    allowance = rotation_allowance()
    todo = cases(cfg, allowance)
    warm_up = Case(None, 1.0, 0.0, Plan(max(cfg.frequencies_rad_s), 0.0, cfg.min_periods), cfg)
    measure(warm_up)  # compiled here, before the pool forks
    return assemble(cfg, parallel_map(measure, todo, jobs), allowance)


def _signal(kind: str, axis: int) -> str:
    return f"body rate about {'xyz'[axis]}" if kind == "rate" else f"specific force at the pilot along {'xyz'[axis]}"


def _floats(a: np.ndarray) -> list[float]:
    return [float(v) for v in a]


def _finite_or_none(a: np.ndarray) -> list[float | None]:
    return [float(v) if math.isfinite(v) else None for v in a]


def _run_name(m: CaseMeasurement) -> str:
    return f"{m.input or 'null run'}{'' if m.fraction == 1.0 else f' at {m.fraction:g} of the amplitude'} at {m.omega_rad_s:.3g} rad/s"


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
        "controller": cfg.controller, "uncertainty": cfg.uncertainty, "seed": cfg.seed,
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
                   "limit_share_max_run_in": {k: _run_name(m) for k, m in at_run.items()},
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


def write_bode(r: OmctResult, out_dir: Path) -> list[Path]:
    """omct-direct.png (the direct responses with the ideal and designed curves) and omct-cross.png
    (the cross-couplings with the aircraft's own) in out_dir (matplotlib, Agg); hollow markers:
    not resolved from the noise; crosses: the response at the small amplitude."""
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
        fig.suptitle(f"{title}: {r.config.controller}, uncertainty {r.config.uncertainty}, seed {r.config.seed}")
        fig.tight_layout()
        path = out_dir / fname
        fig.savefig(path, dpi=110)
        paths.append(path)
    return paths
