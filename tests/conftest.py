"""Shared fixtures: short closed-loop runs written to temporary folders; the real-time tests' rule for a
run stopped by a stall of the machine (`stopped_by_stall`)."""

from __future__ import annotations

import contextlib
import math
import warnings
from pathlib import Path
from typing import Any

import pytest

from smp_flightsim.closedloop.logged import simulate_logged
from smp_flightsim.closedloop.loop import SimConfig
from smp_flightsim.closedloop.reference import Sinusoid
from smp_flightsim.control.computed_torque import ComputedTorquePD
from smp_flightsim.hardware.config import HardwareConfig
from smp_flightsim.hardware.emulator import EmulatorParams
from smp_flightsim.hardware.safety import SafetyParams
from smp_flightsim.model.plant import InitialState, PlantParams
from smp_flightsim.model.uncertainty import preset
from smp_flightsim.runlog import RunLog

SINE_ROLL = Sinusoid(amplitude=(0, 0, 0, 0.5, 0, 0), frequency_hz=0.05)


def run_to_file(path: Path, seed: int = 3, duration_s: float = 4.0, uncertainty: str = "rig") -> RunLog:
    controller = ComputedTorquePD()
    plant = PlantParams(uncertainty=preset(uncertainty))
    config = SimConfig(duration_s, seed=seed)
    return simulate_logged(controller, SINE_ROLL, plant, config, InitialState(), path, {"scenario": "test"}).log


@pytest.fixture
def logged_run(tmp_path: Path) -> tuple[Path, RunLog]:
    path = tmp_path / "run.csv"
    return path, run_to_file(path)


# The real-time tests (marked `realtime`): a run stopped by a stall of the machine, told apart from
# a failure on the loops' own evidence. A shared VM now and then holds a whole process for tens of
# milliseconds; a stall longer than a watchdog rightly stops a flight, with the very message a link
# regression stops it with. The message alone never excuses a run: only the loops' records of how
# late they ran do.

FEEDBACK_WATCHDOG_MS = 1e3 * SafetyParams().watchdog_cycles / HardwareConfig.control_rate_hz  # the outer loop's: 3 periods, 60 ms
RIG_WATCHDOG_MS = 1e3 * EmulatorParams().watchdog_s  # the (emulated) rig's command watchdog, 100 ms
# a watchdog's stop message -> the watchdog that tripped (ms)
WATCHDOG_STOPS = {"feedback lost": FEEDBACK_WATCHDOG_MS, "its watchdog tripped": RIG_WATCHDOG_MS}


class StalledRunFlownAgain(UserWarning):
    """A real-time run was stopped by a stall its evidence explains, and is flown again (once)."""


def emulator_stats(stderr: str) -> dict[str, float]:
    """The `k v` pairs `emulate-hardware` prints at its end ("emulator <why>; k v, k v, ..."); {}
    when it printed none (killed, or never started)."""
    ends = [line for line in stderr.splitlines() if line.startswith("emulator ") and "; " in line]
    stats: dict[str, float] = {}
    for pair in ends[-1].rpartition("; ")[2].split(", ") if ends else []:
        key, _, value = pair.rpartition(" ")
        with contextlib.suppress(ValueError):
            stats[key] = float(value)
    return stats


def _ms(value: Any) -> float:
    return float(value) if isinstance(value, int | float) and math.isfinite(value) else 0.0


def stall_evidence(summary: dict[str, Any], emulator_stderr: str) -> tuple[float, float, str]:
    """(the outer loop's max lateness, the emulator's max tick lateness, both records in words):
    the outer loop's from the sidecar's `loop` (`realtime.clock.LoopStats`), the emulator's from
    its stats line (`RigEmulator.stats`)."""
    loop, emu = summary.get("loop") or {}, emulator_stats(emulator_stderr)
    outer, inner = _ms(loop.get("jitter_max_ms")), _ms(emu.get("tick_late_max_ms"))
    words = (f"outer loop: max lateness {outer:.1f} ms (p99 {_ms(loop.get('jitter_p99_ms')):.2f} ms), {loop.get('missed_deadlines')} missed "
             f"deadlines over {loop.get('periods')} periods; emulator: "
             + (f"max tick lateness {inner:.1f} ms, {emu.get('ticks_late_over_60ms', 0):.0f} ticks later than 60 ms and "
                f"{emu.get('ticks_late_over_100ms', 0):.0f} later than 100 ms of {emu.get('ticks', 0):.0f}, {emu.get('stalls', 0):.0f} "
                f"stalls ({emu.get('stalled_ms', 0):.0f} ms paused)" if emu else "no stats (it printed none)"))  # fmt: skip
    return outer, inner, words


def stopped_by_stall(summary: dict[str, Any], emulator_stderr: str, again: bool) -> bool:
    """Whether a real-time run (its sidecar's `summary`, the emulator's stderr) was stopped by a
    stall of the machine, which alone lets a test fly it again, once. The rule:
    - its stop reason is not a watchdog's ("feedback lost", "its watchdog tripped"): False, the
      test's own assertions judge the run;
    - it is, and a stall long enough to explain it was recorded: the outer loop's max lateness at
      or beyond its feedback watchdog (60 ms), or the emulator's max tick lateness at or beyond the
      watchdog that tripped (60 ms for "feedback lost", the rig's 100 ms for "its watchdog
      tripped"): True, once the run is asserted to have stopped safely (the ramp to zero within
      0.2 s); on the flight flown again (`again`) that fails the test, the claim unchecked;
    - it is, without such a stall: the test fails, with the evidence: that is a link failure."""
    stop = summary.get("stop") or {}
    reason = str(stop.get("reason"))
    tripped = next((ms for message, ms in WATCHDOG_STOPS.items() if message in reason), None)
    if tripped is None:
        return False
    outer, inner, evidence = stall_evidence(summary, emulator_stderr)
    assert outer >= FEEDBACK_WATCHDOG_MS or inner >= tripped, (
        f"stopped with {reason!r} but no stall explains it (needs the outer loop >= {FEEDBACK_WATCHDOG_MS:g} ms late or the emulator >= "
        f"{tripped:g} ms): {evidence}")  # fmt: skip
    assert stop.get("ramp_s") is not None and stop["ramp_s"] <= 0.2, f"a stalled run must still stop safely: {stop}"
    assert not again, f"stopped by a stall again on the flight flown again: {reason!r}; {evidence}"
    warnings.warn(f"flown again: stopped with {reason!r} by a stall: {evidence}", StalledRunFlownAgain, stacklevel=2)
    return True
