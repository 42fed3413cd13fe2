"""The SMP as the cueing sees it: the washout's workspace (`platform_limits`) and the rotation
stage's capability along a translation (`rotation_capability`), from the platform's model, handed
to the cueing chain (`platform_chain`). Cueing itself knows no platform (`cueing`).
"""

from __future__ import annotations

from functools import partial

import numpy as np

from cueing.chain import CueChain, Cueing, Platform
from cueing.limits import TranslationLimits
from cueing.rotation import FeasibilityParams, RotationCapability
from cueing.washout import WashoutParams
from smp_flightsim.model.capability import wheel_rate_maps
from smp_flightsim.model.params import MechanicalParams, MotionCapability
from smp_flightsim.model.plant import neutral_pose
from smp_flightsim.model.workspace import inscribed_box

TRANSLATION_SHARE = (0.3, 0.3, 0.5)  # of Table II's X, Y, Z velocity given to the washout (`platform_limits`)


def platform_limits(mech: MechanicalParams = MechanicalParams(), table: MotionCapability = MotionCapability()) -> TranslationLimits:
    """The washout's workspace: the box inscribed in the reachable workspace (not Table II's
    unreachable Y), Table II's acceleration limits, and a share of its velocity limits.

    Moving the stages rolls the sphere over its wheels (the coupling C of Eq. 1b: 1.33 rad/s of
    pitch per m/s of X at mid-travel, docs/paper-notes.md, The coupling N_T), so holding the attitude while translating takes
    wheel rate: at Table II's 0.5 m/s of X, all of the wheels' 600 deg/s. The washout gets
    `TRANSLATION_SHARE` of it: 30 % of the X and Y velocity (about 11 deg/s of the wheels' roughly
    32-37 deg/s of roll and pitch, the rest left for the rotation the aircraft asks for), and half
    of Z's (Z couples into no rotation, but Table II's 0.57 m/s holds only at the stages' far end;
    at mid-travel they give 0.30 m/s). Measured with DOB-SMC on the rig preset, seeds 0-5, attitude
    e_Max with Table II's full velocities / these shares: loop 0.42-0.77 / 0.36-0.50 deg, slow
    roll 5.1-5.5 / 0.42-0.53 deg (the wheels saturate when the Y translation adds to the roll)."""
    v = tuple(s * v for s, v in zip(TRANSLATION_SHARE, table.max_velocity_m_s))
    return TranslationLimits(inscribed_box(mech), v, table.max_acceleration_m_s2)  # type: ignore[arg-type]


def rotation_capability(mech: MechanicalParams, position_m: np.ndarray, velocity_m_s: np.ndarray) -> RotationCapability:
    """The rotation stage's capability along the cockpit positions (n, 3) (absolute, base frame, m)
    and velocities (n, 3) (m/s) of a translation reference: the wheels' rate map
    (`model.capability`), Table I's wheel rate and the wheels' share of the motor acceleration
    (`MechanicalParams.joint_accel_limits`). ValueError when a position is outside the workspace."""
    amap, boff = wheel_rate_maps(mech, position_m, velocity_m_s)
    return RotationCapability(amap, boff, mech.joint_rate_limits()[3:6].copy(), mech.joint_accel_limits()[3:6].copy())


def smp_platform(mech: MechanicalParams = MechanicalParams()) -> Platform:
    """The SMP as the cueing chain takes it: `platform_limits`, the neutral position, `rotation_capability`."""
    return Platform(platform_limits(mech), neutral_pose(mech)[0:3], partial(rotation_capability, mech))


def platform_chain(washout: WashoutParams, dt_s: float, feasibility: FeasibilityParams = FeasibilityParams(),
                   mech: MechanicalParams = MechanicalParams(), cueing: Cueing = Cueing()) -> CueChain:  # fmt: skip
    """The cueing chain for the SMP (`cueing.chain`), one control period dt_s, the attitude cued by `cueing`."""
    return CueChain(washout, smp_platform(mech), dt_s, feasibility, cueing)
