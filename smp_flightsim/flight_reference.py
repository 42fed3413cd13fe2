"""A flight's platform reference: the trajectory resampled onto the control grid and washed out.

The trajectory (JSBSim's rate) is resampled by linear interpolation (quaternions renormalised;
held before the first sample) and washed out sample by sample; the resulting x_d, x_d_dot,
x_d_ddot (translation about neutral) drive the closed loop. `ReferenceBuilder` does this piece by
piece as a flight arrives, with the same numbers as over the whole recording at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from aircraft.trajectory import FlightTrajectory, quaternion_to_matrix
from cueing.limits import TranslationLimits
from cueing.washout import CueSeries, Washout, WashoutParams, WashoutResult, WashoutState
from smp_flightsim.loop import control_times, substeps
from smp_flightsim.model.params import MechanicalParams, MotionCapability
from smp_flightsim.model.workspace import inscribed_box


def platform_limits(mech: MechanicalParams = MechanicalParams(), table: MotionCapability = MotionCapability()) -> TranslationLimits:
    """The washout's workspace: the box inscribed in the reachable workspace (not Table II's
    unreachable Y), and Table II's velocity and acceleration limits."""
    return TranslationLimits(inscribed_box(mech), table.max_velocity_m_s, table.max_acceleration_m_s2)


@dataclass(frozen=True)
class TabulatedReference:
    """x_d on a time grid (translation about neutral), as the loop's `ReferenceTrajectory`."""

    time_s: np.ndarray
    pose: np.ndarray
    rate: np.ndarray
    accel: np.ndarray

    def offsets(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if len(t_s) == len(self.time_s) and np.allclose(t_s, self.time_s, rtol=0, atol=1e-9):
            return self.pose, self.rate, self.accel
        cols = lambda a: np.column_stack([np.interp(t_s, self.time_s, a[:, i]) for i in range(6)])  # noqa: E731
        return cols(self.pose), cols(self.rate), cols(self.accel)


def cue_series(tr: FlightTrajectory, t_s: np.ndarray) -> CueSeries:
    """The trajectory resampled at t_s (linear interpolation; held before the first sample)."""
    lin = lambda a: np.column_stack([np.interp(t_s, tr.time_s, a[:, i]) for i in range(a.shape[1])])  # noqa: E731
    q = lin(tr.quaternion_wxyz)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    r = quaternion_to_matrix(q)
    f, eu, er = lin(tr.specific_force_body_m_s2), lin(tr.euler_rad), lin(tr.euler_rates_rad_s)
    ea = lin(tr.euler_accelerations())
    g = np.interp(t_s, tr.time_s, tr.gravity_m_s2)
    return CueSeries(r, f, g, eu, er, ea)


@dataclass(frozen=True)
class ReferencePiece:
    """The platform reference at control steps start .. start + len(time_s) - 1, and the
    trajectory piece it came from."""

    start: int
    time_s: np.ndarray  # (m,)
    pose: np.ndarray  # (m, 6) translation about neutral
    rate: np.ndarray
    accel: np.ndarray
    washout_state: WashoutState  # after these steps
    trajectory: FlightTrajectory


class ReferenceBuilder:
    """The platform reference from consecutive trajectory pieces. A piece gives the control
    steps up to its last sample (all the remaining ones for the last piece), interpolated between
    the previous piece's last sample and its own and washed out from the state the previous piece
    left, so the pieces of a flight give the numbers of the whole flight at once."""

    def __init__(self, params: WashoutParams, duration_s: float, control_rate_hz: float = 50.0, plant_rate_hz: float = 1000.0) -> None:
        self.time_s = control_times(duration_s, control_rate_hz, plant_rate_hz)
        if not len(self.time_s):
            raise ValueError("the flight is shorter than one control step")
        self.washout = Washout(params, platform_limits(), substeps(plant_rate_hz, control_rate_hz) / plant_rate_hz)
        self._state: WashoutState | None = None
        self._tail: FlightTrajectory | None = None  # the previous piece's last sample
        self._next = 0  # the first control step not given yet

    def add(self, piece: FlightTrajectory, last: bool = False) -> ReferencePiece:
        window = piece if self._tail is None else FlightTrajectory.concatenate([self._tail, piece])
        end = len(self.time_s) if last else int(np.searchsorted(self.time_s, window.time_s[-1], side="right"))
        t = self.time_s[self._next : max(end, self._next)]
        cues = cue_series(window, t)
        if self._state is None:
            self._state = self.washout.initial_state(cues.sample(0))
        res = self.washout.run(self._state, cues)
        out = ReferencePiece(self._next, t, res.pose, res.rate, res.accel, res.final_state, piece)
        self._state, self._next = res.final_state, self._next + len(t)
        self._tail = piece.rows(slice(-1, None))
        return out


def reference_from_trajectory(
    tr: FlightTrajectory, params: WashoutParams, duration_s: float, control_rate_hz: float = 50.0, plant_rate_hz: float = 1000.0
) -> tuple[WashoutResult, TabulatedReference]:
    """Wash out a whole flight trajectory onto the control grid: the platform reference."""
    p = ReferenceBuilder(params, duration_s, control_rate_hz, plant_rate_hz).add(tr, last=True)
    return WashoutResult(p.pose, p.rate, p.accel, p.washout_state), TabulatedReference(p.time_s, p.pose, p.rate, p.accel)
