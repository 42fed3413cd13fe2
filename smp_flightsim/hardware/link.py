"""The outer loop that flies the rig over the UDP link (the only block that keeps a clock).

Every control period (50 Hz) it takes the newest valid feedback, runs the controller, turns u
into velocity set-points (`setpoints`), passes them through the safety layer (`safety`, the one
place limits are enforced) and sends them. A run goes:
1. connect (`session.Session.connect`: the handshake with the rig's key, or the protocol
   version found, then healthy feedback). A version-1 rig reports ZYX Euler angles, singular at
   pitch +/-90 deg: a flight whose reference (or the approach to it) comes within
   `attitude.EULER_MARGIN_RAD` (5 deg) of pitch +/-90 deg is refused there, before its drives are
   enabled;
2. enable (`session.Session.enable`): HOLD until the rig reports its drives enabled;
3. approach: when the rig is further than the start tolerance (distance, and geodesic angle)
   from the reference's first pose, a minimum-jerk move to it (`Approach`: position along the
   straight line, attitude along the geodesic) at `approach_speed_m_s` / `approach_rate_rad_s`
   (peak), held 0.5 s; the flight then continues the controller's state (bumpless transfer);
4. fly: the reference, one row per control period in the run log (written as the simulated
   loop writes them, `runlog.rows.record`; the true-pose and twist columns hold the measured
   ones, `dk1..6` are NaN, `qa1..6` are the motor set-points sent);
5. stop: the session's controlled stop (`session.Session.controlled_stop`). The same stop ends a
   run early on: no valid feedback for `SafetyParams.watchdog_cycles` periods, a fault, e-stop or
   watchdog reported by the rig, a non-finite command, SIGINT (Ctrl-C) or SIGTERM; the run is
   then `aborted` with the reason.

Time: the loop's clock is a parameter (`Clock`), and everything that reads time reads it (the
connect and enable deadlines, the commands' send time, the stop's ramp time). `RealtimeClock`
keeps the deadlines on the monotonic clock: it sleeps to 0.3 ms before each deadline and spins
the rest, with the garbage collector off and, where the OS allows it (root or CAP_SYS_NICE),
SCHED_FIFO priority. Lateness (wake time minus deadline) is recorded every period; a deadline is
missed when a period starts a whole period late: the missed periods are skipped, the reference
keeps pace with real time, and the controller is given the elapsed time as its step.
`lockstep.LockstepClock` instead runs an in-process emulator for each period on simulated time.
"""

from __future__ import annotations

import contextlib
import gc
import math
import signal
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from smp_flightsim.closedloop.reference import SampledReference
from smp_flightsim.control.interface import Controller, Measurement, ReferenceSample
from smp_flightsim.geometry import attitude as att
from smp_flightsim.hardware.config import HardwareConfig
from smp_flightsim.hardware.endpoint import Transport
from smp_flightsim.hardware.measurement import FeedbackFilter
from smp_flightsim.hardware.protocol import DriveStatus, Feedback, counts_from_joints
from smp_flightsim.hardware.safety import UnsafeCommand
from smp_flightsim.hardware.session import AuthenticationFailed, HardwareAbort, Session, StopReport
from smp_flightsim.hardware.setpoints import VelocityIntegrator
from smp_flightsim.model.plant import neutral_pose
from smp_flightsim.realtime.clock import Clock, RealtimeClock
from smp_flightsim.realtime.motion import minimum_jerk
from smp_flightsim.realtime.priority import realtime_priority
from smp_flightsim.runlog.columns import COLUMNS, INDEX
from smp_flightsim.runlog.rows import AT, record, reference_table

_QA = INDEX["qa1_rad_s"]
_NAN6 = np.full(6, np.nan)


@dataclass(frozen=True)
class HardwareRun:
    """One run on the rig: the rows flown, how it stopped, the loop's timing and the link's counts."""

    table: np.ndarray  # (rows, len(COLUMNS)) in log units; the rows flown
    stop: StopReport
    loop: dict[str, Any]
    link: dict[str, int]
    approach_s: float
    protocol: int | None  # the version the rig spoke (None: no valid feedback)
    authentication_failed: bool = False  # the rig refused the key (`AuthenticationFailed`)


