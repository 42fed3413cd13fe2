"""A hardware emulator: the simulated plant behind the rig's UDP protocol, in real time or in
lock-step with the outer loop.

What it emulates (the paper's cRIO-9082 target with its velocity-controlled drives):
- Drives: each follows its joint-rate set-point (motor set-point / Eq. 13 factor) within the
  joint acceleration limits, through a PI velocity servo of bandwidth `servo_bandwidth_rad_s`
  (k) acting on the plant of Eq. (2) in body form with the nominal model: with the twist error
  e = J(q, R) q_dot_drive - v (v the drive-imposed twist [P0_dot, omega_body]),
  u = [m a + m g e_z, I a + omega x I omega], a = k e + k^2/4 int e (critically damped;
  `model.dynamics.inverse_dynamics`), so the rig preset's friction, CoM offset, inertia and slip
  act as they would on the rig. Disabled drives servo to zero velocity (holding still as brakes
  would).
- Modes: HOLD enables the drives at zero velocity (and clears a tripped watchdog); ENABLE
  follows the set-points (ignored until enabled); STOP ramps every drive to zero at its
  acceleration limit, then disables.
- Its own watchdog: no valid command for `watchdog_s` (100 ms) -> the STOP ramp, WATCHDOG bit.
- With a key (`key`) it speaks only version 3, authenticated (`hardware.auth`): it answers a
  HELLO tagged with its key with a WELCOME that opens a session (one at a time), and acts only
  on commands of that session with a right tag; everything else is dropped and counted
  (`unauthenticated`, `session`, `auth`, HELLOs `rejected` and `replayed`), a STOP too: no
  other sender takes authority. Without one it speaks one unauthenticated version (`protocol`: 2,
  or 1 for an old rig whose AHRS reports ZYX Euler angles); commands in another version are
  dropped (`version`).
- Feedback at `feedback_rate_hz` (250 Hz; the AHRS inside updates at 100 Hz) to the peer: the
  first host that sent a valid command, until it has been silent for 1 s with the drives
  disabled (then the next run, from another port, takes over; with a key, the session ends
  then too). Raw encoder counts, the AHRS's
  output (quaternion and body rates), the physics time as time stamp.
- Faults on both directions (`Faults`): loss, bit flips, latency and jitter; `die_after_s` stops
  it dead, as a crashed target or a pulled cable would.

In real time (`run`) the physics steps at the plant rate on the monotonic clock. A real target
does not freeze; when this process is held up for more than 20 ms (scheduler, machine load) its
physics clock pauses instead of racing through the lost time without the commands that arrived
meanwhile (which would trip its own watchdog); such stalls are counted. It also measures how
late its loop ran: each pass of the loop against the time it meant to wake at (the next plant
step, or a delayed datagram's due time); `stats()` reports the worst (`tick_late_max_ms`) and how
many passes ran later than the outer loop's feedback watchdog (3 periods at 50 Hz: 60 ms) and
than its own command watchdog (100 ms), the evidence that a stall of this process can explain a
stop (only measured: the physics and the protocol do not depend on it). In lock-step
(`run_until`, driven by `lockstep.LockstepClock`) the link's clock is the physics time: each
plant step takes the datagrams that arrived, steps, and sends the feedback that is due.
`step`, `apply` and `feedback` are plain methods so tests can drive it without a clock.
"""

from __future__ import annotations

import gc
import heapq
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial

import numpy as np

from smp_flightsim.hardware.auth import HELLO_MAGIC, RigAuthenticator, magic_of
from smp_flightsim.hardware.config import HardwareConfig
from smp_flightsim.hardware.endpoint import Address, Endpoint, Transport
from smp_flightsim.hardware.protocol import (
    VERSION,
    VERSION_AUTH,
    VERSIONS,
    Command,
    DriveStatus,
    Feedback,
    Mode,
    ProtocolError,
    counts_from_joints,
    decode_command,
    encode_feedback,
)
from smp_flightsim.hardware.safety import SafetyParams
from smp_flightsim.model.dynamics import inertia, inverse_dynamics
from smp_flightsim.model.kinematics import geometry, jacobian_parts, pose_rates
from smp_flightsim.model.plant import InitialState, PlantParams, SimulatedPlant
from smp_flightsim.model.uncertainty import ControlDelay, preset
from smp_flightsim.realtime.priority import realtime_priority


