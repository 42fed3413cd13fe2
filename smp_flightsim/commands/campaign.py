"""`launch.py campaign FILE.toml`: a Monte Carlo campaign over the rig's uncertainty (local pool
or a Dask cluster), or one of its samples flown again with its run log (`--sample`)."""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import sys
import time
from collections.abc import Iterable, Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any

from tqdm import tqdm

from smp_flightsim.campaign import results as res
from smp_flightsim.campaign.executors import DaskCluster, DaskError, Stopped, run_local
from smp_flightsim.campaign.run import SampleResult, Task, prepare_cases, simulate_sample, tasks, warm
from smp_flightsim.campaign.spec import Campaign, CampaignError, draw, load_campaign
from smp_flightsim.closedloop.warmup import ensure_compiled
from smp_flightsim.commands import options
from smp_flightsim.commands.errors import UserError
from smp_flightsim.commands.folders import new_results_folder
from smp_flightsim.pool import usable_cores
from smp_flightsim.runlog import default_log_path

HELP = "a Monte Carlo campaign: maneuvers and scenarios x controllers x samples of the rig's uncertainty (local pool or Dask)"
DESCRIPTION = ("Flies every case x controller x sample of a campaign file (docs/campaign-format.md; examples in campaigns/) and writes "
               "samples.csv, summary.json, report.txt and a PNG per case in --out. With --sample, --case and --controller it flies that one sample "
               "again and writes its run log.")  # fmt: skip


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("path", type=Path, metavar="FILE.toml", help="the campaign file")
    p.add_argument("--out", type=Path, default=None, metavar="DIR", help="results folder (default runs/campaign-<name>-<time>)")
    p.add_argument("--dask", default=None, metavar="ADDRESS", help="run on this dask.distributed scheduler (e.g. tcp://127.0.0.1:8786)")
    options.jobs(p, None, "local processes (default: every core)")
    p.add_argument("--sample", type=int, default=None, metavar="I", help="fly sample I again (with --case and --controller) and log it")
    p.add_argument("--case", default=None, metavar="NAME", help="with --sample: the maneuver or scenario")
    p.add_argument("--controller", default=None, metavar="C", help="with --sample: the controller")
    options.log(p, "with --sample: the run log (default runs/campaign-<name>-<case>-<controller>-sample<I>-<time>.csv)")
    p.add_argument("--digest", default=None, metavar="D", help="with --sample: refuse unless the campaign file is the one that ran (the summary's commands give it)")


def _load(path: Path) -> Campaign:
    try:
        return load_campaign(path)
    except CampaignError as exc:
        raise UserError(str(exc)) from None


def run(args: argparse.Namespace) -> int:
    """Exit status: 0 done (failed samples are results), 1 stopped early (what finished is written)."""
    campaign = _load(args.path)
    if any(v is not None for v in (args.sample, args.case, args.controller, args.log, args.digest)):
        return refly(campaign, args)
    if args.jobs is not None and args.jobs < 1:
        raise UserError("--jobs must be at least 1")
    if args.dask is not None and args.jobs is not None:
        raise UserError("--jobs is for the local pool; a Dask cluster runs as many tasks as it has workers")
    cluster = _connect(args.dask) if args.dask else None  # before anything is flown: a bad address is bad input
    try:
        out = _claim(args.out, options.RUNS_DIR, campaign.name)
        try:
            return _run_campaign(campaign, args, cluster, out)
        finally:
            _release(out)
    finally:
        if cluster is not None:
            cluster.close()


def _connect(address: str) -> DaskCluster:
    try:
        return DaskCluster(address, lambda line: print(line, flush=True))
    except DaskError as exc:
        raise UserError(str(exc)) from None


MARKER = ".campaign-running"


