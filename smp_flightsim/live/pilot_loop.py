"""`live --pilot`: the pilot's JSBSim flown in real time in a thread of its own, its samples sent
as net-FDM datagrams to the live loop's own UDP port (so they pass the same gate as any
simulator's); its controls come from whoever holds the `Pilot` (the viewer's Pilot panel, wired
by `launch.py live --pilot`), its status goes to `on_status`.

A Reset puts the aircraft back at its start, behind where it flew: the gate drops the first
packets as late ones, then takes the new track (`telemetry.REJOIN_PACKETS`). A Trim restarts the
aircraft level where it is. Either way the aircraft's attitude steps and the rotation stage
(`cueing.rotation`) turns the platform there within the drives' limits.
"""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Callable

from smp_flightsim.live.netfdm import encode
from smp_flightsim.live.pilot import Pilot

STEP_S = 0.02


class PilotThread:
    """`pilot` flying while the run lasts, its samples sent to `address`; a diverged flight's one
    line goes to `on_status` (nothing is sent until a Reset)."""

    def __init__(self, pilot: Pilot, address: tuple[str, int], on_status: Callable[[str], None]) -> None:
        self.pilot = pilot
        self.address = address
        self.on_status = on_status
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="pilot", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            due = time.monotonic()
            while not self._stop.is_set():
                due += STEP_S
                try:
                    for s in self.pilot.advance(STEP_S):
                        sock.sendto(encode(s), self.address)
                except ValueError as exc:  # a diverged flight: nothing is sent until Reset
                    self.on_status(f"**{exc}**")
                    time.sleep(STEP_S)
                    continue
                left = due - time.monotonic()
                if left > 0:
                    time.sleep(left)
                else:
                    due = time.monotonic()  # fell behind (a stall): fly on from now, do not race to catch up

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
