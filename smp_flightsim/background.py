"""An iterator computed in a forked process, so that its producer and its consumer use two cores.

`ahead(make)` runs `make()` in a child forked from this process (nothing is pickled on the way
in; each item is pickled through a pipe on the way out) and yields the items as they arrive. An
exception in the child is raised in the consumer at the point it happened in the sequence.
Without `fork` (not POSIX) or when this process runs other threads (a fork copies their locks
in whatever state they are), `make()` runs in-line instead: same items, one core.
"""

from __future__ import annotations

import multiprocessing
import pickle
import signal
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from multiprocessing.connection import Connection
from typing import TypeVar

T = TypeVar("T")


@dataclass(frozen=True)
class _Raised:
    error: BaseException


@dataclass(frozen=True)
class _Done:
    pass


def can_fork() -> bool:
    """Whether `ahead` would use a forked process now."""
    return "fork" in multiprocessing.get_all_start_methods() and threading.active_count() == 1


def _produce(make: Callable[[], Iterator[object]], conn: Connection) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the consumer's to handle; it ends this process
    try:
        for item in make():
            conn.send(item)
        conn.send(_Done())
    except BrokenPipeError:
        pass  # the consumer has gone
    except Exception as exc:  # noqa: BLE001 - every failure is the consumer's to report
        try:
            conn.send(_Raised(exc))
        except (pickle.PicklingError, TypeError, AttributeError):
            conn.send(_Raised(RuntimeError(f"{type(exc).__name__}: {exc}")))
    finally:
        conn.close()


def _consume(conn: Connection, process: multiprocessing.process.BaseProcess) -> Iterator[T]:
    while True:
        try:
            item = conn.recv()
        except EOFError:
            process.join(1.0)
            raise RuntimeError(f"the background process ended before its last item (exit code {process.exitcode})") from None
        if isinstance(item, _Done):
            return
        if isinstance(item, _Raised):
            raise item.error
        yield item


@contextmanager
def ahead(make: Callable[[], Iterator[T]], fork: bool | None = None) -> Iterator[Iterator[T]]:
    """The items of `make()`, computed ahead in a forked process (`fork=None`: when `can_fork()`).
    Leaving the context stops the process if it is still running."""
    if not (can_fork() if fork is None else fork):
        yield make()
        return
    ctx = multiprocessing.get_context("fork")
    receive, send = ctx.Pipe(duplex=False)
    process = ctx.Process(target=_produce, args=(make, send), name="smp-flightsim-ahead", daemon=True)
    process.start()
    send.close()
    try:
        yield _consume(receive, process)
    finally:
        receive.close()
        if process.is_alive():
            process.terminate()  # done (it is exiting) or abandoned: either way it has nothing left to give
        process.join()
