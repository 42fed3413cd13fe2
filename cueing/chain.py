"""The cueing chain: aircraft motion -> the platform's reference, one chain in two forms.

The washout (`washout`: translation high-passed within the workspace, the attitude one to one), the
cueing mode (`Cueing`: the attitude one to one, or tilted off it to present sustained specific
force with gravity, `tilt` by the classical rule, `perceptual` by optimisation), then the rotation
stage (`rotation`: the attitude made feasible for the platform's angular capability at
the stage positions the translation takes), and beside the reference what the aircraft did (the cue,
`CUE_*`). `CueChain.run` takes a whole recording at once (`fly`, `replay`: batch); `step` one sample
(`live`: streaming), through the same washout and rotation stage (each `step` is its `run` on one
sample) and the same tilt rule; the perceptual mode, which `run` plans over the whole recording
(a preview), plans on a receding horizon in `step` (`cueing.receding`). The platform is handed in (`Platform`): this package knows no platform.

The cue, (n, `CUE_WIDTH`) in the platform's frames: the aircraft's attitude (w, x, y, z, body -> base,
after the washout's frame change), its body rates (rad/s), the cue gap (rad), its specific force at
the pilot (m/s^2, gravity included, body axes; NaN where unknown) and the tilt (rad: the cueing mode's
deliberate angle off the aircraft's attitude, 0 one to one). In `run` the aircraft is the input,
and the gap is the rotation stage's own (the way round it turns from the mode's attitude, 0 while
locked on it; the tilt is not in it); in
`step` the input may be a blend toward the aircraft (live's supervisor), so the aircraft is given
beside it and its gap is the geodesic angle from the reference (at most 180 deg).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from cueing.limits import TranslationLimits
from cueing.perceptual import PerceptualParams, Plan, perceptual_params_from_dict, perceptual_tilt
from cueing.receding import PlanRequest, RecedingState, receding_step
from cueing.rotation import FeasibilityParams, FeasibleRotation, RotationCapability, RotationResult, RotationState
from cueing.tilt import TiltOffset, TiltParams, TiltState, apply_tilt, felt_one_to_one, tilt_rule, tilt_step
from cueing.washout import (
    CueSample,
    CueSeries,
    Washout,
    WashoutParams,
    WashoutResult,
    WashoutState,
    aircraft_to_platform_axes,
    platform_quaternion,
    run_batch,
)
from smp_flightsim.files import Table, load_toml
from smp_flightsim.geometry import attitude as att

CUE_WIDTH = 12
CUE_QUAT = slice(0, 4)  # the aircraft's attitude, platform frames
CUE_RATE = slice(4, 7)  # its body rates (rad/s)
CUE_GAP = 7  # the cue gap (rad)
CUE_FORCE = slice(8, 11)  # its specific force at the pilot (m/s^2; NaN: unknown)
CUE_TILT = 11  # the cueing mode's tilt off the aircraft's attitude (rad)

CUEING_MODES = ("one-to-one", "tilt", "perceptual")


@dataclass(frozen=True)
class Cueing:
    """How the attitude is cued: `mode` one of `CUEING_MODES` (default one-to-one, the product's
    stated design) and the parameters of the tilting modes."""

    mode: str = "one-to-one"
    tilt: TiltParams = field(default_factory=TiltParams)
    perceptual: PerceptualParams = field(default_factory=PerceptualParams)

    def __post_init__(self) -> None:
        if self.mode not in CUEING_MODES:
            raise ValueError(f"unknown cueing mode {self.mode!r}: one of {', '.join(CUEING_MODES)}")

    def as_dict(self) -> dict[str, object]:
        """For the run log's metadata: the mode and, for a tilting mode, its parameters (SI)."""
        out: dict[str, object] = {"mode": self.mode}
        if self.mode == "tilt":
            out["tilt"] = asdict(self.tilt)
        elif self.mode == "perceptual":
            out["perceptual"] = asdict(self.perceptual)
        return out


class CueingFileError(ValueError):
    """A cueing file that cannot be used; one line naming the file (and the line where known)."""


def load_cueing(path: str | Path, mode: str) -> Cueing:
    """`Cueing(mode)` with the parameters of a cueing file: a [tilt] table (rate_deg_s, accel_deg_s2) and a
    [perceptual] table (`cueing.perceptual.perceptual_params_from_dict`), both optional;
    `CueingFileError` naming the file (and the line where known) on any problem."""

    def parse(t: Table) -> Cueing:
        t.only("tilt", "perceptual")
        tilt, perceptual = TiltParams(), PerceptualParams()
        if "tilt" in t:
            tt = t.table("tilt", ("rate_deg_s", "accel_deg_s2"))
            tilt = TiltParams(*(math.radians(tt.number(k, math.degrees(v))) for k, v in (("rate_deg_s", tilt.rate_rad_s), ("accel_deg_s2", tilt.accel_rad_s2))))
        if "perceptual" in t:
            perceptual = perceptual_params_from_dict(t.table("perceptual", None))
        return Cueing(mode, tilt, perceptual)

    return load_toml(Path(path), CueingFileError, parse)


