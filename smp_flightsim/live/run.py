"""Flying live on the simulated plant: telemetry -> `cueing.LiveCueing` -> the controller and the
plant (`loop.ClosedLoop`), one control period at a time, paced by a clock, logged as it goes.

The clock (`realtime.clock.Clock`) is the only time: `RealtimeClock` paces the run to the wall
clock (`launch.py live`), a simulated clock steps it as fast as it computes (tests), and the
telemetry's arrival times are read on the same clock. A period whose deadline was missed is still
flown (the plant is simulated: it cannot skip time), right after.

What a run records besides its rows (sidecar summary `live`): the supervisor's mode changes with
their reasons, the telemetry gate's counts, the latency from each packet's arrival to the first
command computed with it (p50 / p99 / max), the loop's timing, and every packet used as a simple
flight CSV beside the log (`TelemetryCsv`; `launch.py replay` flies it offline).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from smp_flightsim.closedloop.loop import ClosedLoop
from smp_flightsim.control.interface import Controller, ReferenceSample
from smp_flightsim.geometry import attitude as att
from smp_flightsim.live.cueing import LiveCueing
from smp_flightsim.live.telemetry import Arrival
from smp_flightsim.model.plant import InitialState, PlantParams
from smp_flightsim.realtime.clock import Clock, SteppedClock
from smp_flightsim.runlog import COLUMNS, INDEX, RunLog
from smp_flightsim.runlog.columns import REF_POSE_COLUMNS
from smp_flightsim.runlog.rows import reference_table

_REF_EULER = [INDEX[c] for c in REF_POSE_COLUMNS[3:6]]
TELEMETRY_COLUMNS = ("time_s", "qw", "qx", "qy", "qz", "p_deg_s", "q_deg_s", "r_deg_s", "fx_m_s2", "fy_m_s2", "fz_m_s2")


class TelemetrySource(Protocol):
    """Accepted packets (`telemetry.UdpTelemetry`, or a scripted stream in tests)."""

    def poll(self) -> list[Arrival]: ...

    def release(self) -> None: ...

    def counts(self) -> dict[str, int]: ...


@dataclass
class LiveResult:
    log: RunLog
    telemetry: dict[str, int]
    input_to_command_ms: np.ndarray  # per packet that arrived after the period before period 0
    loop: dict[str, Any]
    stop_reason: str
    feed: LiveFeed

    @property
    def packets(self) -> np.ndarray:
        """The accepted packets (`TELEMETRY_COLUMNS`: SI, but rates in deg/s)."""
        return self.feed.packet_table()


def percentiles_ms(x: np.ndarray) -> dict[str, float | int | None]:
    """n, p50, p99 and max of latencies (ms); None without any."""
    if not x.size:
        return {"n": 0, "p50": None, "p99": None, "max": None}
    return {"n": int(x.size), "p50": float(np.percentile(x, 50)), "p99": float(np.percentile(x, 99)), "max": float(x.max())}


def _packet_row(t_s: float, a: Arrival) -> list[float]:
    s = a.sample
    return [t_s, *s.quaternion(), *np.degrees(s.body_rates_rad_s()), *s.specific_force_body_m_s2]


def write_telemetry_csv(path: Path, packets: np.ndarray) -> None:
    """The accepted packets as a simple flight CSV (`aircraft.flightlog`), all at once."""
    with TelemetryCsv(path) as out:
        for p in packets:
            out.write(p)


class TelemetryCsv:
    """The accepted packets as a simple flight CSV, a row at a time (flushed every 60), so a run
    that dies keeps what it got. OSError when it cannot be written."""

    def __init__(self, path: Path) -> None:
        self._file = open(path, "w")
        self._file.write(",".join(TELEMETRY_COLUMNS) + "\n")
        self._n = 0

    def write(self, packet: np.ndarray) -> None:
        self._file.write(",".join(repr(float(v)) for v in packet) + "\n")
        self._n += 1
        if self._n % 60 == 0:
            self._file.flush()

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> TelemetryCsv:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()


class LiveFeed:
    """The live reference period by period, as the rig's loop takes it (`hardware.link.ReferenceFeed`)
    and `run_live` does: `row(k)` polls the telemetry, steps the cueing to period k (every period
    in between too: the filters' step is one period) and gives the reference with its log row
    (time and reference cells filled), or None once a park request (`should_stop(t)` gives a
    reason) has parked the platform. Period k is given the packets that had arrived by its instant
    t0 + k dt, whenever the loop gets to it (late after a stall, or waking late): the reference is
    what was known at its time, so the loop's timing does not change it. `now_ns` is the clock the packets' arrivals are read on;
    period 0 is when `row(0)` is called. `commanded(now_ns)`, called when period k's command has
    gone out, records each packet's arrival-to-command latency (of those that arrived after the
    period before period 0) and the packets (`packets`, and `on_packet` with each)."""

    def __init__(self, cueing: LiveCueing, source: TelemetrySource, now_ns: Callable[[], int],
                 should_stop: Callable[[float], str | None] = lambda t: None, on_packet: Callable[[np.ndarray], None] | None = None) -> None:  # fmt: skip
        self.cueing, self.source, self.now_ns, self.should_stop, self.on_packet = cueing, source, now_ns, should_stop, on_packet
        self.t0_ns = 0
        self.latency_ms: list[float] = []
        self.packets: list[list[float]] = []
        self._k = -1
        self._pending: list[Arrival] = []  # polled, not yet given to a period
        self._fresh: list[Arrival] = []  # given to the periods of the last `row`
        self._ref_near = np.zeros(3)

    def start(self) -> ReferenceSample:
        """The park pose, where the platform waits for telemetry."""
        return self.cueing.park_sample()

    def attitudes(self) -> None:
        """Unknown in advance (a live flight goes where the aircraft goes)."""

    def row(self, k: int) -> tuple[ReferenceSample, np.ndarray] | None:
        dt, c = self.cueing.dt_s, self.cueing
        if k == 0:
            self.t0_ns = self.now_ns()
        if c.released:
            self.source.release()
            c.released = False
        if (why := self.should_stop(k * dt)) is not None:
            c.request_park(why)
        if c.finished:
            return None
        self._pending += self.source.poll()
        period_ns = round(dt * 1e9)
        self._fresh = []
        while self._k < k:
            self._k += 1
            due = self.t0_ns + self._k * period_ns  # the period's instant: what had arrived by then, however late the loop runs
            arrivals = [a for a in self._pending if a.arrival_ns <= due]
            self._pending = self._pending[len(arrivals) :]
            ref = c.step(arrivals, self._k * dt, self.t0_ns)
            self._fresh += arrivals
        s = ref.sample
        table, _ = reference_table(np.array([k * dt]), s.pose[None, :], s.rate[None, :], s.accel[None, :], ref.cue[None, :])
        e = np.empty(3)
        att.euler_into(s.pose[3:7], self._ref_near, e)
        self._ref_near[:] = e
        table[0, _REF_EULER] = np.degrees(e)
        return s, table[0]

    def commanded(self, now_ns: int) -> None:
        # packets that waited for the flight to start (the rig's connect and approach) are not a latency of the loop
        self.latency_ms += [(now_ns - a.arrival_ns) * 1e-6 for a in self._fresh if a.arrival_ns >= self.t0_ns - round(self.cueing.dt_s * 1e9)]
        for a in self._fresh:
            self.packets.append(_packet_row((a.arrival_ns - self.t0_ns) * 1e-9, a))
            if self.on_packet is not None:
                self.on_packet(np.asarray(self.packets[-1]))
        self._fresh = []

    def packet_table(self) -> np.ndarray:
        """The accepted packets (`TELEMETRY_COLUMNS`)."""
        return np.array(self.packets) if self.packets else np.zeros((0, len(TELEMETRY_COLUMNS)))


def run_live(
    controller: Controller[Any],
    source: TelemetrySource,
    cueing: LiveCueing,
    plant: PlantParams,
    clock: Clock,
    seed: int = 0,
    on_row: Callable[[np.ndarray], None] | None = None,
    should_stop: Callable[[float], str | None] = lambda t: None,
    stop_now: Callable[[], str | None] = lambda: None,
    on_packet: Callable[[np.ndarray], None] | None = None,
) -> LiveResult:
    """Fly the telemetry from `source` on the simulated plant until a park request
    (`should_stop(t)` returns a reason) has parked the platform, or `stop_now()` returns one (then
    it stops where it is). Rows go to `on_row` as they are flown (log units), the packets used to
    `on_packet` (`TELEMETRY_COLUMNS`). FloatingPointError if the controller or the plant fails
    (rows up to it were given to on_row)."""
    feed = LiveFeed(cueing, source, clock.now_ns, should_stop, on_packet)
    dt = cueing.dt_s
    loop = ClosedLoop(controller, plant, 1.0 / dt, seed, InitialState(tuple(feed.start().pose)), feed.start())
    near = np.zeros((2, 3))
    rows: list[np.ndarray] = []
    k, pending = 0, 1  # periods due now (more than one after a missed deadline: the plant cannot skip time)
    while True:
        if (got := feed.row(k)) is None:
            stop = cueing.park_requested or ""
            break
        s, row = got
        if (failure := loop.control_steps(row[None, :], near, s.pose[None, :], s.rate[None, :], s.accel[None, :])) is not None:
            raise failure
        feed.commanded(clock.now_ns())
        rows.append(row)
        if on_row is not None:
            on_row(row)
        k, pending = k + 1, pending - 1
        if pending == 0:
            if (why := stop_now()) is not None:
                stop = why
                break
            pending = clock.wait()
    data = np.array(rows).reshape(-1, len(COLUMNS))
    meta = {"plant": "sim", "limit_counts": loop.plant.limit_counts()}
    log = RunLog(None, meta, {c: data[:, j] for j, c in enumerate(COLUMNS)})  # type: ignore[arg-type]
    return LiveResult(log, source.counts(), np.array(feed.latency_ms), clock.stats.summary(), stop, feed)


def warm_up(controller: Controller[Any], plant: PlantParams, cueing: LiveCueing) -> None:
    """Fly 4 s of a scripted roll on simulated time through every mode of the supervisor (waiting,
    resuming, live, hold, parking), so that every compiled function of a live period is loaded
    (or compiled, on the first run of a version: seconds) before a real-time clock starts."""
    from smp_flightsim.live.netfdm import encode
    from smp_flightsim.live.sender import sine_roll_samples
    from smp_flightsim.live.telemetry import ScriptedTelemetry

    clock = SteppedClock(round(cueing.dt_s * 1e9))
    stream = [(round((t + 0.1) * 1e9), encode(s), ("127.0.0.1", 1)) for t, s in sine_roll_samples(3.0, 60.0, 10.0, 0.3)]
    run_live(controller, ScriptedTelemetry(stream, clock.now_ns), cueing, plant, clock, should_stop=lambda t: "warm" if t >= 4.0 else None)
