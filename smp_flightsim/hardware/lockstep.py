"""Lock-step mode: the outer loop and the emulated rig on one simulated clock, deterministically.

The real link (`link.run_on_rig`: the protocol's bytes and CRCs, the sequence checks and counts
of `Endpoint`, `FeedbackFilter`, the safety layer) flies the real emulator (`RigEmulator`, in this
process), with two stand-ins:
- the datagrams go through an in-memory pair of sockets (`socket_pair`) instead of UDP: each is
  delivered whole, in order, at once (the emulator's fault injection, on simulated time, still
  applies);
- the clock is a `LockstepClock`: each `wait()` advances simulated time by one control period
  and, in that call, runs the emulator for exactly that period (it takes the commands the loop
  sent, steps the physics at the plant rate, 20 steps of 1 ms, and sends feedback at its rate,
  every 4 steps). The loop's deadlines are never missed and its feedback is never late, whatever
  the machine's load.
Two runs with the same inputs give identical logs, so claims about the hardware path's tracking
accuracy are tested here; the real-time loopback tests show liveness and safety.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np

from smp_flightsim.closedloop.reference import SampledReference
from smp_flightsim.control.interface import Controller
from smp_flightsim.hardware.config import HardwareConfig
from smp_flightsim.hardware.emulator import EmulatorParams, RigEmulator
from smp_flightsim.hardware.endpoint import Address
from smp_flightsim.hardware.link import HardwareRun, run_on_rig
from smp_flightsim.realtime.clock import LoopStats


class MemorySocket:
    """One end of an in-memory datagram pair, with the methods `Endpoint` uses of a UDP socket
    (non-blocking only). A datagram sent to the other end's address lands in its queue; one sent
    anywhere else, or to a closed end, is lost, as UDP would lose it."""

    def __init__(self, address: Address) -> None:
        self._address = address
        self._queue: deque[tuple[bytes, Address]] = deque()
        self._other: MemorySocket | None = None
        self.closed = False

    def sendto(self, data: bytes, address: Address, /) -> int:
        if self.closed:
            raise OSError("send on a closed in-memory socket")
        other = self._other
        if other is not None and not other.closed and tuple(address) == other._address:
            other._queue.append((bytes(data), self._address))
        return len(data)

    def recvfrom(self, bufsize: int, /) -> tuple[bytes, Address]:
        if not self._queue:
            raise BlockingIOError("no datagram waiting")
        data, address = self._queue.popleft()
        return data[:bufsize], address

    def getsockname(self) -> Address:
        return self._address

    def setblocking(self, flag: bool, /) -> None:
        if flag:
            raise ValueError("in-memory sockets are non-blocking only")

    def close(self) -> None:
        self.closed = True
        self._queue.clear()


def socket_pair(a: Address = ("memory", 1), b: Address = ("memory", 2)) -> tuple[MemorySocket, MemorySocket]:
    """Two in-memory sockets at addresses a and b, each delivering to the other."""
    sa, sb = MemorySocket(a), MemorySocket(b)
    sa._other, sb._other = sb, sa
    return sa, sb


class LockstepClock:
    """The link's `Clock` on simulated time: `wait` advances one period and runs `emulator` to it."""

    def __init__(self, emulator: RigEmulator, period_ns: int) -> None:
        if period_ns <= 0 or period_ns % round(1e9 / emulator.params.plant.plant_rate_hz):
            raise ValueError(f"the control period ({period_ns} ns) must be a whole number of plant steps")
        self.period_ns = period_ns
        self.stats = LoopStats(period_ns)
        self._emulator = emulator
        self._now_ns = emulator.time_ns

    def now_ns(self) -> int:
        return self._now_ns

    def wait(self) -> int:
        """One period: the emulator serves the link and steps until the next deadline (a dead one,
        `die_after_s`, does nothing); never late."""
        self._now_ns += self.period_ns
        self._emulator.run_until(self._now_ns)
        self.stats.lateness_ns.append(0)
        return 1


class Lockstep:
    """An emulated rig in this process on simulated time: the clock, the transport and the
    configuration with which `run_on_rig` (or `run.flight_on_rig_logged`) flies it."""

    def __init__(self, params: EmulatorParams = EmulatorParams()) -> None:
        self.transport, rig_end = socket_pair()
        self.address = rig_end.getsockname()
        self.emulator = RigEmulator(params, self.address, transport=rig_end)

    def clock(self, period_ns: int) -> LockstepClock:
        return LockstepClock(self.emulator, period_ns)

    def connect(self, address: Address = ("memory", 3)) -> MemorySocket:
        """A new in-memory socket at `address` delivering to the rig (and the rig's answers to it,
        when it is the rig's peer), in place of the one before: another host on the rig's network
        (a second flight, or a forged sender in the tests)."""
        sock, rig_end = MemorySocket(address), self.emulator.endpoint.sock
        assert isinstance(rig_end, MemorySocket)
        sock._other, rig_end._other = rig_end, sock
        return sock

    def config(self, base: HardwareConfig | None = None) -> HardwareConfig:
        """`base` (default settings if None) aimed at this rig, without real-time priority."""
        return replace(base or HardwareConfig(self.address), rig=self.address, realtime_priority=False)

    def run_on_rig(self, controller: Controller[Any], reference: SampledReference, config: HardwareConfig | None = None,
            on_row: Callable[[np.ndarray], None] | None = None) -> HardwareRun:  # fmt: skip
        """`run_on_rig` on this rig."""
        return run_on_rig(controller, reference, self.config(config), on_row, clock=self.clock, transport=self.transport)

    def close(self) -> None:
        self.emulator.close()
        self.transport.close()


def run_lockstep(controller: Controller[Any], reference: SampledReference, params: EmulatorParams = EmulatorParams(),
                 config: HardwareConfig | None = None) -> tuple[HardwareRun, dict[str, int]]:  # fmt: skip
    """Fly `reference` in lock-step on a fresh emulated rig: the run and the emulator's counts."""
    rig = Lockstep(params)
    try:
        return rig.run_on_rig(controller, reference, config), rig.emulator.stats()
    finally:
        rig.close()