def _claim(out: Path | None, runs_dir: Path, name: str) -> Path:
    """The results folder, claimed for this run before anything is flown: a new default folder,
    or --out, which must be writable and hold no results of its own (`res.is_output`, or the marker
    of a campaign writing there now)."""
    if out is None:
        out = new_results_folder(runs_dir, f"campaign-{name}")
    try:
        out.mkdir(parents=True, exist_ok=True)
        fd = os.open(out / MARKER, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        os.close(fd)
    except FileExistsError:
        raise UserError(f"--out {out}: another campaign is writing there now ({MARKER}); choose another folder") from None
    except OSError as exc:
        raise UserError(f"cannot write the results in {out}: {exc.strerror or exc}") from None
    taken = [p.name for p in out.iterdir() if res.is_output(p.name)]
    if taken:
        (out / MARKER).unlink()
        raise UserError(f"--out {out} already holds campaign results ({', '.join(sorted(taken)[:3])}): choose another folder or remove them")
    return out


def _release(out: Path) -> None:
    """Remove the marker, and the folder when nothing was written in it."""
    with contextlib.suppress(OSError):
        (out / MARKER).unlink()
        if not any(out.iterdir()):
            out.rmdir()


def _run_campaign(campaign: Campaign, args: argparse.Namespace, cluster: DaskCluster | None, out: Path) -> int:
    ensure_compiled()
    try:
        prepared = prepare_cases(campaign)
    except ValueError as exc:
        raise UserError(f"{args.path}: {exc}") from None
    todo = tasks(campaign, prepared)
    for case, ctrl, why in prepared.skipped:
        print(f"skipped {case} x {ctrl}: {why}", flush=True)
    if not todo:
        raise UserError(f"{args.path}: every case x controller pair is skipped (above): nothing to fly")
    jobs = min(args.jobs or usable_cores(), len(todo))
    executor = f"Dask cluster {args.dask}" if cluster else f"a local pool of {jobs} process{'es' if jobs > 1 else ''}"
    print(f"campaign {campaign.name}: {len(todo)} flights ({len(prepared.cases)} cases x {len(campaign.controllers)} controllers x "
          f"{campaign.samples} samples) on {executor}; results in {out}", flush=True)  # fmt: skip
    start = time.perf_counter()
    if cluster is not None:
        stream = cluster.run(prepared, todo, campaign.controllers)
    else:
        warm(campaign.controllers)
        stream = run_local(prepared, todo, jobs)
    done, stop = _collect(stream, len(todo), res.PartialTable(campaign, out))
    doc = res.summary(campaign, done, prepared.skipped, res.Outcome(executor, time.perf_counter() - start, len(todo), stop))
    print(res.report(campaign, doc))
    try:
        with _no_interrupts():
            paths = res.write(campaign, done, doc, out)
    except OSError as exc:
        raise UserError(f"cannot write the results in {out}: {exc.strerror or exc} (the flights so far are in {out / res.PARTIAL})") from None
    print(f"\nwritten: {', '.join(str(p) for p in paths)}")
    return 1 if stop else 0


@contextlib.contextmanager
def _terminate_as_interrupt() -> Iterator[None]:
    """SIGTERM (a batch system, `kill`) stops the campaign as Ctrl-C does: what finished is kept."""

    def handler(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


@contextlib.contextmanager
def _no_interrupts() -> Iterator[None]:
    """While the results are written: a second Ctrl-C or SIGTERM waits for the files."""
    old = {s: signal.signal(s, signal.SIG_IGN) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def _collect(stream: Iterable[SampleResult], total: int, partial: res.PartialTable | None = None) -> tuple[list[SampleResult], str | None]:
    """The results with a progress bar and ETA on stderr (a line per 10 % when it is not a
    terminal), each appended to `partial` as it comes; Ctrl-C, SIGTERM or an executor that
    cannot go on stop the campaign and keep what finished (the second value says why)."""
    done: list[SampleResult] = []
    tty = sys.stderr.isatty()
    tqdm.monitor_interval = 0  # no monitor thread: the local pool forks from this process
    bar = tqdm(total=total, unit="flight", file=sys.stderr, disable=not tty, smoothing=0.1)
    start, step = time.perf_counter(), max(1, total // 10)
    stop = None
    try:
        with _terminate_as_interrupt():
            for r in stream:
                done.append(r)
                if partial is not None:
                    partial.append(r)
                bar.update(1)
                if not tty and (len(done) % step == 0 or len(done) == total):
                    print(tqdm.format_meter(len(done), total, time.perf_counter() - start, unit="flight"), file=sys.stderr, flush=True)
    except KeyboardInterrupt:
        stop = "interrupted"
    except Stopped as exc:
        stop = str(exc)
    finally:
        bar.close()
        close = getattr(stream, "close", None)
        if close is not None:
            with _no_interrupts():
                close()  # ends the pool or cancels the cluster's futures before the results are written
        if partial is not None:
            partial.close()
    if stop:
        print(f"\nstopped ({stop}): {len(done)} of {total} flights finished; writing those", file=sys.stderr, flush=True)
    return done, stop


def refly(campaign: Campaign, args: argparse.Namespace) -> int:
    """Fly one sample of one case and controller again and write its run log."""
    if args.sample is None or args.case is None or args.controller is None:
        raise UserError("re-flying a sample needs --sample, --case and --controller (the summary's worst samples give them)")
    if args.dask is not None or args.out is not None or args.jobs is not None:
        raise UserError("--sample flies one sample here: --dask, --jobs and --out are for the whole campaign (its run log: --log)")
    if args.digest is not None and args.digest != campaign.digest:
        raise UserError(f"{args.path} is not the file the campaign ran (digest {campaign.digest}, the campaign's {args.digest}): "
                        "its samples would be other rigs")  # fmt: skip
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
    log = args.log or default_log_path(options.RUNS_DIR, f"campaign-{campaign.name}-{args.case}-{args.controller}-sample{args.sample}")
    if log.suffix != ".csv":
        raise UserError(f"--log {log}: a run log must end in .csv")
    try:
        r = simulate_sample(prepared, Task(args.case, args.controller, sample), log,
                     {"name": campaign.name, "file": campaign.source, "seed": campaign.seed, "digest": campaign.digest})  # fmt: skip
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