@dataclass(frozen=True)
class Platform:
    """What the chain is told of the platform: the washout's workspace and limits, the neutral
    position the translation is about (base frame, m), and the angular capability along a
    translation, capability(positions (n, 3) absolute, m; velocities (n, 3), m/s)."""

    limits: TranslationLimits
    neutral_m: np.ndarray
    capability: Callable[[np.ndarray, np.ndarray], RotationCapability]


@dataclass(frozen=True)
class ChainResult:
    """A recording through the chain: the reference pose (n, 7) (translation about neutral), twist
    and its derivative (n, 6), the cue (n, `CUE_WIDTH`), each stage's own output (no washout's for
    a recording that was washed out elsewhere, `make_feasible`), the capability it was under, the
    attitude and body rate the rotation stage was asked for (the mode's: (n, 4), (n, 3)) and, for
    the optimiser, its plan."""

    pose: np.ndarray
    rate: np.ndarray
    accel: np.ndarray
    cue: np.ndarray
    washout: WashoutResult | None
    rotation: RotationResult
    capability: RotationCapability
    asked_quat: np.ndarray
    asked_rate: np.ndarray
    plan: Plan | None = None


@dataclass(frozen=True)
class ChainSample:
    """One sample through the chain (`step`): pose (7,) (translation about neutral), twist and its
    derivative (6,), and the cue (`CUE_WIDTH`,), NaN where no aircraft was given."""

    pose: np.ndarray
    rate: np.ndarray
    accel: np.ndarray
    cue: np.ndarray
    request: PlanRequest | None = None  # perceptual: a plan to solve (`cueing.receding`)
    note: str | None = None  # perceptual: a late or failed plan, and what is followed instead


@dataclass(frozen=True)
class ChainState:
    washout: WashoutState
    rotation: RotationState
    tilt: TiltState = field(default_factory=TiltState.level)
    receding: RecedingState = field(default_factory=RecedingState)


@dataclass(frozen=True)
class AircraftMotion:
    """The aircraft at one instant in its own conventions (body -> NED, forward-right-down; SI)."""

    quat: np.ndarray  # (4,) w, x, y, z
    rate: np.ndarray  # (3,) p, q, r
    specific_force: np.ndarray  # (3,) at the pilot, body axes


