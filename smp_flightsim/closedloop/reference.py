"""Reference trajectories: the desired pose, twist and twist rate on the control grid.

A reference gives, on a time grid, the pose [P0 offset from the neutral point (m), quaternion
(absolute, body -> base)], the twist [P0_dot (m/s), omega_d (rad/s, desired body axes)] and its
derivative [P0_ddot, omega_d_dot]; `sample` adds the neutral position and checks it. The analytic
references of the scenarios (`Hold`, `Sinusoid`, `Multisine`) are written, as the paper writes them, on
[X, Y, Z, roll, pitch, yaw] with exact derivatives, and turned into that form at this edge
(`from_euler`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from aircraft.trajectory import continuous
from cueing.chain import CUE_FORCE, CUE_WIDTH
from smp_flightsim.control.interface import ReferenceSample
from smp_flightsim.geometry import attitude as att

Vec6 = tuple[float, float, float, float, float, float]
ZERO6: Vec6 = (0.0,) * 6


class ReferenceTrajectory(Protocol):
    """Anything that yields the pose (n, 7), twist (n, 6) and its derivative (n, 6) on a time grid
    (translation as offsets from neutral)."""

    def offsets(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        ...




@runtime_checkable
class CuedTrajectory(Protocol):
    """A reference made from an aircraft's motion, which also yields on a time grid what the
    aircraft did (n, `cueing.chain.CUE_WIDTH`): its attitude after the frame change (w, x, y, z), its body rates
    (rad/s), the cue gap (rad, the geodesic angle between it and the reference) and its specific
    force at the pilot (m/s^2, gravity included, in the platform's body axes; NaN where unknown);
    None when it has none."""

    def cue_at(self, t_s: np.ndarray) -> np.ndarray | None:
        ...


def from_euler(pose: np.ndarray, rate: np.ndarray, accel: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The reference form of a trajectory on [X, Y, Z, roll, pitch, yaw] (n, 6) with its first two
    derivatives (SI): quaternions (sign-continuous), body rates E eta_dot, E eta_ddot + E_dot eta_dot."""
    pose, rate, accel = (np.ascontiguousarray(a, dtype=np.float64) for a in (pose, rate, accel))
    quat = att.quaternions_from_euler(np.ascontiguousarray(pose[:, 3:6]))
    w, wd = att.body_rates_series(np.ascontiguousarray(pose[:, 3:6]), np.ascontiguousarray(rate[:, 3:6]), np.ascontiguousarray(accel[:, 3:6]))
    return np.hstack([pose[:, 0:3], quat]), np.hstack([rate[:, 0:3], w]), np.hstack([accel[:, 0:3], wd])


@dataclass(frozen=True)
class Hold:
    """A constant pose [X, Y, Z, roll, pitch, yaw] (m, rad) from t = 0 (a step when the rig starts elsewhere)."""

    pose: Vec6 = ZERO6

    def offsets(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        n = len(t_s)
        z = np.zeros((n, 6))
        return from_euler(np.tile(np.asarray(self.pose, dtype=np.float64), (n, 1)), z, z)


@dataclass(frozen=True)
class Sinusoid:
    """[X, Y, Z, roll, pitch, yaw] = offset + amplitude sin(2 pi f t + phase), per axis (m, rad)."""

    amplitude: Vec6
    frequency_hz: float
    phase_rad: Vec6 = ZERO6
    offset: Vec6 = ZERO6

    def __post_init__(self) -> None:
        if not (self.frequency_hz > 0 and math.isfinite(self.frequency_hz)):
            raise ValueError("Sinusoid.frequency_hz must be positive")

    def offsets(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        w = 2 * math.pi * self.frequency_hz
        a = np.asarray(self.amplitude, dtype=np.float64)
        arg = w * t_s[:, None] + np.asarray(self.phase_rad, dtype=np.float64)
        pose = np.asarray(self.offset, dtype=np.float64) + a * np.sin(arg)
        return from_euler(pose, a * w * np.cos(arg), -a * w * w * np.sin(arg))


@dataclass(frozen=True)
class Multisine:
    """[X, Y, Z, roll, pitch, yaw] = offset + w(t) sum_k a_k sin(2 pi f_k t + phi_k) per axis (m, rad):
    a sum of sines per axis (`lines[axis]` = ((f_k Hz, a_k), ...)) under the taper w(t), a raised
    cosine from 0 to 1 over the first `taper_s` and back to 0 over the last `taper_s` of
    `duration_s` (the rig starts and ends at rest on the offset). The phases are Schroeder's,
    phi_k = -pi k (k - 1) / K over each axis' K lines, which keep the sum's peak low for its power
    (Schroeder, IEEE Trans. Inf. Theory 16(1), 1970), unless an axis has its own in `phases_rad`."""

    lines: tuple[tuple[tuple[float, float], ...], ...]  # six axes
    duration_s: float
    taper_s: float
    offset: Vec6 = ZERO6
    phases_rad: tuple[tuple[float, ...], ...] | None = None

    def __post_init__(self) -> None:
        if len(self.lines) != 6:
            raise ValueError("Multisine.lines needs six axes")
        if not (self.duration_s > 0 and math.isfinite(self.duration_s) and 0 <= 2 * self.taper_s <= self.duration_s):
            raise ValueError("Multisine needs a finite duration_s > 0 and 0 <= taper_s <= duration_s / 2")
        for axis in self.lines:
            for f, a in axis:
                if not (f > 0 and math.isfinite(f) and math.isfinite(a)):
                    raise ValueError("a Multisine line needs a frequency > 0 and a finite amplitude")
        if self.phases_rad is not None and any(len(p) not in (0, len(a)) for p, a in zip(self.phases_rad, self.lines, strict=True)):
            raise ValueError("Multisine.phases_rad needs one phase per line of an axis (or none: Schroeder's)")

    def phases(self, axis: int) -> np.ndarray:
        if self.phases_rad is not None and self.phases_rad[axis]:
            return np.asarray(self.phases_rad[axis], dtype=np.float64)
        k = np.arange(1, len(self.lines[axis]) + 1)
        return -np.pi * k * (k - 1) / max(len(k), 1)

    def _taper(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """w, w_dot, w_ddot at t."""
        one, zero = np.ones_like(t), np.zeros_like(t)
        if self.taper_s == 0:
            return one, zero, zero
        w, wd, wdd = one.copy(), zero.copy(), zero.copy()
        c = math.pi / self.taper_s
        for edge, sign in ((t < self.taper_s, 1.0), (t > self.duration_s - self.taper_s, -1.0)):
            x = np.clip(t[edge] if sign > 0 else self.duration_s - t[edge], 0.0, self.taper_s)
            w[edge] = 0.5 * (1 - np.cos(c * x))
            wd[edge] = sign * 0.5 * c * np.sin(c * x)
            wdd[edge] = 0.5 * c * c * np.cos(c * x)
        after = t >= self.duration_s
        w[after], wd[after], wdd[after] = 0.0, 0.0, 0.0
        return w, wd, wdd

    def offsets(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.asarray(t_s, dtype=np.float64)
        w, wd, wdd = self._taper(t)
        pose = np.tile(np.asarray(self.offset, dtype=np.float64), (len(t), 1))
        rate, accel = np.zeros_like(pose), np.zeros_like(pose)
        for i, axis in enumerate(self.lines):
            if not axis:
                continue
            f = np.array([line[0] for line in axis])
            a = np.array([line[1] for line in axis])
            om = 2 * np.pi * f
            arg = om * t[:, None] + self.phases(i)
            s0 = np.sin(arg) @ a
            s1 = np.cos(arg) @ (a * om)
            s2 = -(np.sin(arg) @ (a * om * om))
            pose[:, i] += w * s0
            rate[:, i] = wd * s0 + w * s1
            accel[:, i] = wdd * s0 + 2 * wd * s1 + w * s2
        return from_euler(pose, rate, accel)


@dataclass(frozen=True)
class SampledReference:
    """The reference on the control grid, absolute (base frame): pose (n, 7), rate and accel (n, 6);
    `cue` (n, `cueing.chain.CUE_WIDTH`) what the aircraft did, when it comes from one (`CuedTrajectory`)."""

    pose: np.ndarray
    rate: np.ndarray
    accel: np.ndarray
    cue: np.ndarray | None = None

    def at(self, k: int) -> ReferenceSample:
        return ReferenceSample(self.pose[k], self.rate[k], self.accel[k])


def sample(reference: ReferenceTrajectory, t_s: np.ndarray, neutral: np.ndarray) -> SampledReference:
    """Evaluate `reference` on t_s and shift its translation to the neutral point; ValueError for a
    non-finite reference or one whose quaternions are not unit."""
    pose, rate, accel = reference.offsets(t_s)
    pose = np.array(pose, dtype=np.float64)
    pose[:, 0:3] += neutral[0:3]
    if not (np.all(np.isfinite(pose)) and np.all(np.isfinite(rate)) and np.all(np.isfinite(accel))):
        raise ValueError("reference trajectory is not finite")
    if pose.shape[1] != 7 or np.any(np.abs(np.linalg.norm(pose[:, 3:7], axis=1) - 1.0) > 1e-9):
        raise ValueError("reference attitude must be unit quaternions")
    pose[:, 3:7] = continuous(pose[:, 3:7])
    cue = reference.cue_at(t_s) if isinstance(reference, CuedTrajectory) else None
    if cue is not None and (cue.shape != (len(t_s), CUE_WIDTH) or not np.all(np.isfinite(cue[:, : CUE_FORCE.start]))
                            or not np.all(np.isnan(cue[:, CUE_FORCE]).all(axis=1) | np.isfinite(cue[:, CUE_FORCE]).all(axis=1))):  # fmt: skip
        raise ValueError("the reference's aircraft motion (cue) is not finite (its specific force may only be unknown, NaN) or has the wrong shape")
    return SampledReference(pose, np.ascontiguousarray(rate, dtype=np.float64), np.ascontiguousarray(accel, dtype=np.float64), cue)
