"""`python -m bench.plant_instructions [--short N1] [--long N2] [--repeat K]`: machine instructions
per simulated plant step, a load-independent measure of the plant's cost.

Wall time on a shared VM varies by half from minute to minute; the number of instructions a step
executes does not. This runs one child process under `valgrind --tool=callgrind` with the
instrumentation off (`--instr-atstart=no`: Python's start-up, the numba import and the cache load
run at near native speed and are not counted). The child sets up the plant of `python -m bench`'s
`plant_step` (rig preset, seed 1, u = [0, 0, m g, 0.5, 0.2, -0.3]), reserves its noise, then
switches callgrind's instrumentation on around exactly two compiled `advance` calls, of N1
(default 2000) and then N2 (22000) steps, dumping callgrind's counters after each (client
requests from a three-function C helper compiled here with `cc` against valgrind's
`callgrind.h`). The fixed cost of a call (ctypes, the entry point, the last derivative) cancels:

    instructions per step = (I(N2 call) - I(N1 call)) / (N2 - N1)

The count is deterministic to well under one instruction per step (run it with `--repeat 2`).
The child first warms the numba cache without valgrind (an edit under smp_flightsim compiles
everything once, 30-60 s). Takes about a minute. Needs valgrind, its headers (callgrind.h) and a
C compiler. `--child` is the measured process itself.

`--moving`: the plant as a closed loop drives it, in 20-step advances (50 Hz control) called from
Python: a PD force (150 kg x (16 s^-2, 8 s^-1)) makes the cockpit centre circle 3 cm round its start
at 0.2 Hz, a 3 N m roll torque swings at 0.3 Hz (u[4:6] = 0.2, -0.3 N m): the stages move all the time (with the default u they stand still and the cockpit only creeps on
its rotational axes against the friction). The count per step then includes 1/20 of a Python
call of `advance` (the same before and after a change of the plant).
"""

from __future__ import annotations

import argparse
import ctypes
import math
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

_HELPER_C = r"""
#include <valgrind/callgrind.h>
void cg_start(void) { CALLGRIND_START_INSTRUMENTATION; }
void cg_stop(void) { CALLGRIND_STOP_INSTRUMENTATION; }
void cg_dump(void) { CALLGRIND_DUMP_STATS; }
"""


def build_helper(folder: Path) -> Path:
    """Compile the client-request helper into folder; its path."""
    src, lib = folder / "cg_helper.c", folder / "cg_helper.so"
    src.write_text(_HELPER_C)
    subprocess.run(["cc", "-O2", "-shared", "-fPIC", "-o", str(lib), str(src)], check=True)
    return lib


