"""The real-time outer loop that flies the rig over the UDP link (the only block that reads a clock).

Every control period (50 Hz on the monotonic clock) it takes the newest valid feedback, runs
the controller, turns u into velocity set-points (`setpoints`), passes them through the safety
layer (`safety`, the one place limits are enforced) and sends them. A run goes:
1. connect: STOP packets (they move nothing, and tell the rig where to answer) until
   `healthy_packets` valid feedback packets in a row without FAULT or ESTOP, else abort;
2. enable: HOLD until the rig reports its drives enabled;
3. approach: when the rig is further than the start tolerance from the reference's first pose,
   track a minimum-jerk move to it at `approach_speed_m_s` / `approach_rate_rad_s` (peak) and
   hold it 0.5 s; the flight then continues the controller's state (bumpless transfer);
4. fly: the reference, one row per control period in the run log (the pose columns hold the
   measured pose);
5. stop: the controlled stop (every set-point ramped to zero at its acceleration limit, at most
   0.5 s), then STOP. The same stop ends a run early on: no valid feedback for
   `SafetyParams.watchdog_cycles` periods, a fault, e-stop or watchdog reported by the rig, a
   non-finite command, SIGINT (Ctrl-C) or SIGTERM; the run is then `aborted` with the reason.

Timing: the loop sleeps to 0.3 ms before each deadline and spins the rest, with the garbage
collector off and, where the OS allows it (root or CAP_SYS_NICE), SCHED_FIFO priority. Lateness (wake time
minus deadline) is recorded every period; a deadline is missed when a period starts a whole
period late: the missed periods are skipped, the reference keeps pace with real time, and the
controller is given the elapsed time as its step.
"""

from __future__ import annotations

import contextlib
import gc
import math
import signal
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from smp_flightsim.control.interface import Controller, Measurement, ReferenceSample
from smp_flightsim.hardware.endpoint import Address, Endpoint
from smp_flightsim.hardware.measurement import FeedbackFilter
from smp_flightsim.hardware.priority import realtime_priority
from smp_flightsim.hardware.protocol import Command, DriveStatus, Feedback, Mode, counts_from_joints, decode_feedback, encode_command, motor_rates
from smp_flightsim.hardware.safety import SafetyLimiter, SafetyParams, UnsafeCommand, Watchdog
from smp_flightsim.hardware.setpoints import VelocityIntegrator
from smp_flightsim.loop import pose_to_log
from smp_flightsim.model.plant import LimitFlag
from smp_flightsim.reference import SampledReference
from smp_flightsim.runlog import INDEX, REF_ACCEL_COLUMNS, REF_RATE_COLUMNS, COLUMNS

_SPIN_NS = 300_000
_STATUS_END = ((DriveStatus.STAGE1_LIMIT, LimitFlag.STAGE1_END), (DriveStatus.STAGE2_LIMIT, LimitFlag.STAGE2_END), (DriveStatus.STAGE3_LIMIT, LimitFlag.STAGE3_END))


@dataclass(frozen=True)
class HardwareConfig:
    """How the outer loop reaches and drives the rig (SI)."""

    rig: Address
    control_rate_hz: float = 50.0
    safety: SafetyParams = field(default_factory=SafetyParams)
    connect_timeout_s: float = 3.0
    healthy_packets: int = 5
    approach_speed_m_s: float = 0.02
    approach_rate_rad_s: float = math.radians(5.0)
    start_tolerance_m: float = 0.005
    start_tolerance_rad: float = math.radians(0.5)
    bind_host: str | None = None  # None: 127.0.0.1 for a loopback rig, else every interface
    realtime_priority: bool = True  # ask the OS for SCHED_FIFO while flying (needs root or CAP_SYS_NICE)

    def __post_init__(self) -> None:
        if not (self.control_rate_hz > 0 and math.isfinite(self.control_rate_hz)):
            raise ValueError("control_rate_hz must be positive")
        if not (self.connect_timeout_s > 0 and self.healthy_packets >= 1):
            raise ValueError("connect_timeout_s must be positive and healthy_packets at least 1")
        if not (self.approach_speed_m_s > 0 and self.approach_rate_rad_s > 0):
            raise ValueError("approach speeds must be positive")

    @property
    def rig_text(self) -> str:
        return f"{self.rig[0]}:{self.rig[1]}"

    def local_address(self) -> Address:
        host = self.bind_host if self.bind_host is not None else ("127.0.0.1" if self.rig[0].startswith("127.") else "0.0.0.0")
        return host, 0


