"""The session with the rig over the UDP link: connect, enable, one control period, the checks
after each and the controlled stop (`link.run_on_rig` runs them in order).
1. connect: with the rig's key (`HardwareConfig.key`), the handshake first (`hardware.auth`: one
   HELLO, sent again every `hello_interval_s` until the rig's WELCOME opens a session; two
   REJECTs, the rig holding another key, end the run with `AuthenticationFailed` before anything
   is enabled),
   then every packet both ways is version 3 of that session; without a key, STOP packets (they
   move nothing, and tell the rig where to answer) in protocol versions 2 and 1 alternately
   until the first valid feedback says which one the rig speaks (from then on only that one,
   both ways). Then STOP until `healthy_packets` valid feedback packets in a row without FAULT
   or ESTOP, else abort;
2. enable: HOLD until the rig reports its drives enabled;
3. every period (`control_period`): measure, run the controller, limit its set-points and send
   them; then (`check`) a stop request, no valid feedback for `SafetyParams.watchdog_cycles`
   periods, a fault, e-stop or watchdog reported by the rig end the run (`HardwareAbort`, its
   message the reason);
4. stop: the controlled stop (every set-point ramped to zero at its acceleration limit, at most
   0.5 s), then STOP.
The session's clock (made from the period when the session starts) is the only time it reads:
the connect and enable deadlines, the commands' send time, the stop's ramp time.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from smp_flightsim.control.interface import Controller, Measurement, ReferenceSample
from smp_flightsim.hardware.auth import REJECT_MAGIC, WELCOME_MAGIC, ClientHandshake, Rejected, key_id, magic_of
from smp_flightsim.hardware.config import HardwareConfig
from smp_flightsim.hardware.endpoint import Endpoint, Transport
from smp_flightsim.hardware.measurement import FeedbackFilter
from smp_flightsim.hardware.protocol import (
    VERSION,
    VERSION_AUTH,
    VERSIONS,
    Command,
    DriveStatus,
    Feedback,
    Mode,
    ProtocolError,
    SessionKeys,
    decode_feedback,
    encode_command,
    motor_rates,
)
from smp_flightsim.hardware.safety import SafetyLimiter, UnsafeCommand, Watchdog
from smp_flightsim.hardware.setpoints import VelocityIntegrator
from smp_flightsim.model.plant import LimitFlag
from smp_flightsim.realtime.clock import Clock

_STATUS_END = ((DriveStatus.STAGE1_LIMIT, LimitFlag.STAGE1_END), (DriveStatus.STAGE2_LIMIT, LimitFlag.STAGE2_END), (DriveStatus.STAGE3_LIMIT, LimitFlag.STAGE3_END))


class HardwareAbort(RuntimeError):
    """The run stopped early; the message is the reason recorded in the log."""


class AuthenticationFailed(HardwareAbort):
    """The rig refused this key (it holds another): nothing was enabled."""


@dataclass(frozen=True)
class StopReport:
    """How a run stopped (the sidecar's `stop`)."""

    reason: str | None  # None: the flight ended normally
    ramp_s: float  # from the decision to stop to zero set-points
    confirmed: bool  # the rig reported its drives disabled
    at_s: float  # flight time of the decision (negative: before the flight)

    def as_dict(self) -> dict[str, Any]:
        return {"reason": self.reason, "ramp_s": self.ramp_s, "confirmed_by_rig": self.confirmed, "at_flight_time_s": self.at_s}


class Session:
    """One run's link, sensor stage, safety layer and clock."""

    def __init__(
        self, config: HardwareConfig, should_stop: Callable[[], str | None], clock: Callable[[int], Clock], transport: Transport | None
    ) -> None:
        self.config = config
        self.dt = 1.0 / config.control_rate_hz
        self.versions = (VERSION_AUTH,) if config.key is not None else VERSIONS  # the feedback versions accepted: all until the rig's is known
        self.version: int | None = None
        self.keys: SessionKeys | None = None  # the authenticated session, once the handshake opened it
        self.endpoint: Endpoint[Feedback] = Endpoint(config.local_address(), lambda data: decode_feedback(data, self.versions, self.keys),
                                                     peer=config.rig, transport=transport)  # fmt: skip
        self.hellos = 0
        self.filter = FeedbackFilter(config.safety.mechanical)
        self.limiter = SafetyLimiter(config.safety)
        self.watchdog = Watchdog(config.safety.watchdog_cycles)
        self.should_stop = should_stop
        self.sequence = dict.fromkeys((*VERSIONS, VERSION_AUTH), 0)  # per version: the rig sees an unbroken sequence in its own
        self.status_flags = 0  # LimitFlag END bits of the limit switches the rig reports
        self.safety_flags = 0  # LimitFlag bits the safety layer set in the last period
        self.clock = clock(round(1e9 / config.control_rate_hz))  # the clock starts here

    def tick(self) -> tuple[int, bool]:
        """Wait for the next period and take the feedback that arrived; (periods elapsed, fresh)."""
        periods = self.clock.wait()
        packets = self.endpoint.poll()
        for fb in packets:
            self.filter.update(fb)
        return periods, bool(packets)

    def send(self, mode: Mode, joint_rates: np.ndarray, version: int | None = None) -> np.ndarray:
        """Send one command (in `version`, by default the rig's); the motor set-points sent."""
        v = version or self.version or VERSION
        self.sequence[v] += 1
        rates = motor_rates(joint_rates, self.config.safety.mechanical)
        cmd = Command(self.sequence[v], self.clock.now_ns(), mode, tuple(float(r) for r in rates), v)  # type: ignore[arg-type]
        self.endpoint.send(encode_command(cmd, self.keys))
        return rates

    def check(self, fresh: bool, watch: bool = True, rig_watchdog: bool = True) -> None:
        """HardwareAbort on a stop request, a lost link or a rig reporting trouble; with
        `rig_watchdog` False its WATCHDOG bit is not trouble (before the drives are enabled it is
        left from an earlier run, and the HOLD that enables them clears it)."""
        if (why := self.should_stop()) is not None:
            raise HardwareAbort(why)
        if watch and self.watchdog.cycle(fresh):
            n = self.config.safety.watchdog_cycles
            raise HardwareAbort(f"feedback lost: no valid feedback from {self.config.rig_text} for {n} control periods ({n * self.dt * 1e3:.0f} ms)")
        fb = self.filter.last
        if fb is not None and fresh:
            for bit, what in ((DriveStatus.FAULT, "a drive fault"), (DriveStatus.ESTOP, "the emergency stop"), (DriveStatus.WATCHDOG, "its watchdog tripped (no valid command for 100 ms)")):
                if fb.status & bit and (rig_watchdog or bit != DriveStatus.WATCHDOG):
                    raise HardwareAbort(f"the rig reported {what}")
            self.status_flags = 0
            for bit, flag in _STATUS_END:
                if fb.status & bit:
                    self.status_flags |= flag

    def _deadline_ns(self) -> int:
        return self.clock.now_ns() + round(self.config.connect_timeout_s * 1e9)

    def handshake(self, key: bytes) -> None:
        """Open an authenticated session (`hardware.auth`): one HELLO, sent again every
        `hello_interval_s` until its WELCOME (the rig answers a repeated HELLO with the same
        WELCOME, so a slow link completes); AuthenticationFailed when the rig REJECTs it twice (one
        REJECT could answer a HELLO damaged on the way), HardwareAbort when nothing answers within
        the connect timeout. Other datagrams are counted and dropped."""
        deadline, every = self._deadline_ns(), max(1, round(self.config.hello_interval_s / self.dt))
        hello, c = ClientHandshake(key), self.endpoint.counts
        k, rejects = 0, 0
        while self.keys is None:
            if self.clock.now_ns() > deadline:
                answers = sum(v for n, v in c.items() if n.startswith("handshake"))
                raise HardwareAbort(f"no authenticated answer from {self.config.rig_text} within {self.config.connect_timeout_s:g} s "
                                    f"({self.hellos} HELLOs sent, {answers} handshake answers and {c['received']} other datagrams received): "
                                    "the rig is not there, busy with another session, or runs without a key (start it with --key-file)")  # fmt: skip
            if k % every == 0:
                self.endpoint.send(hello.hello)
                self.hellos += 1
            k += 1
            self.clock.wait()
            if (why := self.should_stop()) is not None:
                raise HardwareAbort(why)
            for data, addr in self.endpoint.receive_raw():
                if addr != self.config.rig or magic_of(data) not in (WELCOME_MAGIC, REJECT_MAGIC):
                    self.endpoint.accept(data, addr)  # counted (stranger, or a stray packet before the session)
                    continue
                try:
                    self.keys = hello.answer(data)
                except Rejected:
                    rejects += 1
                    c["handshake_rejected"] += 1
                    if rejects >= 2:
                        raise AuthenticationFailed(f"authentication failed: the rig at {self.config.rig_text} refused key {key_id(key)} "
                                                   "(it holds another key; nothing was enabled)") from None  # fmt: skip
                    continue
                except ProtocolError as exc:
                    c[f"handshake_{exc.reason}"] += 1  # a WELCOME with a wrong tag, or to another HELLO
                    continue
                c["handshake"] += 1  # the WELCOME (not among the feedback received)
                break

    def connect(self) -> None:
        if self.config.key is not None:
            self.handshake(self.config.key)
            self.version = VERSION_AUTH
        healthy, deadline, tries = 0, self._deadline_ns(), 0
        while healthy < self.config.healthy_packets:
            if self.clock.now_ns() > deadline:
                c = self.endpoint.counts
                raise HardwareAbort(
                    f"no healthy feedback from {self.config.rig_text} within {self.config.connect_timeout_s:g} s "
                    f"({c['accepted']} valid packets, {self.endpoint.dropped()} dropped"
                    + ("" if self.version else f"; protocol versions {' and '.join(str(v) for v in VERSIONS)} tried") + ")"
                )
            self.send(Mode.STOP, np.zeros(6), self.version or VERSIONS[tries % len(VERSIONS)])
            tries += 1
            _, fresh = self.tick()
            self.check(fresh, watch=False, rig_watchdog=False)
            fb = self.filter.last
            if fb is not None and self.version is None:
                self.version, self.versions = fb.version, (fb.version,)
            bad = fb is None or bool(fb.status & (DriveStatus.FAULT | DriveStatus.ESTOP))
            healthy = 0 if (bad or not fresh) else healthy + 1

    def enable(self) -> None:
        deadline = self._deadline_ns()
        while True:
            self.send(Mode.HOLD, np.zeros(6))
            _, fresh = self.tick()
            self.check(fresh, rig_watchdog=False)
            fb = self.filter.last
            if fb is not None and fb.status & DriveStatus.ENABLED:
                return
            if self.clock.now_ns() > deadline:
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
        """Ramp every set-point to zero at its acceleration limit, then STOP (sent three times);
        nothing when the rig needs a session and none was opened (nothing was enabled)."""
        t0 = self.clock.now_ns()
        if self.config.key is not None and self.keys is None:
            return StopReport(reason, 0.0, False, at_s)
        while not self.limiter.stopped:
            self.send(Mode.ENABLE, self.limiter.stop_ramp(self.dt))
            self.tick()
        ramp = (self.clock.now_ns() - t0) * 1e-9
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