@dataclass(frozen=True)
class Faults:
    """Injected link faults, applied to every datagram in both directions."""

    drop: float = 0.0  # fraction lost
    delay_ms: float = 0.0  # added latency
    jitter_ms: float = 0.0  # extra latency, uniform in [0, jitter_ms]
    corrupt: float = 0.0  # fraction with one bit flipped
    die_after_s: float | None = None  # stop dead after this long

    def __post_init__(self) -> None:
        for name in ("drop", "corrupt"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"--{name} must be a fraction in [0, 1], got {v}")
        for name in ("delay_ms", "jitter_ms"):
            v = getattr(self, name)
            if not (v >= 0.0 and math.isfinite(v)):
                raise ValueError(f"--{name.replace('_', '-')} must be >= 0, got {v}")
        if self.die_after_s is not None and not (self.die_after_s > 0 and math.isfinite(self.die_after_s)):
            raise ValueError(f"--die-after must be positive, got {self.die_after_s}")


@dataclass(frozen=True)
class EmulatorParams:
    plant: PlantParams = field(default_factory=lambda: PlantParams(uncertainty=preset("rig")))
    feedback_rate_hz: float = 250.0
    watchdog_s: float = 0.1
    servo_bandwidth_rad_s: float = 400.0
    start_pose: tuple[float, ...] | None = None  # [P0 (m), quaternion]; None: neutral
    faults: Faults = field(default_factory=Faults)
    seed: int = 0
    protocol: int = VERSION  # the unauthenticated protocol version the target speaks without a key
    key: bytes | None = field(default=None, repr=False)  # the rig's secret key: version 3 only (`hardware.auth`)

    def __post_init__(self) -> None:
        div = self.plant.plant_rate_hz / self.feedback_rate_hz
        if not (self.feedback_rate_hz > 0 and abs(div - round(div)) < 1e-9 and round(div) >= 1):
            raise ValueError(f"the feedback rate must divide the plant rate {self.plant.plant_rate_hz:g} Hz")
        if not self.watchdog_s > 0:
            raise ValueError("watchdog_s must be positive")
        if not self.servo_bandwidth_rad_s > 0:
            raise ValueError("servo_bandwidth_rad_s must be positive")
        if self.key is not None and len(self.key) != 32:
            raise ValueError("the rig's key must be 32 bytes")
        if self.protocol not in VERSIONS:
            raise ValueError(f"--protocol must be one of {', '.join(str(v) for v in sorted(VERSIONS))}, got {self.protocol}")
        if self.plant.uncertainty.get(ControlDelay) is not None:
            # the emulator's plant is driven by its own 1 kHz drive servo, which a ControlDelay would delay inside the drive loop
            raise ValueError("a ControlDelay does not apply to the emulated rig: the link's delay is the emulator's --delay-ms")


_MAX_CATCH_UP_STEPS = 20
_PEER_SILENCE_NS = 1_000_000_000
# the outer loop's feedback watchdog (SafetyParams.watchdog_cycles periods at the default control rate: 60 ms), a mark of
# the loop's lateness (`RigEmulator.stats`): a stall of this process longer than that can explain a "feedback lost"
OUTER_FEEDBACK_WATCHDOG_NS = round(1e9 * SafetyParams().watchdog_cycles / HardwareConfig.control_rate_hz)