@dataclass(frozen=True)
class Approach:
    """A minimum-jerk move from the pose `origin` to `target` (7,): the position along the straight
    line, the attitude along the geodesic q(s) = q_0 exp(s phi), phi = log(q_0* q_target), one time
    law s(t) for both. phi is the same vector in every body frame along the way (a rotation about
    phi leaves phi fixed), so the body rate is s_dot phi and its derivative s_ddot phi."""

    origin: np.ndarray  # (7,); its quaternion on the target's side, so the move ends exactly on target
    target: np.ndarray  # (7,)
    rotation: np.ndarray  # (3,) phi, rad
    duration_s: float

    @staticmethod
    def plan(origin: np.ndarray, target: np.ndarray, config: HardwareConfig) -> Approach | None:
        """The move from origin to target at the config's approach speeds, or None when origin is
        within the start tolerance of target."""
        start = np.array(origin, dtype=np.float64)
        goal = np.array(target, dtype=np.float64)
        if float(np.dot(start[3:7], goal[3:7])) < 0.0:
            start[3:7] = -start[3:7]
        rel, phi = np.empty(4), np.empty(3)
        att.conj_mul_into(start[3:7], goal[3:7], rel)
        angle = att.log_into(rel, phi)
        dist = float(np.linalg.norm(goal[0:3] - start[0:3]))
        if dist <= config.start_tolerance_m and angle <= config.start_tolerance_rad:
            return None
        duration = max(1.0, 1.875 * max(dist / config.approach_speed_m_s, angle / config.approach_rate_rad_s))
        return Approach(start, goal, phi, duration)

    def at(self, t_s: float) -> ReferenceSample:
        s, sd, sdd = minimum_jerk(self.duration_s, t_s)
        d = self.target[0:3] - self.origin[0:3]
        pose = np.empty(7)
        pose[0:3] = self.origin[0:3] + s * d
        att.step_into(self.origin[3:7], s * self.rotation, pose[3:7])
        return ReferenceSample(pose, np.concatenate([sd * d, sd * self.rotation]), np.concatenate([sdd * d, sdd * self.rotation]))

    def attitudes(self, n: int) -> np.ndarray:
        """(n, 4) quaternions evenly spaced along the geodesic, both ends included."""
        out = np.empty((n, 4))
        for i, s in enumerate(np.linspace(0.0, 1.0, n)):
            att.step_into(self.origin[3:7], s * self.rotation, out[i])
        return out


class ReferenceFeed(Protocol):
    """The reference period by period: `start` is where the rig is brought before the flight,
    `row(k)` period k's sample and its log row (time and reference cells filled; the loop writes
    the rest), None once the flight is over; `attitudes` every attitude the flight will ask for
    when that is known in advance (a version-1 rig's check), else None (such a flight is refused
    on a version-1 rig). `commanded(now_ns)` is called once period k's command has gone out."""

    def start(self) -> ReferenceSample: ...

    def row(self, k: int) -> tuple[ReferenceSample, np.ndarray] | None: ...

    def attitudes(self) -> np.ndarray | None: ...

    def commanded(self, now_ns: int) -> None: ...


class SampledFeed:
    """A `ReferenceFeed` over a reference sampled in advance, one sample per period dt_s."""

    def __init__(self, reference: SampledReference, dt_s: float) -> None:
        self.reference = reference
        n = reference.pose.shape[0]
        self.table, _ = reference_table(np.arange(n) * dt_s, reference.pose, reference.rate, reference.accel, reference.cue)

    def start(self) -> ReferenceSample:
        return self.reference.at(0)

    def row(self, k: int) -> tuple[ReferenceSample, np.ndarray] | None:
        return (self.reference.at(k), self.table[k]) if k < len(self.table) else None

    def attitudes(self) -> np.ndarray:
        return self.reference.pose[:, 3:7]

    def commanded(self, now_ns: int) -> None:
        pass


