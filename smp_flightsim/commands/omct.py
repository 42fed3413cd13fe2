"""`launch.py omct`: the Objective Motion Cueing Test, the frequency response of the whole motion
system (`smp_flightsim.fidelity.omct`): the gain/phase tables on the terminal, omct.json and the
Bode PNGs in the results folder."""

from __future__ import annotations

import contextlib
import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from smp_flightsim.closedloop.warmup import ensure_compiled
from smp_flightsim.commands.errors import UserError
from smp_flightsim.commands.folders import new_results_folder
from smp_flightsim.fidelity.omct.design import FREQUENCIES_RAD_S, INPUTS, OmctConfig
from smp_flightsim.fidelity.omct.measure import LINEAR_SHARE_WARN, amplitude_warning, run_omct
from smp_flightsim.fidelity.omct.output import render_tables, to_json, write_bode
from smp_flightsim.files import write_atomic

RESULTS = ("omct.json", "omct-direct.png", "omct-cross.png")


@dataclass(frozen=True)
class OmctArgs:
    controller: str = "dob-smc"
    uncertainty: str = "rig"
    seed: int = 0
    out: Path | None = None
    json_path: Path | None = None
    jobs: int = 2
    runs_dir: Path = Path("runs")
    frequencies_rad_s: tuple[float, ...] = FREQUENCIES_RAD_S  # the test's 12; fewer only from code (tests)


def _results_folder(args: OmctArgs) -> Path:
    """--out (created; refused when it already holds a test's results), or a new
    runs/omct-<controller>-<UTC time>."""
    if args.out is not None:
        if args.out.exists() and not args.out.is_dir():
            raise UserError(f"--out {args.out} is a file; give a folder")
        taken = sorted(name for name in RESULTS if (args.out / name).exists())
        if taken:
            raise UserError(f"--out {args.out} already holds OMCT results ({', '.join(taken)}): choose another folder or remove them")  # fmt: skip
        try:
            args.out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise UserError(f"cannot create the results folder {args.out}: {exc.strerror or exc}") from None
        return args.out
    return new_results_folder(args.runs_dir, f"omct-{args.controller}")


def run(args: OmctArgs) -> int:
    """The test with the given controller and uncertainty. Exit 1 when any run (at the rule's or
    the small amplitude, or a null run) had a limit flag on a control step, when the rotation stage
    cut the aircraft's motion (a cue gap), or when a translational limit (the washout's input clip,
    position, velocity, acceleration) was used beyond `LINEAR_SHARE_WARN` (20 %) in a measurement
    window; each said on stderr (the figures then are not the response the test means). Points
    flagged amplitude-dependent are a warning on stderr too, but exit 0: that is the controlled
    platform's property, not a failure of the test. Exit 2 on bad arguments (`UserError`)."""
    if args.jobs < 1:
        raise UserError("--jobs must be at least 1")
    if args.seed < 0:
        raise UserError("--seed must be at least 0")
    if args.json_path is not None:
        if args.json_path.is_dir():
            raise UserError(f"--json {args.json_path} is a folder; give a file name")
        try:
            args.json_path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise UserError(f"--json {args.json_path}: cannot create its folder ({exc.strerror or exc})") from None
    cfg = OmctConfig(controller=args.controller, uncertainty=args.uncertainty, seed=args.seed,
                     frequencies_rad_s=args.frequencies_rad_s)  # fmt: skip
    out = _results_folder(args)
    try:
        return _measure(cfg, args, out)
    finally:
        with contextlib.suppress(OSError):
            if not any(out.iterdir()):
                out.rmdir()


def _measure(cfg: OmctConfig, args: OmctArgs, out: Path) -> int:
    ensure_compiled()
    start = time.perf_counter()
    runs = len(cfg.frequencies_rad_s) * (2 * len(INPUTS) + 1)
    print(f"OMCT of {cfg.controller} (uncertainty {cfg.uncertainty}, seed {cfg.seed}): {len(cfg.frequencies_rad_s)} frequencies x "
          f"{len(INPUTS)} inputs at two amplitudes and a null run each, {runs} runs on {args.jobs} process{'es' if args.jobs > 1 else ''}",
          flush=True)  # fmt: skip
    result = run_omct(cfg, args.jobs)
    doc = json.dumps(to_json(result), indent=2, allow_nan=False) + "\n"
    written = [out / "omct.json"] + ([args.json_path] if args.json_path is not None else [])
    try:
        for path in written:
            write_atomic(path, doc)
        written += write_bode(result, out)
    except OSError as exc:
        raise UserError(f"cannot write the results: {exc.strerror or exc} ({exc.filename})") from None
    print()
    print(render_tables(result))
    print()
    print(f"amplitudes: translation {cfg.limit_share:.0%} of the washout's input clip, position, velocity and acceleration limits "
          f"(designed steady state); rotation {cfg.rotation_share:.0%} of the rotation stage's allowance, at most "
          f"{math.degrees(cfg.max_angle_rad):.0f} deg (bounds of the measurement window; the start transient may exceed them), and "
          f"each again at {cfg.small_fraction:g} of that for the amplitude dependence. Settle {cfg.settle_time_constants:g} washout "
          f"time constants in whole periods, then at least {cfg.min_periods} periods and {cfg.min_measure_s:g} s measured; the null "
          "run's response removed")  # fmt: skip
    for line in result.warnings:
        print(f"warning: {line}", file=sys.stderr)
    if result.warnings:
        print(f"warning: exit status 1: {len(result.warnings)} run check(s) failed (a limit flag on a control step, a cue gap, or a "
              f"translational limit beyond {LINEAR_SHARE_WARN:.0%} while measured): the figures are not the response the test means",
              file=sys.stderr)  # fmt: skip
    dependent = amplitude_warning(result)
    if dependent is not None:
        print(f"warning: {dependent}", file=sys.stderr)
    wall = time.perf_counter() - start
    print(
        f"{runs} runs in {wall:.1f} s wall; {len(result.warnings)} failed run check(s), {len(result.amplitude_dependent)} "
        f"amplitude-dependent point(s); wrote {', '.join(str(p) for p in written)}"
    )
    return 1 if result.warnings else 0