class HardwareAbort(RuntimeError):
    """The run stopped early; the message is the reason recorded in the log."""


@dataclass
class LoopStats:
    """Timing of the control periods."""

    period_ns: int
    lateness_ns: list[int] = field(default_factory=list)
    missed_deadlines: int = 0

    def summary(self) -> dict[str, Any]:
        late = np.asarray(self.lateness_ns, dtype=float) * 1e-6
        pct = (lambda p: float(np.percentile(late, p))) if late.size else (lambda p: math.nan)
        return {
            "periods": int(late.size),
            "jitter_p50_ms": pct(50),
            "jitter_p99_ms": pct(99),
            "jitter_max_ms": float(late.max()) if late.size else math.nan,
            "missed_deadlines": self.missed_deadlines,
        }


class RealtimeClock:
    """Deadlines every `period_ns` on the monotonic clock."""

    def __init__(self, period_ns: int, stats: LoopStats) -> None:
        self.period_ns, self.stats = period_ns, stats
        self.next_ns = time.monotonic_ns() + period_ns

    def wait(self) -> int:
        """Sleep until the next deadline; the number of periods it advances (> 1 after a miss)."""
        while (left := self.next_ns - time.monotonic_ns()) > _SPIN_NS:
            time.sleep((left - _SPIN_NS) * 1e-9)
        while time.monotonic_ns() < self.next_ns:
            pass
        late = time.monotonic_ns() - self.next_ns
        self.stats.lateness_ns.append(late)
        periods = 1 + late // self.period_ns
        self.stats.missed_deadlines += periods - 1
        self.next_ns += periods * self.period_ns
        return periods


@dataclass(frozen=True)
class StopReport:
    reason: str | None  # None: the flight ended normally
    ramp_s: float  # from the decision to stop to zero set-points
    confirmed: bool  # the rig reported its drives disabled
    at_s: float  # flight time of the decision (negative: before the flight)

    def as_dict(self) -> dict[str, Any]:
        return {"reason": self.reason, "ramp_s": self.ramp_s, "confirmed_by_rig": self.confirmed, "at_flight_time_s": self.at_s}


@dataclass(frozen=True)
class HardwareRun:
    table: np.ndarray  # (rows, len(COLUMNS)) in log units; the rows flown
    stop: StopReport
    loop: dict[str, Any]
    link: dict[str, int]
    approach_s: float


def minimum_jerk(start: np.ndarray, end: np.ndarray, duration_s: float, t_s: float) -> ReferenceSample:
    """x_d(t) of a minimum-jerk move (zero rate and acceleration at both ends)."""
    tau = min(max(t_s / duration_s, 0.0), 1.0)
    s = tau**3 * (10 - 15 * tau + 6 * tau * tau)
    sd = 30 * tau**2 * (1 - tau) ** 2 / duration_s
    sdd = 60 * tau * (1 - tau) * (1 - 2 * tau) / duration_s**2
    d = end - start
    return ReferenceSample(start + s * d, sd * d, sdd * d)


