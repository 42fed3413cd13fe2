"""Run-log writing off the real-time thread.

A `write()` to disk can block for tens of milliseconds (dirty-page writeback after other
programs wrote a lot), which would make the 50 Hz loop miss deadlines. The loop hands each row
to this thread instead; the thread writes and flushes them through the `RunLogWriter` as usual
(every 50 rows), so a killed run loses at most the rows still queued (well under a second).
"""

from __future__ import annotations

import queue
import threading

import numpy as np

from smp_flightsim.runlog import RunLogWriter


class LogThread:
    """Writes rows to `writer` from a background thread; `close` waits for every row."""

    def __init__(self, writer: RunLogWriter) -> None:
        self._writer = writer
        self._rows: queue.SimpleQueue[np.ndarray | None] = queue.SimpleQueue()
        self._error: OSError | None = None
        self._thread = threading.Thread(target=self._run, name="run-log", daemon=True)
        self._thread.start()

    def put(self, row: np.ndarray) -> None:
        """Queue a copy of one row (never blocks)."""
        self._rows.put(row.copy())

    def _run(self) -> None:
        while (row := self._rows.get()) is not None:
            if self._error is None:
                try:
                    self._writer.write(row)
                except OSError as exc:
                    self._error = exc

    def close(self) -> None:
        """Write what is queued and stop the thread; the first write error, if any, is raised here."""
        self._rows.put(None)
        self._thread.join()
        if self._error is not None:
            raise self._error
