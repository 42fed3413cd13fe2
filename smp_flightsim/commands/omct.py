"""`launch.py omct`: the Objective Motion Cueing Test, the frequency response of the whole motion
system (`smp_flightsim.fidelity.omct`): the gain/phase tables on the terminal, omct.json and the
Bode PNGs in the results folder."""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import sys
import time
from dataclasses import replace
from pathlib import Path

from cueing.chain import Cueing
from smp_flightsim.closedloop.warmup import ensure_compiled
from smp_flightsim.commands import options
from smp_flightsim.commands.errors import UserError
from smp_flightsim.commands.folders import new_results_folder
from smp_flightsim.fidelity.omct.design import INPUTS, OmctConfig
from smp_flightsim.fidelity.omct.measure import LINEAR_SHARE_WARN, amplitude_warning, run_omct
from smp_flightsim.fidelity.omct.output import render_comparison, render_tables, to_json, write_bode
from smp_flightsim.files import write_atomic

RESULTS = ("omct.json", "omct-direct.png", "omct-cross.png")


HELP = "the objective motion cueing test: frequency response of washout, rotation stage, controller and plant (Bode PNGs, JSON)"
DESCRIPTION = ("Drives the whole motion system with one sine at a time at the 12 frequencies 10^(k/5) rad/s, k = -5..6 "
               "(ICAO Doc 9625's OMCT): roll, pitch and yaw rate in -> platform rate; surge, sway and heave specific force in -> platform "
               "specific force at the pilot; the cross-couplings pitch->surge, roll->sway, surge->pitch, sway->roll. Amplitudes within 10 % of the "
               "tightest translational limit and 25 % of the rotation stage's allowance while measured, and each input again at a quarter of "
               "that (the amplitude dependence, flagged beyond 2 %); prints the gain/phase tables and writes omct.json and Bode PNGs in --out. "
               "Exit 1 when a run had a limit flag, a cue gap, or used a translational limit beyond 20 % while measured.")  # fmt: skip


def add_arguments(p: argparse.ArgumentParser) -> None:
    options.controller(p)
    options.uncertainty(p)
    options.seed(p)
    options.cueing(p)
    p.add_argument("--out", type=Path, default=None, metavar="DIR", help="results folder (default runs/omct-<controller>-<UTC time>)")
    p.add_argument("--json", dest="json_path", type=Path, default=None, metavar="FILE", help="also write the JSON to FILE")
    options.jobs(p)


def _results_folder(out: Path | None, controller: str) -> Path:
    """`out` (created; refused when it already holds a test's results), or a new
    runs/omct-<controller>-<UTC time>."""
    if out is not None:
        if out.exists() and not out.is_dir():
            raise UserError(f"--out {out} is a file; give a folder")
        taken = sorted(name for name in RESULTS if (out / name).exists())
        if taken:
            raise UserError(f"--out {out} already holds OMCT results ({', '.join(taken)}): choose another folder or remove them")  # fmt: skip
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise UserError(f"cannot create the results folder {out}: {exc.strerror or exc}") from None
        return out
    return new_results_folder(options.RUNS_DIR, f"omct-{controller}")


def run(args: argparse.Namespace) -> int:
    """The test with the given controller and uncertainty (`measure_into`). Exit 2 on bad arguments (`UserError`)."""
    if args.jobs < 1:
        raise UserError("--jobs must be at least 1")
    if args.seed < 0:
        raise UserError("--seed must be at least 0")
    rig = options.rig_of(args.uncertainty)
    cfg = OmctConfig(controller=args.controller, uncertainty=rig.locator, seed=args.seed, cueing=options.cueing_of(args))
    return measure_into(cfg, args.out, args.json_path, args.jobs)


def measure_into(cfg: OmctConfig, out: Path | None, json_path: Path | None, jobs: int) -> int:
    """The test of `cfg` in `jobs` processes, its results in `out` (default: a new results folder)
    and `json_path`. Exit 1 when any run (at the rule's or the small amplitude, or a null run) had a
    limit flag on a control step, when the rotation stage cut the aircraft's motion (a cue gap), or
    when a translational limit (the washout's input clip, position, velocity, acceleration) was used
    beyond `LINEAR_SHARE_WARN` (20 %) in a measurement window; each said on stderr (the figures then
    are not the response the test means). Points flagged amplitude-dependent are a warning on
    stderr too, but exit 0: that is the controlled platform's property, not a failure of the test."""
    if json_path is not None:
        if json_path.is_dir():
            raise UserError(f"--json {json_path} is a folder; give a file name")
        try:
            json_path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise UserError(f"--json {json_path}: cannot create its folder ({exc.strerror or exc})") from None
    out = _results_folder(out, cfg.controller)
    try:
        return _measure(cfg, out, json_path, jobs)
    finally:
        with contextlib.suppress(OSError):
            if not any(out.iterdir()):
                out.rmdir()


def _measure(cfg: OmctConfig, out: Path, json_path: Path | None, jobs: int) -> int:
    ensure_compiled()
    start = time.perf_counter()
    runs = len(cfg.frequencies_rad_s) * (2 * len(INPUTS) + 1)
    print(f"OMCT of {cfg.controller} (uncertainty {cfg.uncertainty}, seed {cfg.seed}): {len(cfg.frequencies_rad_s)} frequencies x "
          f"{len(INPUTS)} inputs at two amplitudes and a null run each, {runs} runs on {jobs} process{'es' if jobs > 1 else ''}",
          flush=True)  # fmt: skip
    result = run_omct(cfg, jobs)
    baseline = None
    if cfg.cueing.mode != "one-to-one":
        print(f"and one-to-one beside {cfg.cueing.mode}: {runs} runs more", flush=True)
        baseline = run_omct(replace(cfg, cueing=Cueing()), jobs)
    doc_json = to_json(result) | ({} if baseline is None else {"one_to_one": {k: to_json(baseline)[k] for k in ("responses", "checks")}})
    doc = json.dumps(doc_json, indent=2, allow_nan=False) + "\n"
    written = [out / "omct.json"] + ([json_path] if json_path is not None else [])
    try:
        for path in written:
            write_atomic(path, doc)
        written += write_bode(result, out, baseline)
    except OSError as exc:
        raise UserError(f"cannot write the results: {exc.strerror or exc} ({exc.filename})") from None
    print()
    print(render_tables(result))
    if baseline is not None:
        print(render_comparison(result, baseline))
    print()
    print(f"amplitudes: translation {cfg.limit_share:.0%} of the washout's input clip, position, velocity and acceleration limits "
          f"(designed steady state); rotation {cfg.rotation_share:.0%} of the rotation stage's allowance, at most "
          f"{math.degrees(cfg.max_angle_rad):.0f} deg (bounds of the measurement window; the start transient may exceed them), and "
          f"each again at {cfg.small_fraction:g} of that for the amplitude dependence. Settle {cfg.settle_time_constants:g} washout "
          f"time constants in whole periods, then at least {cfg.min_periods} periods and {cfg.min_measure_s:g} s measured; the null "
          "run's response removed")  # fmt: skip
    for line in result.warnings + (() if baseline is None else tuple(f"one-to-one: {w}" for w in baseline.warnings)):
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
        f"{runs * (1 if baseline is None else 2)} runs in {wall:.1f} s wall; {len(result.warnings)} failed run check(s), {len(result.amplitude_dependent)} "
        f"amplitude-dependent point(s); wrote {', '.join(str(p) for p in written)}"
    )
    return 1 if result.warnings else 0