class _Session:
    """One run's link, sensor stage, safety layer and clock."""

    def __init__(self, config: HardwareConfig, yaw_near_rad: float, should_stop: Callable[[], str | None]) -> None:
        self.config = config
        self.dt = 1.0 / config.control_rate_hz
        self.endpoint: Endpoint[Feedback] = Endpoint(config.local_address(), decode_feedback, peer=config.rig)
        self.filter = FeedbackFilter(config.safety.mechanical, yaw_near_rad=yaw_near_rad)
        self.limiter = SafetyLimiter(config.safety)
        self.watchdog = Watchdog(config.safety.watchdog_cycles)
        self.stats = LoopStats(round(1e9 / config.control_rate_hz))
        self.clock = RealtimeClock(self.stats.period_ns, self.stats)
        self.should_stop = should_stop
        self.sequence = 0
        self.status_flags = 0  # LimitFlag END bits of the limit switches the rig reports
        self.safety_flags = 0  # LimitFlag bits the safety layer set in the last period

    def tick(self) -> tuple[int, bool]:
        """Wait for the next period and take the feedback that arrived; (periods elapsed, fresh)."""
        periods = self.clock.wait()
        packets = self.endpoint.poll()
        for fb in packets:
            self.filter.update(fb)
        return periods, bool(packets)

    def send(self, mode: Mode, joint_rates: np.ndarray) -> np.ndarray:
        self.sequence += 1
        rates = motor_rates(joint_rates, self.config.safety.mechanical)
        cmd = Command(self.sequence, time.monotonic_ns(), mode, tuple(float(r) for r in rates))  # type: ignore[arg-type]
        self.endpoint.send(encode_command(cmd))
        return rates

    def check(self, fresh: bool, watch: bool = True) -> None:
        """HardwareAbort on a stop request, a lost link or a rig reporting trouble."""
        if (why := self.should_stop()) is not None:
            raise HardwareAbort(why)
        if watch and self.watchdog.cycle(fresh):
            n = self.config.safety.watchdog_cycles
            raise HardwareAbort(f"feedback lost: no valid feedback from {self.config.rig_text} for {n} control periods ({n * self.dt * 1e3:.0f} ms)")
        fb = self.filter.last
        if fb is not None and fresh:
            for bit, what in ((DriveStatus.FAULT, "a drive fault"), (DriveStatus.ESTOP, "the emergency stop"), (DriveStatus.WATCHDOG, "its watchdog tripped (no valid command for 100 ms)")):
                if fb.status & bit:
                    raise HardwareAbort(f"the rig reported {what}")
            self.status_flags = 0
            for bit, flag in _STATUS_END:
                if fb.status & bit:
                    self.status_flags |= flag

    def connect(self) -> None:
        healthy, deadline = 0, time.monotonic() + self.config.connect_timeout_s
        while healthy < self.config.healthy_packets:
            if time.monotonic() > deadline:
                c = self.endpoint.counts
                raise HardwareAbort(
                    f"no healthy feedback from {self.config.rig_text} within {self.config.connect_timeout_s:g} s "
                    f"({c['accepted']} valid packets, {self.endpoint.dropped()} dropped)"
                )
            self.send(Mode.STOP, np.zeros(6))
            _, fresh = self.tick()
            self.check(fresh, watch=False)
            fb = self.filter.last
            bad = fb is None or bool(fb.status & (DriveStatus.FAULT | DriveStatus.ESTOP))
            healthy = 0 if (bad or not fresh) else healthy + 1

    def enable(self) -> None:
        deadline = time.monotonic() + self.config.connect_timeout_s
        while True:
            self.send(Mode.HOLD, np.zeros(6))
            _, fresh = self.tick()
            self.check(fresh)
            fb = self.filter.last
            if fb is not None and fb.status & DriveStatus.ENABLED:
                return
            if time.monotonic() > deadline:
                raise HardwareAbort(f"the rig at {self.config.rig_text} did not enable its drives within {self.config.connect_timeout_s:g} s")

    def control_period(self, controller: Controller[Any], state: Any, integrator: VelocityIntegrator, rk: ReferenceSample,
                       t_s: float, step_s: float) -> tuple[Measurement, Any, Any, int, np.ndarray]:  # fmt: skip
        """Measure, run the controller, limit and send its set-points: (measurement, command,
        state, LimitFlag bits the safety layer set, motor set-points sent)."""
        meas = self.filter.measure(t_s, self.safety_flags | self.status_flags)
        cmd, state = controller.step(state, meas, rk, step_s)
        u = np.asarray(cmd.u, dtype=float)
        if u.shape != (6,) or not np.all(np.isfinite(u)):
            raise UnsafeCommand(f"controller {controller.name} returned a non-finite command at t = {t_s:.3f} s")
        safe, self.safety_flags = self.limiter.limit(meas.q, integrator.joint_rates(u, meas.pose, meas.q, self.dt), self.dt)
        integrator.project(safe)
        return meas, cmd, state, self.safety_flags, self.send(Mode.ENABLE, safe)

    def wait_and_check(self) -> int:
        """The next period (how many elapsed), after the checks of `check`."""
        periods, fresh = self.tick()
        self.check(fresh)
        return periods

    def controlled_stop(self, reason: str | None, at_s: float) -> StopReport:
        """Ramp every set-point to zero at its acceleration limit, then STOP (sent three times)."""
        t0 = time.monotonic()
        while not self.limiter.stopped:
            self.send(Mode.ENABLE, self.limiter.stop_ramp(self.dt))
            self.tick()
        ramp = time.monotonic() - t0
        confirmed = False
        for i in range(int(0.5 / self.dt)):
            if i < 3 or not confirmed:
                self.send(Mode.STOP, np.zeros(6))
            _, fresh = self.tick()
            fb = self.filter.last
            if fresh and fb is not None and not fb.status & DriveStatus.ENABLED:
                confirmed = True
                if i >= 2:
                    break
        return StopReport(reason, ramp, confirmed, at_s)


