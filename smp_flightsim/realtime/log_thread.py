"""Run-log writing (and anything else slow done with each row) off the real-time thread.

A `write()` to disk can block for tens of milliseconds (dirty-page writeback after other
programs wrote a lot), which would make the 50 Hz loop miss deadlines; so can drawing in the
viewer or printing to a terminal that is not read. The loop hands each row to this thread
instead; the thread passes them on (a `RunLogWriter` writes and flushes every 50 rows), so a killed
run loses at most the rows still queued (well under a second).
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable

import numpy as np


class LogThread:
    """Hands each row to `consume` (e.g. `RunLogWriter.write`) from a background thread; `close`
    waits for every row."""

    def __init__(self, consume: Callable[[np.ndarray], None], name: str = "run-log") -> None:
        self._consume = consume
        self._rows: queue.SimpleQueue[np.ndarray | None] = queue.SimpleQueue()
        self._error: OSError | None = None
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def put(self, row: np.ndarray) -> None:
        """Queue a copy of one row (never blocks)."""
        self._rows.put(np.array(row, dtype=np.float64))

    def _run(self) -> None:
        while (row := self._rows.get()) is not None:
            if self._error is None:
                try:
                    self._consume(row)
                except OSError as exc:
                    self._error = exc

    def close(self) -> None:
        """Pass on what is queued and stop the thread; the first write error, if any, is raised here."""
        self._rows.put(None)
        self._thread.join()
        if self._error is not None:
            raise self._error
