"""Perceptual cueing on a stream (`live --cueing perceptual`): the optimiser on a receding horizon.

Live, the future is not known; it is predicted by holding what the stream says now: the aircraft's
specific force and body rate (platform body axes) and the felt force one to one h, each kept at
its latest value over the horizon (a zero-order hold: a steady manoeuvre, a held turn or climb,
continues as it is; a roll-in is seen only as it happens, one plan at a time). Every
`PerceptualParams.replan_s` the stage asks for a plan (`PlanRequest`) over `horizon_s`, to start
`replan_s` after it is asked: its first knot is held where the plan being followed will then be,
it is warm-started from that plan, and its perception models start where the pilot's are (the
stage runs them on the perceived errors it presents, `perceptual.Vestibular`, carried to the
plan's start on the present errors, held) (`perceptual.plan_horizon`). The solve runs outside the
control loop (`smp_flightsim/live/planner.py`: a worker process; `InlinePlanner` here: at once, on
simulated time, for tests and replays of a stream); the stage never waits for it.

The stage follows the plan through `tilt.steer` toward the plan's tilt `LOOKAHEAD_S` ahead (the
steer's lag at the tilt rate), so the tilt it asks never turns faster than the tilt rule's bounds
(`TiltParams`: 3 deg/s, 6 deg/s^2), whatever a plan holds, and passes on to the rotation stage.
When a plan is late (not there at its start) the previous one is followed on (its knots reach
`horizon_s - replan_s` past the next start); when that too runs out, or a solve fails, the target is
no tilt: the cockpit steers back to one to one's attitude within the same bounds (as it does while
live holds or parks: `unwind`). Each of these is
a `note` (the live run prints it and keeps it in the log's summary); a late plan is used when it
comes.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Protocol

import numpy as np
from scipy.spatial.transform import Rotation

from cueing.perceptual import PerceptualParams, Plan, Vestibular, plan_horizon
from cueing.tilt import TiltParams, TiltState, steer
from smp_flightsim.geometry import attitude as att

LOOKAHEAD_S = 0.25  # the steer trails a target moving at the tilt rate w by w / (2 a): 0.25 s at 3 deg/s, 6 deg/s^2


def horizon_knots(params: PerceptualParams) -> int:
    """How many knots a live plan has (over `horizon_s`, at least two)."""
    return max(2, round(params.horizon_s * params.sample_hz) + 1)


@dataclass(frozen=True)
class PlanRequest:
    """A plan to be solved: its start (s, the stage's time), the tilt at its first knot (4,), the
    predicted signals held over the horizon (3,) each, the warm start on its knots (m, 4) or None,
    and the pilot's vestibular state when it was asked (`replan_s` before the start) and the
    perceived errors then (force, rate)."""

    start_s: float
    first: np.ndarray
    felt: np.ndarray
    force: np.ndarray
    rate: np.ndarray
    warm: np.ndarray | None
    vestibular: Vestibular
    errors: tuple[np.ndarray, np.ndarray]

    def solve(self, params: PerceptualParams) -> Plan:
        """`perceptual.plan_horizon` on this request (the prediction of the module docstring), the
        vestibular state carried to the plan's start on the present errors, held."""
        n = horizon_knots(params)
        felt, force, rate = (np.tile(x, (n, 1)) for x in (self.felt, self.force, self.rate))
        warm = None if self.warm is None else Rotation.from_quat(self.warm, scalar_first=True)
        start = self.vestibular.step(params, *self.errors, params.replan_s)
        return plan_horizon(self.start_s, Rotation.from_quat(self.first, scalar_first=True), start, felt, force, rate, warm, params)


@dataclass(frozen=True)
class RecedingState:
    """The stage between samples: the tilt as steered, the stage's time (s: dt per sample from 0),
    the plan followed (knot times, knots (m, 4); None before the first), a plan received before
    its start, the start of the plan asked and not yet received, when the next is asked, and
    whether that plan's lateness was already noted."""

    steer: TiltState = field(default_factory=TiltState.level)
    vestibular: Vestibular | None = None  # the perception models run on what was presented (None before the first sample)
    t_s: float = 0.0
    plan: tuple[np.ndarray, np.ndarray] | None = None
    waiting: Plan | None = None
    asked_s: float | None = None
    next_s: float = 0.0
    late_noted: bool = False


def _plan_at(knot_s: np.ndarray, knot_q: np.ndarray, t_s: np.ndarray) -> np.ndarray:
    """(n, 4) the plan's tilt at t_s: between neighbouring knots the geodesic at a constant rate
    (slerp), held past its ends. Written on the attitude kernels rather than scipy's `Slerp`, which
    builds an interpolant of every knot per call: 0.65 ms of a 2.8 ms stage step, measured."""
    out = np.empty((len(t_s), 4))
    rel, phi = np.empty(4), np.empty(3)
    for j, t in enumerate(np.clip(t_s, knot_s[0], knot_s[-1])):
        i = min(max(int(np.searchsorted(knot_s, t, side="right")) - 1, 0), len(knot_s) - 2)
        s = (t - knot_s[i]) / (knot_s[i + 1] - knot_s[i])
        att.conj_mul_into(knot_q[i], knot_q[i + 1], rel)
        att.log_into(rel, phi)
        att.step_into(knot_q[i], s * phi, out[j])
    return out


def receding_step(state: RecedingState, felt: np.ndarray, force: np.ndarray, rate: np.ndarray, dt_s: float, params: PerceptualParams,
                  bounds: TiltParams, received: Plan | None = None, unwind: bool = False
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, RecedingState, PlanRequest | None, str | None]:  # fmt: skip
    """One sample: `received` the plan asked last (when it has come), the signals now (3,) each
    (platform body axes); the tilt D (4,), its body rate and acceleration (3,), the next state, a
    plan to ask for (None most samples) and a note (module docstring) or None. With `unwind` (the
    aircraft is not being followed: live's hold and park) no plan is followed or asked and D steers
    to no tilt: a tilt about the felt force changes nothing felt, so no plan would take it back."""
    t, notes = state.t_s, []
    s = state
    if unwind:
        d, w_d, a_d, steered = steer(s.steer, Rotation.identity(), dt_s, bounds)
        return d, w_d, a_d, RecedingState(steer=steered, t_s=t + dt_s, next_s=t + dt_s), None, None
    if received is not None and (s.asked_s is None or abs(float(received.knot_s[0]) - s.asked_s) > 1e-9):
        received = None  # a plan asked before an unwind: not the one awaited
    if received is not None:
        s = replace(s, asked_s=None)
        if received.solved:
            s = replace(s, waiting=received)
        else:
            notes.append(f"perceptual plan at {received.knot_s[0]:.1f} s: the solver failed ({received.status}); following the previous plan")
    if s.waiting is not None and s.waiting.knot_s[0] <= t + 0.5 * dt_s:
        w = s.waiting
        s = replace(s, plan=(w.knot_s, w.knots.as_quat(scalar_first=True)), waiting=None)
    if s.asked_s is not None and t >= s.asked_s + 0.5 * dt_s and not s.late_noted:
        notes.append(f"perceptual plan for {s.asked_s:.1f} s is late: following the previous plan")
        s = replace(s, late_noted=True)
    if s.plan is not None and t + LOOKAHEAD_S > s.plan[0][-1]:
        notes.append("perceptual plans ran out (late or failed): steering back to one to one")
        s = replace(s, plan=None)
    target = Rotation.identity() if s.plan is None else Rotation.from_quat(_plan_at(*s.plan, np.array([t + LOOKAHEAD_S]))[0], scalar_first=True)
    d, w_d, a_d, steered = steer(s.steer, target, dt_s, bounds)
    tilt = Rotation.from_quat(d, scalar_first=True)
    errors = (tilt.inv().apply(felt) - force, tilt.inv().apply(rate) + w_d - rate)
    vestibular = Vestibular.settled(params, errors[0]) if s.vestibular is None else s.vestibular
    request = None
    if s.asked_s is None and t >= s.next_s - 0.5 * dt_s:
        start = t + params.replan_s
        knots = start + np.arange(horizon_knots(params)) / params.sample_hz
        if s.plan is not None and s.plan[0][0] <= start <= s.plan[0][-1]:
            warm = _plan_at(*s.plan, knots)
            first = warm[0]
        else:
            warm, first = None, d
        request = PlanRequest(start, first, felt.copy(), force.copy(), rate.copy(), warm, vestibular, errors)
        s = replace(s, asked_s=start, next_s=t + params.replan_s, late_noted=False)
    note = "; ".join(notes) or None
    return d, w_d, a_d, replace(s, steer=steered, t_s=t + dt_s, vestibular=vestibular.step(params, *errors, dt_s)), request, note


class Planner(Protocol):
    """Where the plans are solved: `submit` a request (one at a time), `poll` for its plan (once;
    None until it is solved), `close` when done."""

    def submit(self, request: PlanRequest) -> None: ...

    def poll(self) -> Plan | None: ...

    def close(self) -> None: ...


class InlinePlanner:
    """Solves each request at once, in the caller (simulated time: a run replays bit-exactly; each
    plan is there before its start). `submit` a request, `poll` for the plan once."""

    def __init__(self, params: PerceptualParams) -> None:
        self.params = params
        self._done: Plan | None = None

    def submit(self, request: PlanRequest) -> None:
        self._done = request.solve(self.params)

    def poll(self) -> Plan | None:
        done, self._done = self._done, None
        return done

    def close(self) -> None:
        """Nothing to release."""