def _log_row(row: np.ndarray, t: float, rk: ReferenceSample, meas: Measurement, u: np.ndarray, dk_hat: Any, sigma: Any, flags: int, qa: np.ndarray) -> None:
    row[0] = t
    for column, value in (("ref_x_m", rk.pose), (REF_RATE_COLUMNS[0], rk.rate), (REF_ACCEL_COLUMNS[0], rk.accel), ("x_m", meas.pose), ("meas_x_m", meas.pose)):
        pose_to_log(row[INDEX[column] : INDEX[column] + 6], value)
    row[INDEX["q1_m"] : INDEX["q1_m"] + 6] = meas.q
    row[INDEX["q1dot_m_s"] : INDEX["q1dot_m_s"] + 6] = meas.qdot
    row[INDEX["u1"] : INDEX["u1"] + 6] = u
    if dk_hat is not None:
        row[INDEX["dk_hat1"] : INDEX["dk_hat1"] + 6] = dk_hat
    if sigma is not None:
        row[INDEX["sigma1"] : INDEX["sigma1"] + 6] = sigma
    row[INDEX["limit_flags"]] = flags
    row[INDEX["qa1_rad_s"] : INDEX["qa1_rad_s"] + 6] = qa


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


def fly_hardware(
    controller: Controller[Any],
    reference: SampledReference,
    config: HardwareConfig,
    on_row: Callable[[np.ndarray], None] | None = None,
) -> HardwareRun:
    """Fly `reference` (absolute, one sample per control period) on the rig; never raises for the
    rig's sake: a run that ends early comes back with `stop.reason` set."""
    _warm_up(controller, reference.at(0), config)
    n = reference.pose.shape[0]
    table = np.full((n, len(COLUMNS)), np.nan)
    with contextlib.ExitStack() as cleanup:
        realtime = realtime_priority() if config.realtime_priority else None
        if realtime is not None:
            cleanup.callback(realtime)
        if gc.isenabled():
            cleanup.callback(gc.enable)
        gc.collect()
        gc.disable()  # a cyclic collection can pause the loop for milliseconds; the loop makes no cycles
        poll_stop, restore = _stop_requests()
        cleanup.callback(restore)
        session = _Session(config, float(reference.pose[0, 5]), poll_stop)  # the clock starts here
        cleanup.callback(session.endpoint.close)
        rows, reason, at_s, approach_s = 0, None, -1.0, 0.0
        try:
            session.connect()
            session.enable()
            approach_s, state, integrator = _approach(session, controller, reference.at(0))
            k, periods, dt = 0, 1, session.dt
            while k < n:
                rk = reference.at(k)
                meas, cmd, state, flags, qa = session.control_period(controller, state, integrator, rk, k * dt, periods * dt)
                _log_row(table[rows], k * dt, rk, meas, np.asarray(cmd.u, dtype=float), cmd.dk_hat, cmd.sigma, flags | meas.limit_flags, qa)
                if on_row is not None:
                    on_row(table[rows])
                rows += 1
                at_s = k * dt
                periods = session.wait_and_check()
                k += periods
        except (HardwareAbort, UnsafeCommand) as exc:
            reason = str(exc)
        except BaseException as exc:  # a bug, or an interrupt outside the handlers: still stop the rig first
            session.controlled_stop(f"{type(exc).__name__}: {exc}", at_s)
            raise
        stop = session.controlled_stop(reason, at_s)
    loop = session.stats.summary() | {"realtime_priority": realtime is not None}
    link = {k: v for k, v in sorted(session.endpoint.counts.items())} | {"feedback_dropped": session.endpoint.dropped()}
    return HardwareRun(table[:rows], stop, loop, link, approach_s)


