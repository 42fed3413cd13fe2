"""Where a campaign's tasks run: a local pool of forked processes (the default), or an existing
dask.distributed cluster.

Compiled once: the caller compiles the kernels into numba's cache (`warmup.ensure_compiled`)
and loads them (`run.warm`) before fanning out, so forked workers inherit them loaded. On a Dask
cluster one worker per host compiles (or, sharing this machine's cache, only loads) first, then
the others load from that host's cache: never two processes compiling into one cache at once
(numba#4807), never once per task. The numba kernels hold the GIL, so a Dask worker runs one
task at a time usefully: start one single-threaded worker per core (`dask worker ADDRESS
--nworkers N --nthreads 1`); more threads are warned about.
"""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Callable, Iterator
from typing import Any

from smp_flightsim.campaign.run import Prepared, SampleResult, Task, fly_task, installation, warm

_PREPARED: Prepared | None = None  # a forked worker's cases (set in the parent before the fork)


def _fly_local(task: Task) -> SampleResult:
    assert _PREPARED is not None
    return fly_task(_PREPARED, task)


def run_local(prepared: Prepared, tasks: list[Task], jobs: int) -> Iterator[SampleResult]:
    """The results as they finish, in `jobs` forked processes (in this one for jobs = 1)."""
    global _PREPARED
    if jobs <= 1 or len(tasks) <= 1:
        for t in tasks:
            yield fly_task(prepared, t)
        return
    _PREPARED = prepared
    try:
        with mp.get_context("fork").Pool(min(jobs, len(tasks))) as pool:
            yield from pool.imap_unordered(_fly_local, tasks, chunksize=1)
    finally:
        _PREPARED = None


class DaskError(RuntimeError):
    """The cluster cannot run the campaign (one line: unreachable, no workers, another installation)."""


def run_dask(prepared: Prepared, tasks: list[Task], address: str, controllers: tuple[str, ...], note: Callable[[str], None]) -> Iterator[SampleResult]:
    """The results as they finish on the dask.distributed cluster at `address`; `note` gets
    one-line remarks (the workers found, a warning about threads)."""
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise DaskError("--dask needs the distributed package (pip install distributed, or this project's [dask] extra)") from None
    try:
        client = Client(address, timeout="10s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise DaskError(f"cannot reach the Dask scheduler at {address}: {' '.join(str(exc).split()) or type(exc).__name__}") from None
    with client:
        workers: dict[str, Any] = client.scheduler_info().get("workers", {})
        if not workers:
            raise DaskError(f"the Dask scheduler at {address} has no workers (start them with: dask worker {address} --nthreads 1)")
        _check_installations(client, workers)
        threads = sum(int(w.get("nthreads", 1)) for w in workers.values())
        note(f"Dask cluster at {address}: {len(workers)} workers, {threads} threads")
        if threads > len(workers):
            note("warning: the simulator holds the GIL, so a worker's extra threads wait; start one worker per core with --nthreads 1")
        first = {}
        for addr, w in sorted(workers.items()):
            first.setdefault(w.get("host", addr), addr)
        client.run(warm, controllers, workers=list(first.values()))
        rest = [a for a in workers if a not in first.values()]
        if rest:
            client.run(warm, controllers, workers=rest)
        [shared] = client.scatter([prepared], broadcast=True)
        futures = [client.submit(fly_task, shared, t, pure=False) for t in tasks]
        try:
            for future in as_completed(futures):
                try:
                    result = future.result()
                except Exception as exc:  # e.g. a scheduler that cannot unpickle the tasks: another installation
                    text = " ".join(str(exc).split()) or type(exc).__name__
                    raise DaskError(f"the Dask cluster could not run a task ({text}); start the scheduler and workers from this installation") from None
                yield result
                future.release()
        finally:
            client.cancel(futures)


def _check_installations(client: Any, workers: dict[str, Any]) -> None:
    mine = installation()
    try:
        theirs = client.run(installation)
    except Exception as exc:  # the worker's error comes back re-raised, or as a bare Exception carrying its text
        text = " ".join(str(exc).split()) or type(exc).__name__
        raise DaskError(f"a Dask worker cannot run smp-flightsim ({text}): start the workers with `dask worker` from this installation") from None
    for addr, inst in sorted(theirs.items()):
        if inst != mine:
            raise DaskError(f"Dask worker {addr} runs another installation ({inst}) than this one ({mine}): results would differ")