class CueChain:
    """The chain of the module docstring for one sample period dt_s (stateless; state is explicit)."""

    def __init__(self, washout: WashoutParams, platform: Platform, dt_s: float, feasibility: FeasibilityParams = FeasibilityParams(),
                 cueing: Cueing = Cueing()) -> None:  # fmt: skip
        self.platform = platform
        self.dt_s = dt_s
        self.cueing = cueing
        self.washout = Washout(washout, platform.limits, dt_s)
        self.rotation = FeasibleRotation(feasibility, dt_s)

    def initial_state(self, first: CueSample) -> ChainState:
        """The state before the first sample (the washout's heading offset taken from it)."""
        return ChainState(self.washout.initial_state(first), RotationState())

    def run(self, series: CueSeries, specific_force_known: bool = True) -> ChainResult:
        """A whole recording from the initial state; the cue's specific force is the aircraft's
        (NaN where `specific_force_known` is False: a flight log that had none). ValueError when a
        tilting mode is asked of a recording without the aircraft's specific force."""
        res = run_batch(self.washout, series)
        force = aircraft_to_platform_axes(series.specific_force_body_m_s2) if specific_force_known else None
        if self.cueing.mode == "one-to-one":
            return self.make_feasible(res.pose, res.rate, res.accel, force, res)
        if force is None:
            raise ValueError(f"--cueing {self.cueing.mode} presents the aircraft's specific force, which this recording does not have "
                             "(a flight log without accelerations): fly it one-to-one")  # fmt: skip
        quat = res.pose[:, 3:7]
        felt = felt_one_to_one(quat, res.accel[:, 0:3], series.gravity_m_s2)
        plan = None
        if self.cueing.mode == "tilt":
            tilt = tilt_rule(felt, force, self.dt_s, self.cueing.tilt)
        else:
            tilt, plan = perceptual_tilt(np.arange(len(quat)) * self.dt_s, felt, force, res.rate[:, 3:6], self.cueing.perceptual)
        return self.make_feasible(res.pose, res.rate, res.accel, force, res, tilt, plan)

    def make_feasible(self, pose: np.ndarray, rate: np.ndarray, accel: np.ndarray, specific_force: np.ndarray | None = None,
                      washed: WashoutResult | None = None, tilt: TiltOffset | None = None, plan: Plan | None = None) -> ChainResult:  # fmt: skip
        """The rotation stage over a washed-out recording (pose (n, 7) about neutral with the
        aircraft's attitude one to one, twist and its derivative (n, 6)), tilted by `tilt` when
        given: its translation, and its attitude made feasible at the stage positions the
        translation takes; the aircraft's specific force (n, 3) in the platform's body axes beside
        it (NaN when not given)."""
        cap = self.platform.capability(pose[:, 0:3] + self.platform.neutral_m, rate[:, 0:3])
        quat, w, wd = (pose[:, 3:7], rate[:, 3:6], accel[:, 3:6]) if tilt is None else apply_tilt(pose[:, 3:7], rate[:, 3:6], accel[:, 3:6], tilt)
        rot = self.rotation.run(RotationState(), quat, w, wd, cap)
        force = np.full((len(pose), 3), np.nan) if specific_force is None else specific_force
        angle = np.zeros(len(pose)) if tilt is None else tilt.angle_rad
        cue = np.hstack([pose[:, 3:7], rate[:, 3:6], rot.gap_rad[:, None], force, angle[:, None]])
        return ChainResult(np.hstack([pose[:, 0:3], rot.quat]), np.hstack([rate[:, 0:3], rot.rate]), np.hstack([accel[:, 0:3], rot.accel]),
                           cue, washed, rot, cap, quat, w, plan)  # fmt: skip

    def step(self, state: ChainState, sample: CueSample, aircraft: AircraftMotion | None = None,
             plan: Plan | None = None, unwind: bool = False) -> tuple[ChainSample, ChainState]:  # fmt: skip
        """One sample (streaming) and the next state; the cue of `aircraft` when given. The tilt
        from the sample's own specific force (what the chain is fed): by `tilt.tilt_step`, or by
        `receding.receding_step` on the plans it asks for (the sample's `request`; `plan` the one
        asked last, once it has been solved; `unwind`: no plan, the tilt steered out)."""
        out, wstate = self.washout.step(state.washout, sample)
        quat, w, wd, tstate, rstate, angle = out.pose[3:7], out.rate[3:6], out.accel[3:6], state.tilt, state.receding, 0.0
        request, note = None, None
        if self.cueing.mode != "one-to-one":
            felt = felt_one_to_one(quat[None, :], out.accel[None, 0:3], np.array([sample.gravity_m_s2]))[0]
            force = aircraft_to_platform_axes(sample.specific_force_body_m_s2)
            if self.cueing.mode == "tilt":
                d, rate, accel, tstate = tilt_step(state.tilt, felt, force, self.dt_s, self.cueing.tilt)
            else:
                d, rate, accel, rstate, request, note = receding_step(state.receding, felt, force, w, self.dt_s, self.cueing.perceptual,
                                                                      self.cueing.tilt, plan, unwind)  # fmt: skip
            tilt = TiltOffset(d[None, :], rate[None, :], accel[None, :])
            quat, w, wd = (x[0] for x in apply_tilt(quat[None, :], w[None, :], wd[None, :], tilt))
            angle = float(tilt.angle_rad[0])
        cap = self.platform.capability((out.pose[0:3] + self.platform.neutral_m)[None, :], out.rate[None, 0:3])
        rot, rotstate = self.rotation.step(state.rotation, quat, w, wd, cap)
        cue = np.full(CUE_WIDTH, np.nan)
        if aircraft is not None:
            q_ac = platform_quaternion(aircraft.quat[None, :], wstate.yaw0_rad)[0]
            cue[CUE_QUAT] = q_ac if float(q_ac @ rot.quat[0]) >= 0.0 else -q_ac
            cue[CUE_RATE] = aircraft_to_platform_axes(aircraft.rate)
            asked = q_ac if self.cueing.mode == "one-to-one" else (Rotation.from_quat(q_ac, scalar_first=True) * Rotation.from_quat(d, scalar_first=True)).as_quat(scalar_first=True)
            cue[CUE_GAP] = att.geodesic(rot.quat[0], asked)  # from the aircraft as the mode tilts it
            cue[CUE_FORCE] = aircraft_to_platform_axes(aircraft.specific_force)
            cue[CUE_TILT] = angle
        sample_out = ChainSample(np.concatenate([out.pose[0:3], rot.quat[0]]), np.concatenate([out.rate[0:3], rot.rate[0]]),
                                 np.concatenate([out.accel[0:3], rot.accel[0]]), cue, request, note)  # fmt: skip
        return sample_out, ChainState(wstate, rotstate, tstate, rstate)