def _approach(session: _Session, controller: Controller[Any], start: ReferenceSample) -> tuple[float, Any, VelocityIntegrator]:
    """Move slowly to the reference's first pose if the rig is not there, then hold it for 0.5 s.
    Returns the time it took (0 when the rig already is at the start pose), the controller's
    state and the set-point integrator, which the flight continues (bumpless: the controller's
    integrals have settled)."""
    c = session.config
    meas = session.filter.measure(0.0, session.status_flags)
    integrator = VelocityIntegrator(c.safety.mechanical, meas.rate)
    d = start.pose - meas.pose
    dist_m, dist_rad = float(np.linalg.norm(d[0:3])), float(np.max(np.abs(d[3:6])))
    if dist_m <= c.start_tolerance_m and dist_rad <= c.start_tolerance_rad:
        return 0.0, controller.initial_state(meas, start), integrator
    duration = max(1.0, 1.875 * max(dist_m / c.approach_speed_m_s, dist_rad / c.approach_rate_rad_s))
    origin = meas.pose.copy()
    state = controller.initial_state(meas, minimum_jerk(origin, start.pose, duration, 0.0))
    t, periods = 0.0, 1
    while t < duration + 0.5:
        _, _, state, _, _ = session.control_period(controller, state, integrator, minimum_jerk(origin, start.pose, duration, t), t, periods * session.dt)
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
    f.update(Feedback(1, 0, DriveStatus.ENABLED, 0, tuple(int(c) for c in counts_from_joints(q, mech)), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)))  # type: ignore[arg-type]
    meas = f.measure(0.0, 0)
    state = controller.initial_state(meas, ref)
    cmd, _ = controller.step(state, meas, ref, 1.0 / config.control_rate_hz)
    integrator = VelocityIntegrator(mech, meas.rate)
    rates = integrator.joint_rates(np.asarray(cmd.u, dtype=float), meas.pose, meas.q, 1.0 / config.control_rate_hz)
    integrator.project(np.nan_to_num(rates))
    _log_row(np.full(len(COLUMNS), np.nan), 0.0, ref, meas, np.asarray(cmd.u, dtype=float), cmd.dk_hat, cmd.sigma, 0, rates)
