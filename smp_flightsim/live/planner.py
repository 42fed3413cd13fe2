"""The perceptual plans (`cueing.receding`) solved in a worker process beside the real-time loop.

One spawned process (`smp_flightsim.pool.background_worker`: no threads or locks inherited from
the live loop's; it ignores SIGINT, the live command parks on Ctrl-C and then closes it); the loop submits a request
and polls for its plan each period, never waiting, so a slow solve makes a plan late, not a period.
The worker is started, and has solved one plan, before the real-time clock starts. A worker that
dies is a failed plan (the stage then steers back to one to one and says so), and so is every plan
after it.
"""

from __future__ import annotations

from concurrent.futures import Future
from concurrent.futures.process import BrokenProcessPool

import numpy as np

from cueing.perceptual import PerceptualParams, Plan, Vestibular
from cueing.receding import PlanRequest
from smp_flightsim.pool import background_worker


def _solve(request: PlanRequest, params: PerceptualParams) -> Plan:
    return request.solve(params)


class WorkerPlanner:
    """`cueing.receding.Planner` in a worker process (module docstring)."""

    def __init__(self, params: PerceptualParams) -> None:
        self.params = params
        self._pool = background_worker()
        self._future: Future[Plan] | None = None
        self._start_s = 0.0
        self._broken = False
        self._owed = False  # a request submitted while broken, to be answered with a failure once
        g, none = np.array([0.0, 0.0, 9.80665]), np.zeros(3)
        level = PlanRequest(0.0, np.array([1.0, 0.0, 0.0, 0.0]), g, g, none, None, Vestibular.settled(params, none), (none, none))
        self._pool.submit(_solve, level, params).result()  # the worker's imports and first solve, before the clock starts

    def submit(self, request: PlanRequest) -> None:
        self._start_s = request.start_s
        try:
            if not self._broken:
                self._future = self._pool.submit(_solve, request, self.params)
                return
        except (BrokenProcessPool, RuntimeError):
            self._broken = True
        self._owed = True

    def poll(self) -> Plan | None:
        if self._owed:
            self._owed = False
            return Plan.failure(self._start_s, "the planner's worker process died")
        if self._future is None or not self._future.done():
            return None
        done, self._future = self._future, None
        try:
            return done.result()
        except BrokenProcessPool:
            self._broken = True
            return Plan.failure(self._start_s, "the planner's worker process died")
        except Exception as exc:  # a solve that raised: a failed plan, said, never a stopped loop
            return Plan.failure(self._start_s, f"the solve raised {type(exc).__name__}: {exc}")

    def close(self) -> None:
        self._pool.shutdown(wait=False, cancel_futures=True)