def child(n1: int, n2: int, helper: str | None, moving: bool = False) -> None:
    """Set up the plant, reserve the noise of n1 + n2 steps and advance n1, then n2 steps, each
    stretch alone under callgrind's instrumentation (when helper is given) and dumped. moving:
    in 20-step advances under a turning horizontal force and a roll torque (see `main`)."""
    from smp_flightsim.model.plant import PlantParams, SimulatedPlant
    from smp_flightsim.model.uncertainty import preset

    p = SimulatedPlant(PlantParams(uncertainty=preset("rig")), seed=1)
    u = np.array([0, 0, 150 * 9.81, 0.5, 0.2, -0.3])
    fixed, dt, ou_on, advance = p._fixed, p.dt_s, p._ou_on, p._advance
    if moving:
        per = p.rows_per_advance(20)
        rows, first = p.reserve(1, (n1 // 20 + n2 // 20) * per)
        second = first + n1 // 20 * per
        x, v, p0 = p.buffers.x, p.buffers.v, p.buffers.x[0:3].copy()
        k = [0]

        def run(n: int, row: int) -> None:  # 20-step advances (a 50 Hz loop's), u as in the module docstring
            for _ in range(n // 20):
                t = 0.02 * k[0]
                k[0] += 1
                c, s_ = math.cos(math.tau * 0.2 * t), math.sin(math.tau * 0.2 * t)
                ref, ref_v = (0.03 * c, 0.03 * s_), (-0.03 * math.tau * 0.2 * s_, 0.03 * math.tau * 0.2 * c)
                for i in range(2):
                    u[i] = 150.0 * (-16.0 * (x[i] - p0[i] - ref[i]) - 8.0 * (v[i] - ref_v[i]))
                u[3] = 3.0 * math.sin(math.tau * 0.3 * t)
                p._u[:] = u
                advance(*fixed, dt, 20, rows, row, ou_on)
                row += per

    else:
        rows, first = p.reserve(1, p.rows_per_advance(n1) + p.rows_per_advance(n2))
        second = first + p.rows_per_advance(n1)
        p._u[:] = u

        def run(n: int, row: int) -> None:
            advance(*fixed, dt, n, rows, row, ou_on)

    if helper:
        cg = ctypes.CDLL(helper)
        start, stop, dump = cg.cg_start, cg.cg_stop, cg.cg_dump
        dump()  # whatever came before (nothing is instrumented yet) goes to its own part
        start()
        run(n1, first)
        stop()
        dump()
        start()
        run(n2, second)
        stop()
        dump()
    else:
        run(n1, first)
        run(n2, second)
    print(repr(float(p.buffers.x[3])), int(p.buffers.step[0]))


def _parts(out_prefix: Path) -> list[int]:
    """The instruction totals of callgrind's dump parts, in order."""
    counts = []
    for f in sorted(out_prefix.parent.glob(out_prefix.name + "*"), key=lambda f: int(f.name.rsplit(".", 1)[-1]) if f.name.rsplit(".", 1)[-1].isdigit() else 0):
        text = f.read_text()
        m = re.search(r"^part:\s*(\d+)", text, re.M)
        t = re.search(r"^totals:\s*(\d+)", text, re.M)
        if m and t:
            counts.append((int(m.group(1)), int(t.group(1))))
    return [c for _, c in sorted(counts)]


def measure(n1: int, n2: int, valgrind: str = "valgrind", moving: bool = False) -> float:
    """Instructions per plant step (see the module docstring)."""
    env = dict(os.environ, PYTHONHASHSEED="0", PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    me = [sys.executable, "-m", "bench.plant_instructions"]
    subprocess.run([*me, "--child", "--short", "10", "--long", "20"], cwd=ROOT, env=env, check=True, capture_output=True)  # warm the cache
    with tempfile.TemporaryDirectory() as tmp:
        helper = build_helper(Path(tmp))
        prefix = Path(tmp) / "cg.out"
        cmd = [valgrind, "--tool=callgrind", "--instr-atstart=no", f"--callgrind-out-file={prefix}", *me, "--child",
               "--short", str(n1), "--long", str(n2), "--helper", str(helper), *(["--moving"] if moving else [])]  # fmt: skip
        r = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
        if r.returncode != 0:
            raise RuntimeError(f"valgrind failed:\n{r.stderr[-3000:]}")
        counts = _parts(prefix)
    # parts: 1 the start-up (uninstrumented: ~0), 2 the N1 call, 3 the N2 call, 4 the exit
    if len(counts) < 3:
        raise RuntimeError(f"expected callgrind's dump parts, got {counts}")
    i1, i2 = counts[1], counts[2]
    print(f"I(advance {n1}) = {i1}, I(advance {n2}) = {i2}")
    return (i2 - i1) / (n2 - n1)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--short", type=int, default=2000, help="N1 plant steps (default %(default)s)")
    ap.add_argument("--long", type=int, default=22000, help="N2 plant steps (default %(default)s)")
    ap.add_argument("--repeat", type=int, default=1, help="measure this many times (to see it is deterministic)")
    ap.add_argument("--valgrind", default="valgrind")
    ap.add_argument("--moving", action="store_true", help="20-step advances (a 50 Hz loop's) under a force that moves the stages (see above)")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--helper", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        child(args.short, args.long, args.helper, args.moving)
        return
    if not 0 < args.short < args.long:
        ap.error("need 0 < --short < --long")
    for _ in range(args.repeat):
        print(f"instructions per plant step{' (--moving)' if args.moving else ''}: {measure(args.short, args.long, args.valgrind, args.moving):.1f}")


if __name__ == "__main__":
    main()
