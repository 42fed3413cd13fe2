"""`launch.py campaign FILE.toml`: a Monte Carlo campaign over the rig's uncertainty (local pool
or a Dask cluster), or one of its samples flown again with its run log (`--sample`)."""

from __future__ import annotations

import datetime as dt
import os
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path

from tqdm import tqdm

from smp_flightsim.campaign import results as res
from smp_flightsim.campaign.executors import DaskError, run_dask, run_local
from smp_flightsim.campaign.run import SampleResult, Task, fly_task, prepare_cases, tasks, warm
from smp_flightsim.campaign.spec import Campaign, CampaignError, draw, load_campaign
from smp_flightsim.commands.errors import UserError
from smp_flightsim.warmup import ensure_compiled


@dataclass(frozen=True)
class CampaignArgs:
    path: Path
    out: Path | None = None
    dask: str | None = None
    jobs: int | None = None  # default: every core
    sample: int | None = None  # re-fly this sample ...
    case: str | None = None  # ... of this case
    controller: str | None = None  # ... with this controller
    log: Path | None = None  # its run log
    runs_dir: Path = Path("runs")


def _load(path: Path) -> Campaign:
    try:
        return load_campaign(path)
    except CampaignError as exc:
        raise UserError(str(exc)) from None


def run(args: CampaignArgs) -> int:
    """Exit status: 0 done (failed samples are results), 1 interrupted (what finished is written)."""
    campaign = _load(args.path)
    if args.sample is not None or args.case is not None or args.controller is not None or args.log is not None:
        return refly(campaign, args)
    if args.jobs is not None and args.jobs < 1:
        raise UserError("--jobs must be at least 1")
    if args.dask is not None and args.jobs is not None:
        raise UserError("--jobs is for the local pool; a Dask cluster runs as many tasks as it has workers")
    ensure_compiled()
    try:
        prepared = prepare_cases(campaign)
    except ValueError as exc:
        raise UserError(f"{args.path}: {exc}") from None
    todo = tasks(campaign, prepared)
    jobs = args.jobs or os.cpu_count() or 1
    executor = f"Dask cluster {args.dask}" if args.dask else f"a local pool of {min(jobs, len(todo))} processes"
    print(f"campaign {campaign.name}: {len(todo)} flights ({len(prepared.cases)} cases x {len(campaign.controllers)} controllers x "
          f"{campaign.samples} samples) on {executor}", flush=True)  # fmt: skip
    for case, ctrl, why in prepared.skipped:
        print(f"skipped {case} x {ctrl}: {why}", flush=True)
    out = args.out or args.runs_dir / f"campaign-{campaign.name}-{dt.datetime.now(dt.timezone.utc).strftime('%Y%m%dT%H%M%SZ')}"
    start = time.perf_counter()
    if args.dask:
        stream = run_dask(prepared, todo, args.dask, campaign.controllers, lambda line: print(line, flush=True))
    else:
        warm(campaign.controllers)
        stream = run_local(prepared, todo, jobs)
    done, interrupted = _collect(stream, len(todo))
    doc = res.summary(campaign, done, prepared.skipped, res.Outcome(executor, time.perf_counter() - start, len(todo), interrupted))
    print(res.report(campaign, doc))
    try:
        paths = res.write(campaign, done, doc, out)
    except OSError as exc:
        raise UserError(f"cannot write the results in {out}: {exc.strerror or exc}") from None
    print(f"\nwritten: {', '.join(str(p) for p in paths)}")
    return 1 if interrupted else 0


def _collect(stream: object, total: int) -> tuple[list[SampleResult], bool]:
    """The results with a progress bar and ETA on stderr (a line per 10 % when it is not a
    terminal); Ctrl-C stops the campaign and keeps what finished."""
    done: list[SampleResult] = []
    tty = sys.stderr.isatty()
    bar = tqdm(total=total, unit="flight", file=sys.stderr, disable=not tty, smoothing=0.1)
    start, step = time.perf_counter(), max(1, total // 10)
    try:
        for r in stream:  # type: ignore[attr-defined]
            done.append(r)
            bar.update(1)
            if not tty and (len(done) % step == 0 or len(done) == total):
                print(tqdm.format_meter(len(done), total, time.perf_counter() - start, unit="flight"), file=sys.stderr, flush=True)
    except KeyboardInterrupt:
        print(f"\ninterrupted: {len(done)} of {total} flights finished; writing those", file=sys.stderr, flush=True)
        return done, True
    except DaskError as exc:
        raise UserError(str(exc)) from None
    finally:
        bar.close()
    return done, False


def refly(campaign: Campaign, args: CampaignArgs) -> int:
    """Fly one sample of one case and controller again and write its run log."""
    if args.sample is None or args.case is None or args.controller is None:
        raise UserError("re-flying a sample needs --sample, --case and --controller (the summary's worst samples give them)")
    if args.dask is not None or args.out is not None or args.jobs is not None:
        raise UserError("--sample flies one sample here: --dask, --jobs and --out are for the whole campaign (its run log: --log)")
    if not 0 <= args.sample < campaign.samples:
        raise UserError(f"--sample must lie in 0 .. {campaign.samples - 1} (the campaign draws {campaign.samples} samples)")
    if args.case not in campaign.case_names:
        raise UserError(f"--case {args.case!r} is not in this campaign; its cases: {', '.join(campaign.case_names)}")
    if args.controller not in campaign.controllers:
        raise UserError(f"--controller {args.controller!r} is not in this campaign; its controllers: {', '.join(campaign.controllers)}")
    one = replace(campaign, maneuvers=tuple(m for m in campaign.maneuvers if m.name == args.case),
                  scenarios=tuple(s for s in campaign.scenarios if s.name == args.case))  # fmt: skip
    ensure_compiled()
    try:
        prepared = prepare_cases(one)
    except ValueError as exc:
        raise UserError(f"{args.path}: {exc}") from None
    for case, ctrl, why in prepared.skipped:
        if ctrl == args.controller:
            raise UserError(f"the campaign skips {case} x {ctrl}: {why}")
    sample = draw(campaign, args.sample)
    log = args.log or args.runs_dir / f"campaign-{campaign.name}-{args.case}-{args.controller}-sample{args.sample}.csv"
    if log.suffix != ".csv":
        raise UserError(f"--log {log}: a run log must end in .csv")
    try:
        r = fly_task(prepared, Task(args.case, args.controller, sample), log, {"name": campaign.name, "file": campaign.source, "seed": campaign.seed})
    except OSError as exc:
        raise UserError(f"cannot write the run log {log}: {exc.strerror or exc}") from None
    drawn = ", ".join(f"{k} {v:.4g}" for k, v in sample.values.items())
    print(f"{campaign.name}: {args.case} x {args.controller}, sample {args.sample} (plant seed {sample.plant_seed}{'; ' + drawn if drawn else ''})")
    if r.failure:
        print(f"FAILED: {r.failure}")
    else:
        print(f"attitude e_Max {r.emax['attitude']:.4g} deg, RMSE {r.rmse['attitude']:.4g} deg; position e_Max "
              f"{1000 * max(r.emax[a] for a in ('x', 'y', 'z')):.3g} mm; limit steps {r.limit_steps}")  # fmt: skip
    print(f"run log: {log} (launch.py view {log})")
    return 0