class LossyChannel:
    """Drops, corrupts and delays datagrams (seeded); `due` returns those whose time has come."""

    def __init__(self, faults: Faults, rng: np.random.Generator) -> None:
        self.faults, self._rng = faults, rng
        self._queue: list[tuple[int, int, bytes, Address]] = []
        self._n = 0
        self.dropped = 0
        self.corrupted = 0

    def push(self, data: bytes, addr: Address, now_ns: int) -> None:
        f = self.faults
        if f.drop and self._rng.random() < f.drop:
            self.dropped += 1
            return
        if f.corrupt and self._rng.random() < f.corrupt:
            bit = int(self._rng.integers(len(data) * 8))
            buf = bytearray(data)
            buf[bit // 8] ^= 1 << (bit % 8)
            data = bytes(buf)
            self.corrupted += 1
        delay_ms = f.delay_ms + (self._rng.random() * f.jitter_ms if f.jitter_ms else 0.0)
        self._n += 1
        heapq.heappush(self._queue, (now_ns + int(delay_ms * 1e6), self._n, data, addr))

    def due(self, now_ns: int) -> list[tuple[bytes, Address]]:
        out = []
        while self._queue and self._queue[0][0] <= now_ns:
            _, _, data, addr = heapq.heappop(self._queue)
            out.append((data, addr))
        return out

    def next_due_ns(self) -> int | None:
        return self._queue[0][0] if self._queue else None


class RigEmulator:
    """The emulated target (see the module docstring), on a UDP socket bound to `bind` or on the
    given `transport`."""

    def __init__(self, params: EmulatorParams, bind: Address, transport: Transport | None = None) -> None:
        self.params = params
        pp = params.plant
        self.plant = SimulatedPlant(pp, seed=params.seed)
        self.plant.reset(InitialState(params.start_pose))
        self.auth = RigAuthenticator(params.key) if params.key is not None else None
        self.version = VERSION_AUTH if self.auth is not None else params.protocol
        decode = self._decode_authentic if self.auth is not None else partial(decode_command, versions=(params.protocol,))
        self.endpoint: Endpoint[Command] = Endpoint(bind, decode, transport=transport)
        rng = np.random.default_rng([params.seed, 7])
        self.inbound = LossyChannel(params.faults, rng)
        self.outbound = LossyChannel(params.faults, rng)
        mech = pp.mechanical
        self._geo, self._inertia = geometry(mech), inertia(mech)
        self._factor = mech.motor_rate_factors()
        self._accel_step = mech.joint_accel_limits() / pp.plant_rate_hz
        self._dt_ns = round(1e9 / pp.plant_rate_hz)
        self._fb_div = round(pp.plant_rate_hz / params.feedback_rate_hz)
        self.enabled = False
        self.mode = Mode.STOP
        self.watchdog_tripped = False
        self.setpoint = np.zeros(6)  # joint rates asked for
        self.drive = np.zeros(6)  # joint rates the drives command now
        self._servo_int = np.zeros(6)  # integral of the servo's twist error
        self.steps = 0
        self._last_command_ns: int | None = None
        self._commanded = False  # the open session has sent a valid command
        self._welcomed_ns = 0
        self._last_command_seq = 0
        self._fb_seq = 0
        self.enables = 0  # times HOLD enabled disabled drives
        self.watchdog_trips = 0
        self.ignored_while_disabled = 0
        self.stalls = 0  # times the process fell more than 20 ms behind the wall clock
        self.stalled_ms = 0
        # how late the real-time loop ran (`run`): passes, the worst lateness, passes later than each mark
        self._late_marks_ns = (OUTER_FEEDBACK_WATCHDOG_NS, round(params.watchdog_s * 1e9))
        self.ticks = 0
        self.late_max_ns = 0
        self.late_over = [0, 0]  # passes later than the marks
        self._warm_up()

    def _decode_authentic(self, packet: bytes) -> Command:
        assert self.auth is not None
        return decode_command(packet, (VERSION_AUTH,), self.auth.session)

    def _warm_up(self) -> None:
        """Load the compiled code of a step and a feedback packet before the clock starts."""
        plant = SimulatedPlant(self.params.plant)
        plant.advance(self._servo_force(plant, np.zeros(6)), 1)
        if self.auth is None:
            self.feedback()
        self._fb_seq = 0

    @property
    def time_ns(self) -> int:
        return self.steps * self._dt_ns

    def apply(self, cmd: Command) -> None:
        """Act on a valid command (received now)."""
        self._last_command_ns = self.time_ns
        self._last_command_seq = cmd.sequence
        if cmd.mode == Mode.STOP:
            self.mode = Mode.STOP
        elif cmd.mode == Mode.HOLD:
            if not self.enabled:
                self.enables += 1
            self.enabled, self.watchdog_tripped, self.mode = True, False, Mode.HOLD
            self.setpoint[:] = 0.0
        elif self.enabled and self.mode != Mode.STOP:
            self.mode = Mode.ENABLE
            self.setpoint[:] = np.asarray(cmd.motor_rates_rad_s) / self._factor
        else:
            self.ignored_while_disabled += 1

    def _servo_force(self, plant: SimulatedPlant, servo_int: np.ndarray) -> np.ndarray:
        """u of the velocity servo towards the drives' joint rates, given the integral of the
        twist error so far (updated in place)."""
        b = plant.buffers
        e = pose_rates(jacobian_parts(self._geo, b.q), b.x[3:7], self.drive) - b.v
        servo_int += e / self.params.plant.plant_rate_hz
        k = self.params.servo_bandwidth_rad_s
        u = np.empty(6)
        inverse_dynamics(self._inertia, k * e + 0.25 * k * k * servo_int, b.v[3:6], u)
        return u

    def step(self) -> None:
        """One plant step: watchdog, drive ramps, velocity servo, physics."""
        now = self.time_ns
        if self.enabled and self.mode != Mode.STOP and (self._last_command_ns is None or now - self._last_command_ns > self.params.watchdog_s * 1e9):
            self.mode, self.watchdog_tripped = Mode.STOP, True
            self.watchdog_trips += 1
        target = self.setpoint if (self.enabled and self.mode == Mode.ENABLE) else np.zeros(6)
        self.drive = np.clip(target, self.drive - self._accel_step, self.drive + self._accel_step)
        if self.mode == Mode.STOP and not np.any(self.drive):
            self.enabled = False
        self.plant.advance(self._servo_force(self.plant, self._servo_int), 1)
        self.steps += 1

    def status(self) -> DriveStatus:
        s = DriveStatus(0)
        if self.enabled:
            s |= DriveStatus.ENABLED
        if self.watchdog_tripped:
            s |= DriveStatus.WATCHDOG
        mech = self.params.plant.mechanical
        for i, bit in enumerate((DriveStatus.STAGE1_LIMIT, DriveStatus.STAGE2_LIMIT, DriveStatus.STAGE3_LIMIT)):
            if not mech.stage_min_m + 1e-4 < self.plant.buffers.q[i] < mech.stage_max_m - 1e-4:
                s |= bit
        return s

    def feedback(self) -> bytes:
        """The feedback packet of the current state, in the target's protocol version (with a key:
        while a session is open)."""
        b = self.plant.buffers
        imu = b.imu
        self._fb_seq += 1
        fb = Feedback(
            self._fb_seq,
            self._last_command_seq,
            self.status(),
            self.time_ns,
            tuple(int(c) for c in counts_from_joints(b.q, self.params.plant.mechanical)),  # type: ignore[arg-type]
            (float(imu[0]), float(imu[1]), float(imu[2]), float(imu[3])),
            (float(imu[4]), float(imu[5]), float(imu[6])),
            self.version,
        )
        return encode_feedback(fb, self.auth.session if self.auth is not None else None)

    def receive(self, now_ns: int) -> None:
        """Take the datagrams waiting into the inbound channel at link time now_ns and act on the
        commands due; give up a peer silent for 1 s with the drives disabled."""
        for data, addr in self.endpoint.receive_raw():
            self.inbound.push(data, addr, now_ns)
        for data, addr in self.inbound.due(now_ns):
            if self.auth is not None and magic_of(data) == HELLO_MAGIC:
                self._hello(data, addr, now_ns)
            elif (cmd := self.endpoint.accept(data, addr)) is not None:
                self._commanded = True
                self.apply(cmd)
        if self.auth is not None:
            if self.auth.session is not None and not self.enabled:
                idle_since = (self._last_command_ns or 0) if self._commanded else self._welcomed_ns
                if self.time_ns - idle_since > _PEER_SILENCE_NS:
                    self._end_session()  # silent for 1 s with the drives disabled, or welcomed and never commanded
        elif self.endpoint.peer is not None and not self.enabled and self.time_ns - (self._last_command_ns or 0) > _PEER_SILENCE_NS:
            self.endpoint.release_peer()

    def _hello(self, data: bytes, addr: Address, now_ns: int) -> None:
        """Answer a HELLO (counted by the authenticator, apart from the commands). A new session
        takes commands from the HELLO's address only."""
        assert self.auth is not None
        busy = self.auth.session is not None and (self._commanded or self.auth.address != addr)
        before = self.auth.session
        try:
            answer = self.auth.hello(data, addr, busy)
        except ProtocolError:
            return
        if answer is None:
            return  # replayed, or the rig is busy
        if self.auth.session is not before:
            self._welcomed_ns, self._commanded = self.time_ns, False
            self.endpoint.expect(addr)
        self.outbound.push(answer, addr, now_ns)

    def _end_session(self) -> None:
        assert self.auth is not None
        self.endpoint.release_peer()
        self.auth.close()
        self._commanded = False

    def _queue_feedback(self, now_ns: int) -> None:
        """After a step: the feedback packet into the outbound channel when one is due."""
        if self.steps % self._fb_div == 0 and self.endpoint.peer is not None and (self.auth is None or self._commanded):
            self.outbound.push(self.feedback(), self.endpoint.peer, now_ns)

    def _send_due(self, now_ns: int) -> None:
        for data, addr in self.outbound.due(now_ns):
            self.endpoint.send(data, addr)

    def run_until(self, t_ns: int) -> bool:
        """Lock-step: serve the link and step the physics up to physics time t_ns, the link's clock
        being the physics time; False (and nothing done) once `die_after_s` has passed."""
        die = self.params.faults.die_after_s
        while self.time_ns < t_ns:
            if die is not None and self.time_ns >= die * 1e9:
                return False
            self.receive(self.time_ns)
            self.step()
            self._queue_feedback(self.time_ns)
            self._send_due(self.time_ns)
        return True

    def run(self, should_stop: Callable[[], bool] = lambda: False) -> str:
        """Step in real time until `should_stop()` or `die_after_s`; why it ended."""
        restore = realtime_priority()
        try:
            return self._run(should_stop)
        finally:
            if restore is not None:
                restore()

    def _run(self, should_stop: Callable[[], bool]) -> str:
        die = self.params.faults.die_after_s
        gc.collect()
        gc.freeze()  # what exists now is never scanned again: collections stay short
        t0 = time.monotonic_ns()
        paused_ns = 0  # physics time lost to stalls of this process (the link's clock keeps going)
        wake = 0  # link time this pass was meant to run at
        over_outer, over_own = self._late_marks_ns
        while True:
            now = time.monotonic_ns() - t0
            late = now - wake  # measured only: nothing below depends on it
            self.ticks += 1
            self.late_max_ns = max(self.late_max_ns, late)
            if late > over_outer:
                self.late_over[0] += 1
            if late > over_own:
                self.late_over[1] += 1
            if die is not None and now >= die * 1e9:
                return f"died after {die:g} s as asked (--die-after)"
            if should_stop():
                return "stopped"
            self.receive(now)
            behind = (now - paused_ns) // self._dt_ns - self.steps
            if behind > _MAX_CATCH_UP_STEPS:  # the emulator itself was held up: pause its physics clock
                paused_ns += (behind - 1) * self._dt_ns
                self.stalls += 1
                self.stalled_ms += (behind - 1) * self._dt_ns // 1_000_000
                behind = 1
            for _ in range(behind):
                self.step()
                self._queue_feedback(now)
            self._send_due(now)
            wake = (self.steps + 1) * self._dt_ns + paused_ns
            nxt = self.outbound.next_due_ns()
            if nxt is not None:
                wake = min(wake, nxt)
            pause = (wake - (time.monotonic_ns() - t0)) * 1e-9
            if pause > 0:
                time.sleep(pause)

    def stats(self) -> dict[str, int | float]:
        c = self.endpoint.counts
        auth = {} if self.auth is None else {"hellos_welcomed": self.auth.hellos, "hellos_rejected": self.auth.rejected,
                                               "hellos_repeated": self.auth.repeated, "hellos_replayed": self.auth.replayed,
                                               "hellos_while_busy": self.auth.busy, "hellos_malformed": self.auth.malformed}  # fmt: skip
        return {
            "protocol": self.version,
            **auth,
            "commands_received": c["received"],
            "commands_accepted": c["accepted"],
            **{f"commands_dropped_{k}": v for k, v in sorted(c.items()) if k not in ("received", "accepted", "sent", "lost", "send_failed")},
            "commands_lost_in_sequence": c["lost"],
            "feedback_sent": c["sent"],
            "injected_drops": self.inbound.dropped + self.outbound.dropped,
            "injected_corruptions": self.inbound.corrupted + self.outbound.corrupted,
            "drive_enables": self.enables,
            "watchdog_trips": self.watchdog_trips,
            "set_points_ignored_while_disabled": self.ignored_while_disabled,
            "stalls": self.stalls,
            "stalled_ms": self.stalled_ms,
            "ticks": self.ticks,
            "tick_late_max_ms": round(self.late_max_ns * 1e-6, 3),
            **{f"ticks_late_over_{round(m * 1e-6)}ms": n for m, n in zip(self._late_marks_ns, self.late_over, strict=True)},
        }

    def close(self) -> None:
        self.endpoint.close()
