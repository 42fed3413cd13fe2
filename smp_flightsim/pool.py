"""The one process pool: independent tasks in forked processes, their results as they finish; and
one worker process beside a real-time loop (`background_worker`).

Forked, so that a worker starts with what the caller has loaded (the compiled kernels, the prepared
cases: `context` is handed to the task function in each worker without being pickled); at most
`2 jobs` tasks in flight; the workers ignore SIGINT (Ctrl-C reaches the whole process group, and the
caller decides), and a worker that dies (killed, out of memory) ends the run with `Stopped`. A
task's own exception is re-raised in the caller. With one job, or one task, the tasks run in this
process, one after the other.
"""

from __future__ import annotations

import itertools
import multiprocessing as mp
import os
import signal
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any, TypeVar

T = TypeVar("T")
R = TypeVar("R")

_TASK: tuple[Callable[..., Any], Any] | None = None  # (the task function, its context), set before the fork


def usable_cores() -> int:
    """The processors this process may run on (its affinity where the OS has one, else the count)."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


class Stopped(RuntimeError):
    """The pool cannot go on (one line); the results yielded so far stand."""


def _ignore_interrupt() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _run(index: int, item: Any) -> tuple[int, Any]:
    assert _TASK is not None
    fn, context = _TASK
    return index, (fn(item) if context is None else fn(context, item))


def as_completed(fn: Callable[..., R], items: list[T], jobs: int, context: Any = None) -> Iterator[tuple[int, R]]:
    """(index in `items`, fn(item)) as each finishes, fn(context, item) when a context is given, in
    `jobs` forked processes (module docstring)."""
    global _TASK
    if jobs <= 1 or len(items) <= 1:
        for i, x in enumerate(items):
            yield i, (fn(x) if context is None else fn(context, x))
        return
    _TASK = (fn, context)
    pool = ProcessPoolExecutor(min(jobs, len(items)), mp_context=mp.get_context("fork"), initializer=_ignore_interrupt)
    try:
        todo = iter(enumerate(items))
        pending: set[Future[tuple[int, R]]] = {pool.submit(_run, i, x) for i, x in itertools.islice(todo, 2 * jobs)}
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for f in done:
                try:
                    yield f.result()
                except BrokenProcessPool:
                    raise Stopped("a worker process died (killed, or out of memory)") from None
                nxt = next(todo, None)
                if nxt is not None:
                    pending.add(pool.submit(_run, *nxt))
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
        _TASK = None


def parallel_map(fn: Callable[[T], R], items: list[T], jobs: int) -> list[R]:
    """[fn(x) for x in items], in `jobs` forked processes (`as_completed`), in the order of `items`."""
    out: list[Any] = [None] * len(items)
    for i, r in as_completed(fn, items, jobs):
        out[i] = r
    return out


def background_worker() -> ProcessPoolExecutor:
    """One worker process for tasks submitted one at a time beside a real-time loop (the live
    perceptual planner): spawned, a fresh interpreter that inherits none of the loop's threads or
    locks (a fork of a threaded process may), ignoring SIGINT as the pool's workers do. The caller
    shuts it down."""
    return ProcessPoolExecutor(1, mp_context=mp.get_context("spawn"), initializer=_ignore_interrupt)
