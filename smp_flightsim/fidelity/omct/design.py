"""What the objective motion cueing test flies (the package docstring): its configuration, the
timing of each frequency, the amplitudes off every limit, the aircraft's motion for one input and
the runs."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from aircraft.trajectory import FlightTrajectory
from cueing.chain import Cueing
from cueing.rotation import FeasibilityParams
from cueing.washout import Washout, WashoutParams, aircraft_to_platform_axes
from smp_flightsim.closedloop.loop import control_period
from smp_flightsim.closedloop.platform import platform_limits, rotation_capability
from smp_flightsim.model.params import GRAVITY_M_S2, MechanicalParams
from smp_flightsim.model.plant import neutral_pose

FREQUENCIES_RAD_S: tuple[float, ...] = tuple(10.0 ** (k / 5.0) for k in range(-5, 7))
ROTATIONS = ("roll", "pitch", "yaw")
TRANSLATIONS = ("surge", "sway", "heave")
INPUTS = ROTATIONS + TRANSLATIONS
NEIGHBOURS = (-3, -2, -1, 1, 2, 3)  # the noise bins, whole-window frequencies w (M + k) / M


def _kind(name: str) -> str:
    return "rate" if name in ROTATIONS else "force"


def _axis(name: str) -> int:
    return INPUTS.index(name) % 3


@dataclass(frozen=True)
class OmctConfig:
    """What is tested and how (package docstring). `frequencies_rad_s` may be cut down (tests); the
    command runs all 12."""

    controller: str = "dob-smc"
    uncertainty: str = "rig"  # a preset's name or a rig description file (`model.rig.resolve`)
    seed: int = 0
    washout: WashoutParams = field(default_factory=WashoutParams)
    cueing: Cueing = field(default_factory=Cueing)  # how the attitude is cued (a tilting mode is measured beside one to one)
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
        return control_period(self.plant_rate_hz, self.control_rate_hz)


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
    """The settle and measurement of one frequency (package docstring)."""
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
    """The input's amplitude at w (package docstring): for a rotation the angle Theta (rad), for a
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


@dataclass(frozen=True)
class Case:
    """One run: an input (None: the null run) at one frequency with its amplitude, `fraction` of
    the amplitude rule's (1, or `OmctConfig.small_fraction` for the linearity check)."""

    input: str | None
    fraction: float
    amplitude: float
    plan: Plan
    config: OmctConfig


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
