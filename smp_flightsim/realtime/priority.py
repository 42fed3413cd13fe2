"""Real-time scheduling for the processes that keep a clock (the outer loop, the emulator)."""

from __future__ import annotations

import os
from collections.abc import Callable

FIFO_PRIORITY = 50


def realtime_priority() -> Callable[[], None] | None:
    """Switch this process to SCHED_FIFO if the OS allows it (root or CAP_SYS_NICE); a function
    that restores the previous policy, or None when nothing changed."""
    if not hasattr(os, "sched_setscheduler"):
        return None
    policy, prio = os.sched_getscheduler(0), os.sched_getparam(0).sched_priority
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(FIFO_PRIORITY))
    except OSError:
        return None
    return lambda: os.sched_setscheduler(0, policy, os.sched_param(prio))
