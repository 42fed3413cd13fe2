"""The only uses of numba's private API, in one place, with the numba versions they are known to
work with: `tests/test_jit.py` checks each against the installed numba, and was run (2026-12-24,
Python 3.11) on numba 0.60.0, 0.61.2, 0.62.1, 0.63.1, 0.64.0, 0.65.1, 0.66.0, 0.67.0 and 0.68.1;
`pyproject.toml` bounds numba below the next minor release.

- `NO_REFCOUNT`: the decorator option `_nrt=False` (compile without reference counting: `jit.inplace`).
- `entry_point`: a compiled overload's native entry point (`Dispatcher.overloads[sig].entry_point`),
  called without numba's per-call typing of the arguments.
- `fingerprint`: `numba._dispatcher.compute_fingerprint`, the dispatcher's own type check of a
  call's arguments (about 0.3 us), so that `entry.BoundKernel` can tell whether a call fits its entry
  point; None where a numba moved it (every call then goes through the dispatcher: slower, correct).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

KNOWN_NUMBA = ("0.60", "0.61", "0.62", "0.63", "0.64", "0.65", "0.66", "0.67", "0.68")  # major.minor (module docstring)

NO_REFCOUNT: dict[str, Any] = {"_nrt": False}

try:
    from numba._dispatcher import compute_fingerprint as fingerprint
except ImportError:  # pragma: no cover - only on a numba that moved it
    fingerprint = None


def entry_point(kernel: Any, sig: tuple[Any, ...]) -> Callable[..., Any]:
    """The native entry point of `kernel`'s overload for the numba types `sig` (compiled, or loaded
    from the cache, if need be)."""
    kernel.compile(sig)
    return kernel.overloads[sig].entry_point
