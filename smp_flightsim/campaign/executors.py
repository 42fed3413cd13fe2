"""Where a campaign's tasks run: a local pool of forked processes (the default), or an existing
dask.distributed cluster. Both keep a bounded number of tasks in flight and yield results as
they finish; `Stopped` ends a run early (a worker died, the cluster failed) and the caller keeps
what finished.

Compiled once: the caller compiles the kernels into numba's cache (`warmup.ensure_compiled`)
and loads them (`run.warm`) before fanning out, so forked workers inherit them loaded. On a Dask
cluster one worker per numba cache folder and CPU compiles (or, sharing this machine's cache,
only loads) first, never two into one folder at once (numba#4807); then the others load. The
numba kernels hold the GIL, so a Dask worker runs one task at a time usefully: start one
single-threaded worker per core (`dask worker ADDRESS --nworkers N --nthreads 1`); more threads
are warned about.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterator
from typing import Any

from smp_flightsim.campaign.run import Prepared, SampleResult, Task, installation, simulate_sample, warm
from smp_flightsim.pool import Stopped, as_completed

CONNECT_TIMEOUT_S = 10.0  # how long to wait for the scheduler


class DaskError(RuntimeError):
    """The cluster cannot run the campaign (one line: unreachable, no workers, another installation)."""


def run_local(prepared: Prepared, tasks: list[Task], jobs: int) -> Iterator[SampleResult]:
    """The results as they finish, in `jobs` forked processes of the one pool (`smp_flightsim.pool`)."""
    stream = as_completed(simulate_sample, tasks, jobs, context=prepared)
    try:
        for _, result in stream:
            yield result
    finally:
        stream.close()  # ends the pool when the caller stops early


class DaskCluster:
    """A connection to an existing dask.distributed cluster, checked on connecting: reachable,
    with workers, the scheduler and every worker on this installation (`run.installation`; a
    different CPU only warned about). `note` gets one-line remarks."""

    def __init__(self, address: str, note: Callable[[str], None]) -> None:
        try:
            from distributed import Client
        except ImportError:
            raise DaskError("--dask needs the distributed package (pip install distributed, or this project's [dask] extra)") from None
        self.address = address
        refused = _refused(address)
        if refused is not None:  # the client would retry for its whole timeout
            raise DaskError(f"cannot reach the Dask scheduler at {address}: {refused}")
        try:
            self.client = Client(address, timeout=f"{CONNECT_TIMEOUT_S:g}s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise DaskError(f"cannot reach the Dask scheduler at {address}: {_line(exc)}") from None
        try:
            self.workers = self._check(note)
        except BaseException:
            self.client.close()
            raise

    def _check(self, note: Callable[[str], None]) -> dict[str, dict[str, str]]:
        info: dict[str, Any] = self.client.scheduler_info().get("workers", {})
        if not info:
            raise DaskError(f"the Dask scheduler at {self.address} has no workers (start them with: dask worker {self.address} --nthreads 1)")
        mine = installation()
        software = {k: v for k, v in mine.items() if k not in ("cpu", "cache")}
        try:
            scheduler = self.client.run_on_scheduler(installation)
            theirs = self.client.run(installation)
        except Exception as exc:  # the remote error comes back re-raised, or as a bare Exception carrying its text
            raise DaskError(f"the Dask cluster cannot run smp-flightsim ({_line(exc)}): start the scheduler and the workers from this installation") from None
        for who, inst in [("the scheduler", scheduler)] + [(f"worker {a}", i) for a, i in sorted(theirs.items())]:
            other = {k: v for k, v in inst.items() if k not in ("cpu", "cache")}
            if other != software:
                diff = ", ".join(f"{k} {other.get(k)} (here {v})" for k, v in software.items() if other.get(k) != v)
                raise DaskError(f"Dask {who} runs another installation: {diff}; its results would differ")
        cpus = sorted({i["cpu"] for i in theirs.values()} - {mine["cpu"]})
        threads = sum(int(w.get("nthreads", 1)) for w in info.values())
        note(f"Dask cluster at {self.address}: {len(theirs)} workers, {threads} threads")
        if threads > len(theirs):
            note("warning: the simulator holds the GIL, so a worker's extra threads wait; start one worker per core with --nthreads 1")
        if cpus:
            note(f"warning: workers on another CPU ({', '.join(cpus)}; here {mine['cpu']}): numba compiles for each, so their results may differ in the last bits")
        return theirs

    def run(self, prepared: Prepared, tasks: list[Task], controllers: tuple[str, ...]) -> Iterator[SampleResult]:
        """The results as they finish."""
        from distributed import as_completed

        c = self.client
        firsts: dict[tuple[str, str], str] = {}
        for addr, inst in sorted(self.workers.items()):
            firsts.setdefault((inst["cache"], inst["cpu"]), addr)
        by_cache: dict[str, list[str]] = {}
        for (cache, _), addr in firsts.items():
            by_cache.setdefault(cache, []).append(addr)
        try:
            for r in range(max(len(v) for v in by_cache.values())):  # never two compiling into one cache folder
                c.gather([c.submit(warm, controllers, workers=[v[r]], allow_other_workers=False, pure=False) for v in by_cache.values() if r < len(v)])
            rest = [a for a in self.workers if a not in firsts.values()]
            c.gather([c.submit(warm, controllers, workers=[a], allow_other_workers=False, pure=False) for a in rest])
            [shared] = c.scatter([prepared], broadcast=True)
        except Exception as exc:
            raise Stopped(f"the Dask workers could not be made ready ({_line(exc)})") from None
        todo = iter(tasks)
        window = max(16, 4 * sum(int(w.get("nthreads", 1)) for w in c.scheduler_info().get("workers", {}).values()))
        running = as_completed([c.submit(simulate_sample, shared, t, pure=False) for t in itertools.islice(todo, window)])
        try:
            for future in running:
                try:
                    result = future.result()
                except Exception as exc:  # simulate_sample keeps a flight's own errors: this is the cluster's (a worker lost, ...)
                    raise Stopped(f"the Dask cluster could not run a task ({_line(exc)})") from None
                future.release()
                yield result
                nxt = next(todo, None)
                if nxt is not None:
                    running.add(c.submit(simulate_sample, shared, nxt, pure=False))
        finally:
            c.cancel(list(running.futures))

    def close(self) -> None:
        self.client.close()

    def __enter__(self) -> DaskCluster:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _refused(address: str) -> str | None:
    """Why a tcp:// scheduler address refuses a connection outright (nothing listens there, no such
    host), so that the user hears it at once; None when it connects, or for another scheme."""
    import socket
    from urllib.parse import urlsplit

    url = urlsplit(address if "://" in address else f"tcp://{address}")
    try:
        host, port = url.hostname, url.port
    except ValueError:  # a port that is no number: the client says so
        return None
    if url.scheme != "tcp" or host is None or port is None:
        return None
    try:
        with socket.create_connection((host, port), timeout=CONNECT_TIMEOUT_S):
            return None
    except OSError as exc:
        return exc.strerror or str(exc)


def _line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__