def v1_refusal(attitudes: np.ndarray | None, approach: Approach | None, dt_s: float) -> str | None:
    """Why a version-1 rig must not fly this (its Euler-angle feedback is singular at pitch
    +/-90 deg), or None: the reference's attitudes (n, 4) or the approach come within
    `attitude.EULER_MARGIN_RAD` of it, or the attitudes are not known in advance (None: a live flight)."""
    limit = math.pi / 2 - att.EULER_MARGIN_RAD
    why = "the rig speaks protocol version 1 (ZYX Euler-angle attitude, singular at pitch +/-90 deg)"
    if approach is not None and (p := att.nearest_vertical(approach.attitudes(200))[1]) >= limit:
        return f"{why} and the approach to the flight's start passes pitch {math.degrees(p):.1f} deg (limit {math.degrees(limit):g}): refused"
    if attitudes is None:
        return f"{why} and this flight's attitudes are not known in advance (a live flight may pass the vertical): refused"
    k, p = att.nearest_vertical(attitudes)
    if p >= limit:
        return f"{why} and this flight reaches pitch {math.degrees(p):.1f} deg at t = {k * dt_s:.2f} s (limit {math.degrees(limit):g}): refused"
    return None


def _log_row(row: np.ndarray, near: np.ndarray, meas: Measurement, cmd: Any, flags: int, qa: np.ndarray) -> None:
    """The platform's and the command's cells of one row (the reference's are in it): as the
    simulated loop writes them, with the measured pose and twist as the true ones, the true
    Delta_K unknown (NaN), and the motor set-points sent as the motor rates."""
    dk_hat = _NAN6 if cmd.dk_hat is None else cmd.dk_hat
    sigma = _NAN6 if cmd.sigma is None else cmd.sigma
    # the motor cells get the set-points below, whatever record writes there
    if record(AT, row, near, meas.pose, meas.rate, meas.pose, meas.rate, meas.q, meas.qdot, cmd.u, dk_hat, sigma, flags, _NAN6, _NAN6) != 0:
        raise UnsafeCommand(f"non-finite measurement at t = {row[0]:.3f} s")
    row[_QA : _QA + 6] = qa


def _stop_requests() -> tuple[Callable[[], str | None], Callable[[], None]]:
    """(poll, restore): SIGINT and SIGTERM become a stop request while the loop runs (main thread only)."""
    got: list[str] = []
    if threading.current_thread() is not threading.main_thread():
        return (lambda: None), (lambda: None)
    handler = lambda signum, _frame: got.append(f"interrupted by {signal.Signals(signum).name}")  # noqa: E731
    previous = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}

    def restore() -> None:
        for s, h in previous.items():
            signal.signal(s, h)

    return (lambda: got[0] if got else None), restore


def run_on_rig(
    controller: Controller[Any],
    reference: SampledReference | ReferenceFeed,
    config: HardwareConfig,
    on_row: Callable[[np.ndarray], None] | None = None,
    clock: Callable[[int], Clock] = RealtimeClock,
    transport: Transport | None = None,
    stop_requests: Callable[[], str | None] | None = None,
) -> HardwareRun:
    """Fly `reference` (absolute, one sample per control period, or a `ReferenceFeed` that makes
    them as the flight goes) on the rig; never raises for the rig's sake: a run that ends early
    comes back with `stop.reason` set. `clock` makes the loop's clock from the period (ns) when the
    session starts; `transport` stands in for the UDP socket. `stop_requests` replaces the
    SIGINT / SIGTERM handlers the loop installs (a reason stops the run at once)."""
    dt = 1.0 / config.control_rate_hz
    feed = SampledFeed(reference, dt) if isinstance(reference, SampledReference) else reference
    _warm_up(controller, feed.start(), config)
    flown: list[np.ndarray] = []
    with contextlib.ExitStack() as cleanup:
        realtime = realtime_priority() if config.realtime_priority else None
        if realtime is not None:
            cleanup.callback(realtime)
        if gc.isenabled():
            cleanup.callback(gc.enable)
        gc.collect()
        gc.disable()  # a cyclic collection can pause the loop for milliseconds; the loop makes no cycles
        if stop_requests is None:
            stop_requests, restore = _stop_requests()
            cleanup.callback(restore)
        session = Session(config, stop_requests, clock, transport)
        cleanup.callback(session.endpoint.close)
        reason, at_s, approach_s, auth_failed = None, -1.0, 0.0, False
        try:
            session.connect()
            start = feed.start()
            if session.version == 1:
                origin = session.filter.measure(0.0, 0).pose
                if (why := v1_refusal(feed.attitudes(), Approach.plan(origin, start.pose, config), dt)) is not None:
                    raise HardwareAbort(why)
            session.enable()
            approach_s, state, integrator = _approach(session, controller, start)
            near = np.tile(att.euler_series(np.ascontiguousarray(start.pose[None, 3:7]), np.zeros(3))[0], (2, 1))
            k, periods = 0, 1
            while (got := feed.row(k)) is not None:
                rk, row = got
                meas, cmd, state, flags, qa = session.control_period(controller, state, integrator, rk, k * dt, periods * dt)
                feed.commanded(session.clock.now_ns())
                _log_row(row, near, meas, cmd, flags | meas.limit_flags, qa)
                flown.append(row)
                if on_row is not None:
                    on_row(row)
                at_s = k * dt
                periods = session.wait_and_check()
                k += periods
        except (HardwareAbort, UnsafeCommand) as exc:
            reason, auth_failed = str(exc), isinstance(exc, AuthenticationFailed)
        except BaseException as exc:  # a bug, or an interrupt outside the handlers: still stop the rig first
            session.controlled_stop(f"{type(exc).__name__}: {exc}", at_s)
            raise
        stop = session.controlled_stop(reason, at_s)
    loop = session.clock.stats.summary() | {"realtime_priority": realtime is not None}
    link = {k: v for k, v in sorted(session.endpoint.counts.items())} | {"feedback_dropped": session.endpoint.dropped()}
    table = np.array(flown) if flown else np.zeros((0, len(COLUMNS)))
    return HardwareRun(table, stop, loop, link, approach_s, session.version, auth_failed)


