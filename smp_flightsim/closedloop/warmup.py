"""The first run after an install or an update compiles the simulator's kernels (numba), once.

numba compiles each kernel on first use and caches it (`jit`: one cache folder per version of the
installation). What `launch.py fly` needs takes about 29 s of one core to compile (measured per
function with numba's compile events, 2026-12-24: the plant 10.5 s, of which its step `advance`
4.5 s; the controller, estimator, washout filter and log writer 11.3 s; the rotation stage 3.5 s;
the closed loop that joins them 3.9 s), most of it numba's per-function work, which no
optimisation level changes (NUMBA_OPT 1, 2 and 3 within 10 %). `ensure_compiled` says so on the
terminal at once and, on two cores or more, compiles the controller's group in a second process
while this one compiles the plant and the rotation stage (disjoint kernels, into the shared cache),
then the closed loop here (loading the rest), so the run itself only loads: about `ESTIMATE_S` on
two cores. A marker in the cache folder records that it is done. Should the second process fail,
the run compiles as it goes, as numba always does.
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path
from typing import TextIO

import numpy as np

from smp_flightsim.jit import cache_dir
from smp_flightsim.pool import usable_cores

GROUPS = ("plant", "control", "rotation", "loop")  # the loop last: it joins the others
BESIDE = ("control",)  # compiled in the second process while this one compiles the others but the loop
ESTIMATE_S = {1: 35, 2: 20}  # the first run's compile, s, by cores (measured 2026-12-24: 19 s on 2 cores, 32 s on one)


def _marker() -> Path:
    return Path(cache_dir()) / "warm"


def ensure_compiled(stream: TextIO | None = None) -> None:
    """Compile the main job's kernels into the cache unless done for this version (see module
    docstring), saying so on `stream` (default: sys.stderr as it is when called)."""
    marker = _marker()
    if marker.exists():
        return
    stream = stream or sys.stderr
    cores = min(usable_cores(), 2)
    print(f"first run of this version: compiling the simulator with numba, once (about {ESTIMATE_S[cores]} s; "
          f"cached in {marker.parent})", file=stream, flush=True)  # fmt: skip
    start = time.perf_counter()
    if cores < 2:
        for group in GROUPS:
            compile_group(group)
    else:
        beside = subprocess.Popen([sys.executable, "-m", "smp_flightsim.closedloop.warmup", *BESIDE], stdout=subprocess.DEVNULL,
                                  stderr=subprocess.PIPE)  # fmt: skip
        for group in GROUPS[:-1]:
            if group not in BESIDE:
                compile_group(group)
        err = beside.communicate()[1]
        if beside.returncode != 0:
            last = err.decode(errors="replace").strip().splitlines()
            print(f"warning: compiling ahead failed ({', '.join(BESIDE)}: {last[-1] if last else 'no message'}); compiling as the run goes",
                  file=stream, flush=True)  # fmt: skip
            return
        compile_group(GROUPS[-1])
    marker.parent.mkdir(parents=True, exist_ok=True)
    marker.write_text(f"{time.perf_counter() - start:.1f} s\n")
    print(f"compiled in {time.perf_counter() - start:.0f} s", file=stream, flush=True)


def compile_group(group: str) -> None:
    """Compile (into the cache) one group of the main job's kernels by running them once."""
    if group == "plant":
        from smp_flightsim.closedloop.platform import platform_limits
        from smp_flightsim.model.plant import InitialState, PlantParams, SimulatedPlant, neutral_pose
        from smp_flightsim.model.uncertainty import preset

        plant = SimulatedPlant(PlantParams(uncertainty=preset("rig")))
        plant.reset(InitialState())
        plant.advance(np.zeros(6), 2)
        plant.measure(np.empty(7), np.empty(6))
        platform_limits()
        from smp_flightsim.closedloop.platform import rotation_capability  # shares the kinematics

        rotation_capability(plant.params.mechanical, np.tile(neutral_pose(plant.params.mechanical)[0:3], (2, 1)), np.zeros((2, 3)))
    elif group == "rotation":
        from cueing.cue_gap import cue_gap_summary
        from cueing.rotation import FeasibilityParams, FeasibleRotation, RotationCapability, RotationState

        cap = RotationCapability(np.tile(np.eye(3), (3, 1, 1)), np.zeros((3, 3)), np.ones(3), np.ones(3))
        quat, fast = np.tile([1.0, 0.0, 0.0, 0.0], (3, 1)), np.array([[3.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
        res = FeasibleRotation(FeasibilityParams(), 0.02).run(RotationState(), quat, fast, np.zeros((3, 3)), cap)
        res.locked[2] = True  # a gap that closes, so that the catch-up bound compiles too
        cue_gap_summary(np.array([0.0, 0.02, 0.04]), res, quat, fast, cap, FeasibilityParams())
    elif group == "control":
        import tempfile

        from cueing.filters import translation_filter
        from cueing.washout import _filter_states
        from smp_flightsim.closedloop.flight import TabulatedReference, reference_from_trajectory  # noqa: F401  (imports the washout)
        from smp_flightsim.control.dob_smc import DobSmc
        from smp_flightsim.control.interface import COMMAND_SIZE, DK_HAT, SIGMA, Measurement, ReferenceSample, U
        from smp_flightsim.runlog import RunLogWriter
        from smp_flightsim.runlog.rows import AT, record, reference_table

        pose = np.array([0.0, 0.0, 1.2, 1.0, 0.0, 0.0, 0.0])
        meas = Measurement(0.0, pose, np.zeros(6), np.array([0.515] * 3 + [0.0] * 3), np.zeros(6), 0)
        ref = ReferenceSample(pose, np.zeros(6), np.zeros(6))
        c = DobSmc()
        c.step(c.initial_state(meas, ref), meas, ref, 0.02)
        table, near = reference_table(np.zeros(2), np.tile(pose, (2, 1)), np.zeros((2, 6)), np.zeros((2, 6)))
        out = np.zeros(COMMAND_SIZE)
        record(AT, table[0], near, pose, np.zeros(6), pose, np.zeros(6), np.zeros(6), np.zeros(6), out[U], out[DK_HAT], out[SIGMA], 0, np.zeros(6),
               np.ones(6))  # fmt: skip
        f = translation_filter(2.5, 1.0, 0.25, 0.02)
        _filter_states(np.zeros((3, f.order)), np.zeros((2, 3)), f.a, f.b)
        with tempfile.TemporaryDirectory() as tmp, RunLogWriter(Path(tmp) / "warm.csv", {}) as writer:
            writer.write(table[0])
    elif group == "loop":
        from smp_flightsim.closedloop.loop import SimConfig, simulate
        from smp_flightsim.closedloop.reference import Hold
        from smp_flightsim.control.dob_smc import DobSmc
        from smp_flightsim.model.plant import PlantParams
        from smp_flightsim.model.uncertainty import preset

        simulate(DobSmc(), Hold(), PlantParams(uncertainty=preset("rig")), SimConfig(0.1))
    else:
        raise ValueError(f"unknown warm-up group {group!r}; choose from {', '.join(GROUPS)}")


if __name__ == "__main__":
    for name in sys.argv[1:]:
        compile_group(name)
