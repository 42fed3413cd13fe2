"""The cueing chain: aircraft motion -> the platform's reference, one chain in two forms.

The washout (`washout`: translation high-passed within the workspace, the attitude one to one), then
the rotation stage (`rotation`: the attitude made feasible for the platform's angular capability at
the stage positions the translation takes), and beside the reference what the aircraft did (the cue,
`CUE_*`). `CueChain.run` takes a whole recording at once (`fly`, `replay`: batch); `step` one sample
(`live`: streaming), through the same washout and rotation stage (each `step` is its `run` on one
sample). The platform is handed in (`Platform`): this package knows no platform.

The cue, (n, `CUE_WIDTH`) in the platform's frames: the aircraft's attitude (w, x, y, z, body -> base,
after the washout's frame change), its body rates (rad/s), the cue gap (rad) and its specific force at
the pilot (m/s^2, gravity included, body axes; NaN where unknown). In `run` the aircraft is the input,
and the gap is the rotation stage's own (the way round it turns, 0 while locked on the aircraft); in
`step` the input may be a blend toward the aircraft (live's supervisor), so the aircraft is given
beside it and its gap is the geodesic angle from the reference (at most 180 deg).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from cueing.limits import TranslationLimits
from cueing.rotation import FeasibilityParams, FeasibleRotation, RotationCapability, RotationResult, RotationState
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
from smp_flightsim.geometry import attitude as att

CUE_WIDTH = 11
CUE_QUAT = slice(0, 4)  # the aircraft's attitude, platform frames
CUE_RATE = slice(4, 7)  # its body rates (rad/s)
CUE_GAP = 7  # the cue gap (rad)
CUE_FORCE = slice(8, 11)  # its specific force at the pilot (m/s^2; NaN: unknown)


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
    a recording that was washed out elsewhere, `make_feasible`) and the capability it was under."""

    pose: np.ndarray
    rate: np.ndarray
    accel: np.ndarray
    cue: np.ndarray
    washout: WashoutResult | None
    rotation: RotationResult
    capability: RotationCapability


@dataclass(frozen=True)
class ChainSample:
    """One sample through the chain (`step`): pose (7,) (translation about neutral), twist and its
    derivative (6,), and the cue (`CUE_WIDTH`,), NaN where no aircraft was given."""

    pose: np.ndarray
    rate: np.ndarray
    accel: np.ndarray
    cue: np.ndarray


@dataclass(frozen=True)
class ChainState:
    washout: WashoutState
    rotation: RotationState


@dataclass(frozen=True)
class AircraftMotion:
    """The aircraft at one instant in its own conventions (body -> NED, forward-right-down; SI)."""

    quat: np.ndarray  # (4,) w, x, y, z
    rate: np.ndarray  # (3,) p, q, r
    specific_force: np.ndarray  # (3,) at the pilot, body axes


class CueChain:
    """The chain of the module docstring for one sample period dt_s (stateless; state is explicit)."""

    def __init__(self, washout: WashoutParams, platform: Platform, dt_s: float, feasibility: FeasibilityParams = FeasibilityParams()) -> None:
        self.platform = platform
        self.washout = Washout(washout, platform.limits, dt_s)
        self.rotation = FeasibleRotation(feasibility, dt_s)

    def initial_state(self, first: CueSample) -> ChainState:
        """The state before the first sample (the washout's heading offset taken from it)."""
        return ChainState(self.washout.initial_state(first), RotationState())

    def run(self, series: CueSeries, specific_force_known: bool = True) -> ChainResult:
        """A whole recording from the initial state; the cue's specific force is the aircraft's
        (NaN where `specific_force_known` is False: a flight log that had none)."""
        res = run_batch(self.washout, series)
        force = aircraft_to_platform_axes(series.specific_force_body_m_s2) if specific_force_known else None
        return self.make_feasible(res.pose, res.rate, res.accel, force, res)

    def make_feasible(self, pose: np.ndarray, rate: np.ndarray, accel: np.ndarray, specific_force: np.ndarray | None = None,
                      washed: WashoutResult | None = None) -> ChainResult:  # fmt: skip
        """The rotation stage over a washed-out recording (pose (n, 7) about neutral with the
        aircraft's attitude one to one, twist and its derivative (n, 6)): its translation, and its
        attitude made feasible at the stage positions the translation takes; the aircraft's
        specific force (n, 3) in the platform's body axes beside it (NaN when not given)."""
        cap = self.platform.capability(pose[:, 0:3] + self.platform.neutral_m, rate[:, 0:3])
        rot = self.rotation.run(RotationState(), pose[:, 3:7], rate[:, 3:6], accel[:, 3:6], cap)
        force = np.full((len(pose), 3), np.nan) if specific_force is None else specific_force
        cue = np.hstack([pose[:, 3:7], rate[:, 3:6], rot.gap_rad[:, None], force])
        return ChainResult(np.hstack([pose[:, 0:3], rot.quat]), np.hstack([rate[:, 0:3], rot.rate]), np.hstack([accel[:, 0:3], rot.accel]),
                           cue, washed, rot, cap)  # fmt: skip

    def step(self, state: ChainState, sample: CueSample, aircraft: AircraftMotion | None = None) -> tuple[ChainSample, ChainState]:
        """One sample (streaming) and the next state; the cue of `aircraft` when given."""
        out, wstate = self.washout.step(state.washout, sample)
        cap = self.platform.capability((out.pose[0:3] + self.platform.neutral_m)[None, :], out.rate[None, 0:3])
        rot, rstate = self.rotation.step(state.rotation, out.pose[3:7], out.rate[3:6], out.accel[3:6], cap)
        cue = np.full(CUE_WIDTH, np.nan)
        if aircraft is not None:
            q_ac = platform_quaternion(aircraft.quat[None, :], wstate.yaw0_rad)[0]
            cue[CUE_QUAT] = q_ac if float(q_ac @ rot.quat[0]) >= 0.0 else -q_ac
            cue[CUE_RATE] = aircraft_to_platform_axes(aircraft.rate)
            cue[CUE_GAP] = att.geodesic(rot.quat[0], q_ac)
            cue[CUE_FORCE] = aircraft_to_platform_axes(aircraft.specific_force)
        sample_out = ChainSample(np.concatenate([out.pose[0:3], rot.quat[0]]), np.concatenate([out.rate[0:3], rot.rate[0]]),
                                 np.concatenate([out.accel[0:3], rot.accel[0]]), cue)  # fmt: skip
        return sample_out, ChainState(wstate, rstate)
