"""Telemetry in: net-FDM datagrams, checked before anything uses them.

`TelemetryGate` (no clock, no socket) decides for each datagram whether it is used, and counts
every one it drops by reason:
- "size", "version", "non-finite", "implausible": `netfdm.decode`'s reasons;
- "duplicate": byte for byte one of the last `DUPLICATE_HISTORY` packets accepted (a frozen or
  paused sender repeats its packet: repeats do not count as telemetry, so a paused simulator
  parks the platform);
- "reordered": older than the newest packet accepted. A net-FDM packet has no sequence number
  and JSBSim writes a constant time stamp (`cur_time` 1234567890), so age is judged from the
  flight itself: a flying aircraft moves along its velocity, and a packet whose position lies
  behind the newest accepted one along that velocity (by more than `REORDER_TOLERANCE_M`) was
  sent before it: it arrived late, after a newer packet. Below `ORDER_MIN_SPEED_M_S` the order
  cannot be judged and packets are taken as they come (an aircraft that does not move gives the
  same cue either way). A sender that jumps back (JSBSim's trim and FlightGear's reset put the
  aircraft back where it started) sends packets far behind the newest accepted one (more than
  `REJOIN_BEHIND_S` of its travel) but each ahead of the one before: after `REJOIN_PACKETS` such
  packets in a row the gate takes the new track (counted in "jumps"; late packets lie within a
  few packets' travel). Whatever its attitude does then is for the supervisor (`cueing`), which
  blends to an attitude that jumps. A
  packet that is delayed without being overtaken cannot be told from one sent late; the live loop's loss timer (`supervisor`) bounds what a silent gap does.
- "other-sender": from another address than the sender the gate is locked to: the first sender
  whose packet is accepted; `release` (the live loop calls it once the platform is parked after a
  loss) lets the next sender, e.g. a restarted simulator, take over.

`UdpTelemetry` is the socket: a thread receives datagrams, takes their arrival time from the
kernel's stamp (on Linux; the thread's own reading otherwise) on the monotonic clock and offers
them to its gate; `poll` hands the accepted ones over.
"""

from __future__ import annotations

import contextlib
import math
import socket
import struct
import threading
import time
from collections import deque
from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from smp_flightsim.geometry import attitude as att
from smp_flightsim.live.netfdm import NetFdmSample, PacketError, decode

Address = tuple[str, int]
DUPLICATE_HISTORY = 16
REORDER_TOLERANCE_M = 1e-3
ORDER_MIN_SPEED_M_S = 1.0
REJOIN_PACKETS = 5
REJOIN_BEHIND_S = 0.25  # of the aircraft's travel
EARTH_RADIUS_M = 6_371_000.0
_SO_TIMESTAMPNS = 35  # Linux's SO_TIMESTAMPNS (= SCM_TIMESTAMPNS); Python's socket module does not name it
DROP_REASONS = ("size", "version", "non-finite", "implausible", "duplicate", "reordered", "other-sender")


class Arrival(NamedTuple):
    """An accepted packet: when it arrived (ns, the receiver's monotonic clock) and what it says."""

    arrival_ns: int
    sample: NetFdmSample


def _north_east_down_m(s: NetFdmSample, ref: NetFdmSample) -> np.ndarray:
    """s's position relative to ref's (m, NED, the local flat-earth approximation: packets a
    fraction of a second apart are metres apart)."""
    d_lon = math.remainder(s.longitude_rad - ref.longitude_rad, 2.0 * math.pi)
    return np.array([(s.latitude_rad - ref.latitude_rad) * EARTH_RADIUS_M, d_lon * EARTH_RADIUS_M * math.cos(ref.latitude_rad),
                     ref.altitude_m - s.altitude_m])  # fmt: skip


def _behind_m(s: NetFdmSample, ref: NetFdmSample) -> float:
    """How far s lies behind ref along ref's velocity (m), when by more than `REORDER_TOLERANCE_M`;
    else 0 (also when ref moves slower than `ORDER_MIN_SPEED_M_S`: no order to judge)."""
    v = _velocity_ned_m_s(ref)
    speed = float(np.linalg.norm(v))
    back = -float(_north_east_down_m(s, ref) @ v) / speed if speed >= ORDER_MIN_SPEED_M_S else 0.0
    return back if back > REORDER_TOLERANCE_M else 0.0


def _velocity_ned_m_s(s: NetFdmSample) -> np.ndarray:
    out = np.empty(3)
    att.rotate_into(s.quaternion(), np.asarray(s.velocity_body_m_s, dtype=np.float64), out)
    return out


