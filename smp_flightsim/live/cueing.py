"""The cueing chain on a telemetry stream: the platform reference one control period at a time,
causally, with the supervisor that parks the platform when telemetry stops and resumes it.

Per control period at time t (s, the live loop's clock; packets' arrival times on the same clock):
1. **The aircraft now** (`AircraftTrack`): the newest accepted packet's attitude (rebuilt from its
   Euler angles, body -> NED), body rates (from its Euler rates), specific force; its attitude
   carried forward to t by its body rate (q exp(omega (t - t_arrival)), at most
   `LiveParams.extrapolate_max_s`): the reference moves smoothly between packets at any sender
   rate instead of in steps, and the wait for the next control period is not added to the cue's
   delay. The body acceleration (the controller's feed-forward) is the difference of successive
   packets' rates over the sender's period (`AircraftTrack.update`). The reference can only know
   the aircraft's motion when its packet arrives: a step in the aircraft's rate reaches it up to
   one sender period late (offline, `flight` interpolates between samples and sees it coming).
2. **The supervisor** chooses what the chain is fed (`Mode`):
   - WAITING: no telemetry yet; the platform stays at its park pose (neutral position, level,
     facing the base's X).
   - LIVE: the aircraft.
   - HOLD: no packet for `loss_timeout_s`: the attitude input freezes where it was and the
     translation input is zero inertial acceleration; the rotation stage brings the platform to
     rest within the drives' limits and the washout's high-pass returns the translation to neutral.
   - PARKING: after `hold_s` of hold, a minimum-jerk move along the geodesic to the park attitude
     (zero rate and acceleration at both ends, peak rate `move_rate_rad_s`, at least
     `move_min_s`), still through the rotation stage.
   - PARKED: once the input's move is over and the reference is at the park pose and still
     (`parked_*`; the rotation stage may still be on its way when the aircraft outran the
     platform). The telemetry gate is released (a restarted simulator may take over).
   - RESUMING: `resume_packets` packets in a row after a loss (or at the start), or a packet whose
     attitude lies more than `jump_angle_rad` from where the track predicted it (a simulator's
     reset or trim, bad data): the input blends from where it was to the live aircraft by decaying
     the offset between them, q = q_aircraft(t) exp((1 - w) phi_0), phi_0 = log(q_aircraft(t0)^-1
     q_from), and the inertial acceleration w a_aircraft, w rising by the minimum-jerk law over
     max(`move_min_s`, 1.875 |phi_0| / `move_rate_rad_s`). Then LIVE.
   A park request (Ctrl-C, SIGTERM) moves to PARKING from any mode and ignores telemetry after it.
3. **The cueing chain** on that input, one sample at a time (`cueing.chain.CueChain.step`, the
   chain `fly` runs on a whole flight): the washout (translation high-passed, attitude one to one),
   the tilt with `--cueing tilt` or `perceptual` (on what the chain is fed: while parked or holding,
   gravity alone, so the tilt unwinds at its rate and PARKED waits for it; the perceptual mode
   steers its tilt out there too, and while LIVE or RESUMING follows plans on a receding horizon, `cueing.receding`, solved by the planner handed in: a worker process live,
   `InlinePlanner` by default; its late or failed plans are `notes`), and the rotation stage (the
   capability at the washout's stage positions): the reference never asks the platform for more
   than the stage allows.

The aircraft's own attitude (after the washout's frame change), its body rates and the cue gap to
the reference are reported beside it while it is known (LIVE and RESUMING), NaN otherwise.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

from cueing.chain import CUE_WIDTH, AircraftMotion, ChainState, CueChain, Cueing, Platform
from cueing.receding import InlinePlanner, Planner
from cueing.rotation import FeasibilityParams
from cueing.washout import CueSample, WashoutParams
from smp_flightsim.control.interface import ReferenceSample
from smp_flightsim.geometry import attitude as att
from smp_flightsim.live.telemetry import Arrival
from smp_flightsim.realtime.motion import minimum_jerk

GRAVITY_M_S2 = 9.80665
PERIOD_HISTORY = 15  # arrival intervals the sender's period is the median of
MIN_INTERVAL_S = 1.0 / 500.0  # arrival intervals below this are packets read together (a stall), not the sender's period
_DOWN = np.array([0.0, 0.0, 1.0])


class Mode(IntEnum):
    WAITING = 0
    LIVE = 1
    HOLD = 2
    PARKING = 3
    PARKED = 4
    RESUMING = 5


@dataclass(frozen=True)
class LiveParams:
    """The supervisor's and the track's settings (s, rad, rad/s, m): `jump_angle_rad`, how far a
    packet's attitude may lie from where the track predicted it before the supervisor blends to it
    as after a loss (a reset, a trim, bad data); `accel_max_rad_s2` bounds the estimated body
    acceleration (an aircraft's stays well below); `parked_*`, how near the park pose and how
    still the platform's reference must be for the park to be over."""

    loss_timeout_s: float = 0.25
    hold_s: float = 1.0
    resume_packets: int = 10
    move_rate_rad_s: float = math.radians(30.0)
    move_min_s: float = 2.0
    extrapolate_max_s: float = 0.25
    jump_angle_rad: float = math.radians(2.0)
    accel_max_rad_s2: float = 20.0
    parked_angle_rad: float = math.radians(0.5)
    parked_rate_rad_s: float = math.radians(0.5)
    parked_offset_m: float = 0.01

    def __post_init__(self) -> None:
        if not (self.loss_timeout_s > 0 and self.hold_s >= 0 and self.resume_packets >= 1 and self.move_rate_rad_s > 0 and self.move_min_s > 0
                and self.extrapolate_max_s >= 0 and self.jump_angle_rad > 0 and self.accel_max_rad_s2 > 0 and self.parked_angle_rad > 0
                and self.parked_rate_rad_s > 0 and self.parked_offset_m > 0):  # fmt: skip
            raise ValueError("live parameters: timeouts, rates and times must be positive (hold and extrapolation may be 0)")


@dataclass(frozen=True)
class AircraftNow:
    """The aircraft at one instant, in its own conventions (body -> NED, FRD; SI)."""

    quat: np.ndarray  # (4,) w, x, y, z
    rate: np.ndarray  # (3,) p, q, r
    accel: np.ndarray  # (3,) their derivative
    specific_force: np.ndarray  # (3,) at the pilot, body axes


class AircraftTrack:
    """The newest packet and what follows from it (module docstring, 1)."""

    def __init__(self, params: LiveParams) -> None:
        self.params = params
        self.last_s: float | None = None  # arrival of the newest packet (s)
        self._quat = np.array([1.0, 0.0, 0.0, 0.0])
        self._rate, self._accel, self._force = np.zeros(3), np.zeros(3), np.zeros(3)
        self._intervals: deque[float] = deque(maxlen=PERIOD_HISTORY)

    def period_s(self) -> float | None:
        """The sender's period: the median of the recent arrival intervals (None before two packets)."""
        return float(np.median(self._intervals)) if self._intervals else None

    def update(self, t_s: float, quat: np.ndarray, rate: np.ndarray, force: np.ndarray) -> float:
        """A packet that arrived at t_s; returns how far (rad) its attitude lies from where the
        track predicted it (0 for the first). The body acceleration is the change of rate over
        the sender's periods since the last packet: its median period (intervals under
        `MIN_INTERVAL_S`, packets read together after a stall, left out) times the whole number
        of periods the interval spans, at least `MIN_INTERVAL_S`; bounded by `accel_max_rad_s2`."""
        deviation = 0.0
        if self.last_s is not None:
            deviation = att.geodesic(self.at(t_s).quat, quat)
            gap = t_s - self.last_s
            if gap >= MIN_INTERVAL_S:
                self._intervals.append(gap)
            period = self.period_s() or max(gap, MIN_INTERVAL_S)
            dt = max(max(round(gap / period), 1) * period, MIN_INTERVAL_S)
            accel = (rate - self._rate) / dt
            norm = float(np.linalg.norm(accel))
            self._accel = accel if norm <= self.params.accel_max_rad_s2 else accel * (self.params.accel_max_rad_s2 / norm)
        if float(quat @ self._quat) < 0.0:
            quat = -quat
        self.last_s, self._quat, self._rate, self._force = t_s, quat, rate, force
        return deviation

    def at(self, t_s: float) -> AircraftNow:
        """The aircraft at t_s (after the newest packet): carried forward by its rate and
        acceleration (omega + alpha h; the attitude turned by omega h + alpha h^2 / 2)."""
        h = min(max(t_s - (self.last_s or t_s), 0.0), self.params.extrapolate_max_s)
        q = np.empty(4)
        att.step_into(self._quat, self._rate * h + 0.5 * self._accel * h * h, q)
        return AircraftNow(q, self._rate + self._accel * h, self._accel.copy(), self._force.copy())


@dataclass(frozen=True)
class LiveReference:
    """One period's platform reference (absolute pose (7,), twist and its derivative (6,)), what
    the aircraft did (`cueing.chain.CUE_WIDTH`, NaN while it is unknown) and the mode."""

    sample: ReferenceSample
    cue: np.ndarray
    mode: Mode


@dataclass(frozen=True)
class CueingNote:
    """What the cueing stage said at t_s (a late or failed perceptual plan, and what it follows)."""

    t_s: float
    text: str

    def as_dict(self) -> dict[str, object]:
        return {"t_s": self.t_s, "note": self.text}


@dataclass(frozen=True)
class ModeChange:
    t_s: float
    mode: Mode
    reason: str

    def as_dict(self) -> dict[str, object]:
        return {"t_s": self.t_s, "mode": self.mode.name.lower(), "reason": self.reason}


def _geodesic_step(q_from: np.ndarray, q_to: np.ndarray) -> np.ndarray:
    """The body-frame rotation vector phi with q_to = q_from exp(phi), the short way round."""
    rel, phi = np.empty(4), np.empty(3)
    att.conj_mul_into(q_from, q_to, rel)
    att.log_into(rel, phi)
    return phi


@dataclass
class _Move:
    """A blend or a move starting at t0 over duration_s (minimum-jerk time law)."""

    t0_s: float
    duration_s: float
    q_from: np.ndarray
    phi: np.ndarray = field(default_factory=lambda: np.zeros(3))  # the park move's rotation, or the resume's offset phi_0


class LiveCueing:
    """The chain of the module docstring for one control period dt_s; `step` once a period."""

    def __init__(self, dt_s: float, washout: WashoutParams, platform: Platform, params: LiveParams = LiveParams(),
                 feasibility: FeasibilityParams = FeasibilityParams(), cueing: Cueing = Cueing(), planner: Planner | None = None) -> None:  # fmt: skip
        self.dt_s, self.params = dt_s, params
        self.chain = CueChain(washout, platform, dt_s, feasibility, cueing)
        self.planner = planner if planner is not None or cueing.mode != "perceptual" else InlinePlanner(cueing.perceptual)
        self.notes: list[CueingNote] = []  # the perceptual stage's late or failed plans
        self.track = AircraftTrack(params)
        self.neutral = np.concatenate([platform.neutral_m, [1.0, 0.0, 0.0, 0.0]])  # the park pose: neutral, level
        self.mode = Mode.WAITING
        self.events: list[ModeChange] = []
        self.park_requested: str | None = None
        self.released = False  # set when the platform parks after a loss (the gate may take a new sender)
        self._healthy = 0
        self._state: ChainState | None = None
        self._park_quat = np.array([1.0, 0.0, 0.0, 0.0])  # the input (aircraft frame) that puts the platform level
        self._input = self._park_quat.copy()  # the last attitude fed to the chain (aircraft frame)
        self._input_rate = np.zeros(3)
        self._move: _Move | None = None
        self._last_t = 0.0
        self._out = (self.neutral.copy(), np.zeros(6))  # the last reference: pose, twist

    def park_sample(self) -> ReferenceSample:
        """The park pose (neutral position, level, facing the base's X), at rest."""
        pose = self.neutral.copy()
        pose[3:7] = (1.0, 0.0, 0.0, 0.0)
        return ReferenceSample(pose, np.zeros(6), np.zeros(6))

    @property
    def finished(self) -> bool:
        """Parked after a park request."""
        return self.park_requested is not None and self.mode in (Mode.PARKED, Mode.WAITING)

    def request_park(self, reason: str) -> None:
        """Park now and stay parked (Ctrl-C, SIGTERM, the end of a timed run)."""
        if self.park_requested is None:
            self.park_requested = reason
            if self.mode not in (Mode.WAITING, Mode.PARKED, Mode.PARKING):
                self._start_park(self._last_t, f"park requested: {reason}")

    def _at_park(self) -> bool:
        """Whether the last reference is at the park pose and still (the rotation stage may still
        be on its way after the input's move has ended, when the aircraft outran the platform)."""
        p, (pose, rate) = self.params, self._out
        return (att.geodesic(pose[3:7], np.array([1.0, 0.0, 0.0, 0.0])) <= p.parked_angle_rad and float(np.linalg.norm(rate[3:6])) <= p.parked_rate_rad_s
                and float(np.linalg.norm(pose[0:3] - self.neutral[0:3])) <= p.parked_offset_m)  # fmt: skip

    def _change(self, t_s: float, mode: Mode, reason: str) -> None:
        self.mode = mode
        self.events.append(ModeChange(t_s, mode, reason))

    def _start_park(self, t_s: float, reason: str) -> None:
        phi = _geodesic_step(self._input, self._park_quat)
        self._move = _Move(t_s, self._move_s(float(np.linalg.norm(phi))), self._input.copy(), phi)
        self._change(t_s, Mode.PARKING, reason)

    def _move_s(self, angle_rad: float) -> float:
        """A park or resume move's duration for a rotation of angle_rad (minimum-jerk: peak rate 1.875 angle / T)."""
        return max(self.params.move_min_s, 1.875 * angle_rad / self.params.move_rate_rad_s)

    def _start_resume(self, t_s: float, aircraft: AircraftNow, why: str) -> None:
        """Blend from the input now to the aircraft: the offset phi_0 = log(q_ac(t0)* q_from) is
        decayed, q = q_ac(t) exp((1 - w) phi_0), so the blend never changes its way round."""
        phi0 = _geodesic_step(aircraft.quat, self._input)
        self._move = _Move(t_s, self._move_s(float(np.linalg.norm(phi0))), self._input.copy(), phi0)
        self._change(t_s, Mode.RESUMING, f"{why}; blending to the aircraft over {self._move.duration_s:.1f} s")

    def _supervise(self, arrivals: list[Arrival], t_s: float, t0_ns: int) -> None:
        p = self.params
        jumped = 0.0
        for a in arrivals:
            ta = (a.arrival_ns - t0_ns) * 1e-9
            gap = math.inf if self.track.last_s is None else ta - self.track.last_s
            self._healthy = self._healthy + 1 if gap <= p.loss_timeout_s else 1
            s = a.sample
            jumped = max(jumped, self.track.update(ta, s.quaternion(), s.body_rates_rad_s(), np.asarray(s.specific_force_body_m_s2, dtype=np.float64)))
        since = math.inf if self.track.last_s is None else t_s - self.track.last_s
        live = since <= p.loss_timeout_s
        if not live:
            self._healthy = 0
        ready = live and self._healthy >= p.resume_packets and self.park_requested is None
        m = self.mode
        if m == Mode.WAITING and ready:
            first = self.track.at(t_s)
            r = np.empty((3, 3))
            att.matrix_into(first.quat, r)
            self._state = self.chain.initial_state(CueSample(r, first.specific_force, GRAVITY_M_S2, first.rate, first.accel))
            yaw0 = self._state.washout.yaw0_rad
            self._park_quat = np.array([math.cos(0.5 * yaw0), 0.0, 0.0, math.sin(0.5 * yaw0)])  # Rz(psi_0): the platform level
            self._input = self._park_quat.copy()
            self._start_resume(t_s, first, f"telemetry: {self._healthy} packets in a row")
        elif m in (Mode.LIVE, Mode.RESUMING) and live and jumped > p.jump_angle_rad:
            self._start_resume(t_s, self.track.at(t_s), f"the aircraft's attitude jumped {math.degrees(jumped):.1f} deg (a reset, a trim or bad data)")
        elif m in (Mode.LIVE, Mode.RESUMING) and not live:
            self._move = None
            self._change(t_s, Mode.HOLD, f"telemetry lost: no valid packet for {since * 1e3:.0f} ms (limit {p.loss_timeout_s * 1e3:.0f} ms)")
        elif m in (Mode.HOLD, Mode.PARKING, Mode.PARKED) and ready:
            self._start_resume(t_s, self.track.at(t_s), f"telemetry: {self._healthy} packets in a row")
        elif m == Mode.HOLD and t_s - self.events[-1].t_s >= p.hold_s:
            self._start_park(t_s, f"telemetry still lost after {p.hold_s:g} s of hold: parking")
        elif m == Mode.PARKING and self._move is not None and t_s - self._move.t0_s >= self._move.duration_s and self._at_park():
            self._move = None
            self._change(t_s, Mode.PARKED, "parked")
            self.released = True
        elif m == Mode.RESUMING and self._move is not None and t_s - self._move.t0_s >= self._move.duration_s:
            self._move = None
            self._change(t_s, Mode.LIVE, "following the aircraft")

    def _chain_input(self, t_s: float) -> tuple[CueSample, np.ndarray, AircraftNow | None]:
        """What the washout is fed now (aircraft frames; its attitude as a quaternion too), and
        the aircraft when it is known."""
        m, dt = self.mode, self.dt_s
        known = self.track.at(t_s) if m in (Mode.LIVE, Mode.RESUMING) else None
        q, rate, accel = self._input.copy(), np.zeros(3), np.zeros(3)
        inertial = np.zeros(3)
        if m == Mode.LIVE and known is not None:
            q, rate, accel = known.quat, known.rate, known.accel
            r = np.empty((3, 3))
            att.matrix_into(q, r)
            return CueSample(r, known.specific_force, GRAVITY_M_S2, rate, accel), q, known
        if m == Mode.PARKING and self._move is not None:
            s, sd, sdd = minimum_jerk(self._move.duration_s, t_s - self._move.t0_s)
            att.step_into(self._move.q_from, s * self._move.phi, q)
            rate, accel = sd * self._move.phi, sdd * self._move.phi
        elif m == Mode.PARKED:
            q = self._park_quat.copy()
        elif m == Mode.RESUMING and self._move is not None and known is not None:
            w = minimum_jerk(self._move.duration_s, t_s - self._move.t0_s)[0]
            att.step_into(known.quat, (1.0 - w) * self._move.phi, q)
            rate = _geodesic_step(self._input, q) / dt
            accel = (rate - self._input_rate) / dt
            r = np.empty((3, 3))
            att.matrix_into(known.quat, r)
            inertial = w * (r @ known.specific_force + GRAVITY_M_S2 * _DOWN)
        r = np.empty((3, 3))
        att.matrix_into(q, r)
        return CueSample(r, r.T @ (inertial - GRAVITY_M_S2 * _DOWN), GRAVITY_M_S2, rate, accel), q, known

    def step(self, arrivals: list[Arrival], t_s: float, t0_ns: int) -> LiveReference:
        """The reference for the period at t_s, given the packets accepted since the last call
        (their arrival times in ns on the clock whose t = 0 is t0_ns)."""
        self._last_t = t_s
        self._supervise(arrivals, t_s, t0_ns)
        if self._state is None:  # WAITING: hold the park pose
            return LiveReference(self.park_sample(), np.full(CUE_WIDTH, np.nan), self.mode)
        sample, q_in, known = self._chain_input(t_s)
        self._input_rate = sample.body_rates_rad_s.copy()
        self._input = q_in if float(q_in @ self._input) >= 0.0 else -q_in
        aircraft = None if known is None else AircraftMotion(known.quat, known.rate, known.specific_force)
        plan = None if self.planner is None else self.planner.poll()
        out, self._state = self.chain.step(self._state, sample, aircraft, plan, unwind=self.mode in (Mode.HOLD, Mode.PARKING, Mode.PARKED))
        if out.request is not None and self.planner is not None:
            self.planner.submit(out.request)
        if out.note is not None:
            self.notes.append(CueingNote(t_s, out.note))
        pose = out.pose.copy()
        pose[0:3] += self.neutral[0:3]
        self._out = (pose, out.rate)
        return LiveReference(ReferenceSample(pose, out.rate, out.accel), out.cue, self.mode)
