"""One compiled call site for several kernels, chosen at compile time by an integer kind.

`by_kind(table, name)` is a function that compiled code calls as f(literally(kind), *args): numba
compiles the caller once per kind (`jit.literally`), and there the call is table[kind](*args), so a
compiled loop runs exactly one kernel and a run compiles only the kernel it uses (the closed loop's
controller: `control.registry`). Called from Python it raises: call the kernel itself.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from numba import types
from numba.core import errors
from numba.extending import overload


def by_kind(table: dict[int, Any], name: str) -> Callable[..., Any]:
    """The dispatching function over `table` (kind: kernel), for compiled callers only."""

    def dispatch(kind: int, *args: Any) -> Any:
        raise NotImplementedError(f"{name} is called from compiled code (with jit.literally(kind)); from Python call the kernel itself")

    dispatch.__name__ = dispatch.__qualname__ = name

    @overload(dispatch)
    def _typed(kind: Any, *args: Any) -> Any:
        if not isinstance(kind, types.IntegerLiteral) or kind.literal_value not in table:
            raise errors.TypingError(f"{name}: the kind must be a literal of {sorted(table)} (jit.literally), got {kind}")
        chosen = table[kind.literal_value]

        def impl(kind: Any, *args: Any) -> Any:
            return chosen(*args)

        return impl

    return dispatch