class TelemetryGate:
    """Which datagrams the live loop uses (module docstring); `counts` per reason and "accepted"."""

    def __init__(self) -> None:
        self.counts = dict.fromkeys(("accepted", *DROP_REASONS), 0)
        self.sender: Address | None = None
        self.sender_changes = 0
        self._previous_sender: Address | None = None
        self._recent: deque[bytes] = deque(maxlen=DUPLICATE_HISTORY)
        self._last: NetFdmSample | None = None
        self._behind: list[NetFdmSample] = []  # packets behind the newest, each ahead of the one before (a jump back?)
        self.jumps = 0

    def offer(self, data: bytes, sender: Address, arrival_ns: int) -> Arrival | None:
        """The packet as an `Arrival` if it is used, else None (counted under its reason)."""
        if self.sender is not None and sender != self.sender:
            return self._drop("other-sender")
        try:
            s = decode(data)
        except PacketError as exc:
            return self._drop(exc.reason)
        if data in self._recent:
            return self._drop("duplicate")
        if self._last is not None and self.sender is not None and (back := _behind_m(s, self._last)) > 0.0:
            far = back > REJOIN_BEHIND_S * float(np.linalg.norm(_velocity_ned_m_s(self._last)))
            self._behind = [*self._behind, s] if far and self._behind and _behind_m(s, self._behind[-1]) <= 0.0 else ([s] if far else [])
            if len(self._behind) < REJOIN_PACKETS:
                return self._drop("reordered")
            self.jumps += 1
        self._behind = []
        if self.sender is None:
            if self._previous_sender is not None and sender != self._previous_sender:
                self.sender_changes += 1
            self.sender = self._previous_sender = sender
        self._recent.append(bytes(data))
        self._last = s
        self.counts["accepted"] += 1
        return Arrival(arrival_ns, s)

    def release(self) -> None:
        """Let the next sender's packets in (the platform is parked; a new simulator may take over),
        judging their order afresh."""
        self.sender, self._last, self._behind = None, None, []

    def dropped(self) -> int:
        return sum(self.counts[r] for r in DROP_REASONS)

    def report(self) -> dict[str, int]:
        """The counts, the sender changes and the jumps back followed."""
        return dict(self.counts) | {"sender_changes": self.sender_changes, "jumps": self.jumps}

    def _drop(self, reason: str) -> None:
        self.counts[reason] += 1


class UdpTelemetry:
    """Net-FDM over UDP on `listen` (host, port; port 0: any free one, see `address`). OSError
    when the address cannot be bound."""

    def __init__(self, listen: Address) -> None:
        self.gate = TelemetryGate()
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._sock.bind(listen)
        except OSError:
            self._sock.close()
            raise
        self._sock.settimeout(0.1)
        with contextlib.suppress(OSError):  # Linux: the kernel stamps each datagram's arrival
            self._sock.setsockopt(socket.SOL_SOCKET, _SO_TIMESTAMPNS, 1)
        self.address: Address = self._sock.getsockname()
        self._lock = threading.Lock()
        self._ready: list[Arrival] = []
        self._closed = threading.Event()
        self._thread = threading.Thread(target=self._receive, name="telemetry", daemon=True)
        self._thread.start()

    def _receive(self) -> None:
        while not self._closed.is_set():
            try:
                data, anc, _, sender = self._sock.recvmsg(2048, socket.CMSG_SPACE(16))
            except TimeoutError:
                continue
            except OSError:
                if self._closed.is_set():
                    return
                continue
            now = time.monotonic_ns()
            with self._lock:
                got = self.gate.offer(data, sender, min(now, self._kernel_stamp(anc, now)))
                if got is not None:
                    self._ready.append(got)

    def _kernel_stamp(self, ancillary: list[tuple[int, int, bytes]], now_ns: int) -> int:
        """The kernel's receive time of a datagram on the monotonic clock (it stamps it on the
        wall clock, `SO_TIMESTAMPNS`: moved over by the two clocks' offset now), or now_ns when
        there is none. A receiver thread that the machine's load keeps waiting would otherwise
        stamp packets late and bunched."""
        for level, kind, raw in ancillary:
            if level == socket.SOL_SOCKET and kind == _SO_TIMESTAMPNS and len(raw) >= 16:
                sec, nsec = struct.unpack("qq", raw[:16])
                return sec * 1_000_000_000 + nsec - (time.time_ns() - now_ns)
        return now_ns

    def poll(self) -> list[Arrival]:
        """The packets accepted since the last poll, oldest first."""
        with self._lock:
            out, self._ready = self._ready, []
        return out

    def release(self) -> None:
        with self._lock:
            self.gate.release()

    def counts(self) -> dict[str, int]:
        with self._lock:
            return self.gate.report()

    def close(self) -> None:
        self._closed.set()
        self._thread.join(timeout=1.0)  # it wakes within its 0.1 s receive timeout
        self._sock.close()


class ScriptedTelemetry:
    """Datagrams with given arrival times (ns, on `now`'s clock), offered to a gate as `now()`
    passes them: a sender on simulated time, for tests and the bench."""

    def __init__(self, datagrams: list[tuple[int, bytes, Address]], now: Callable[[], int]) -> None:
        self.gate = TelemetryGate()
        self._pending = deque(sorted(datagrams, key=lambda d: d[0]))
        self._now = now

    def poll(self) -> list[Arrival]:
        out: list[Arrival] = []
        now = self._now()
        while self._pending and self._pending[0][0] <= now:
            t, data, sender = self._pending.popleft()
            if (got := self.gate.offer(data, sender, t)) is not None:
                out.append(got)
        return out

    def release(self) -> None:
        self.gate.release()

    def counts(self) -> dict[str, int]:
        return self.gate.report()