def _approach(session: Session, controller: Controller[Any], start: ReferenceSample) -> tuple[float, Any, VelocityIntegrator]:
    """Move slowly to the reference's first pose if the rig is not there, then hold it for 0.5 s.
    Returns the time it took (0 when the rig already is at the start pose), the controller's
    state and the set-point integrator, which the flight continues (bumpless: the controller's
    integrals have settled)."""
    meas = session.filter.measure(0.0, session.status_flags)
    integrator = VelocityIntegrator(session.config.safety.mechanical, meas.rate)
    move = Approach.plan(meas.pose, start.pose, session.config)
    if move is None:
        return 0.0, controller.initial_state(meas, start), integrator
    state = controller.initial_state(meas, move.at(0.0))
    t, periods = 0.0, 1
    while t < move.duration_s + 0.5:
        _, _, state, _, _ = session.control_period(controller, state, integrator, move.at(t), t, periods * session.dt)
        periods = session.wait_and_check()
        t += periods * session.dt
    return t, state, integrator


def _warm_up(controller: Controller[Any], ref: ReferenceSample, config: HardwareConfig) -> None:
    """Run every compiled function of a control period once before the clock starts (loading
    numba's cache on first use takes seconds, which would trip both watchdogs)."""
    mech = config.safety.mechanical
    f = FeedbackFilter(mech)
    q = np.zeros(6)
    q[0:3] = 0.5 * (mech.stage_min_m + mech.stage_max_m)
    f.update(Feedback(1, 0, DriveStatus.ENABLED, 0, tuple(int(c) for c in counts_from_joints(q, mech)), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0)))  # type: ignore[arg-type]
    meas = f.measure(0.0, 0)
    state = controller.initial_state(meas, ref)
    cmd, _ = controller.step(state, meas, ref, 1.0 / config.control_rate_hz)
    integrator = VelocityIntegrator(mech, meas.rate)
    rates = integrator.joint_rates(np.asarray(cmd.u, dtype=float), meas.pose, meas.q, 1.0 / config.control_rate_hz)
    integrator.project(np.nan_to_num(rates))
    tilted = neutral_pose(mech)
    tilted[3:7] = (0.0, 1.0, 0.0, 0.0)
    move = Approach.plan(tilted, ref.pose, config)
    if move is not None:
        move.at(0.5 * move.duration_s)
    v1_refusal(np.tile(ref.pose[3:7], (2, 1)), move, 1.0)
    table, near = reference_table(np.zeros(1), ref.pose[None, :], ref.rate[None, :], ref.accel[None, :])
    _log_row(table[0], near, meas, cmd, 0, np.nan_to_num(rates))
