"""Compiled entry points: calling a kernel from Python without numba's per-call typing of its
arguments (about 10 us for the plant's tuples of arrays)."""

from __future__ import annotations

import importlib
from collections.abc import Callable
from functools import partial
from typing import Any

import numpy as np
from numba import typeof, types

from smp_flightsim.jit.private import entry_point
from smp_flightsim.jit.private import fingerprint as compute_fingerprint


def signature_entry(kernel: Any, sig: tuple[Any, ...]) -> Callable[..., Any]:
    """The compiled entry point of the numba `kernel` for the numba types `sig` (compiled or
    loaded from the cache if need be). Calling it skips numba's per-call typing of the arguments
    (about 10 us for the plant's tuples of arrays); every call must pass arguments of exactly
    these types (same array dtypes, dimensions and layouts), which nothing checks."""
    return entry_point(kernel, sig)


def compiled_entry(kernel: Any, *args: Any) -> Callable[..., Any]:
    """`signature_entry` for the types of `args`."""
    return signature_entry(kernel, tuple(typeof(a) for a in args))


class BoundKernel:
    """The numba `kernel` with its leading arguments `bound`, called as `bk(args)` with the rest
    as one tuple. Calls whose `args` have the numba types of `example` go to the compiled entry
    point (no per-call typing of `bound`, e.g. tuples of arrays: a few us); any others go through
    the dispatcher as usual. The check is numba's own type fingerprint of `args` (~0.3 us), which
    does not see byte order or ndarray subclasses, so the arrays must also be plain ndarrays of the
    example's (native) dtypes. Pickles by the kernel's module and name (a numba dispatcher pickled by
    value would compile again, uncached, wherever it is loaded)."""

    def __init__(self, kernel: Any, bound: tuple[Any, ...], example: tuple[Any, ...]) -> None:
        self._recipe = (kernel.py_func.__module__, kernel.py_func.__qualname__, bound, example)
        self._fingerprint = compute_fingerprint(example) if compute_fingerprint else None
        self._arrays = tuple((i, a.dtype) for i, a in enumerate(example) if isinstance(a, np.ndarray))
        self._entry = partial(compiled_entry(kernel, *bound, *example), *bound)
        self._dispatch = partial(kernel, *bound)

    def __reduce__(self) -> tuple[Callable[..., BoundKernel], tuple[Any, ...]]:
        return _bound_kernel, self._recipe

    def __call__(self, args: tuple[Any, ...]) -> Any:
        try:
            fits = self._fingerprint is not None and compute_fingerprint(args) == self._fingerprint
        except NotImplementedError:  # a value numba types the slow way
            fits = False
        if fits:
            for i, dtype in self._arrays:
                a = args[i]
                if type(a) is not np.ndarray or a.dtype is not dtype:
                    fits = False
                    break
        return self._entry(*args) if fits else self._dispatch(*args)


def _bound_kernel(module: str, name: str, bound: tuple[Any, ...], example: tuple[Any, ...]) -> BoundKernel:
    """A `BoundKernel` again, its kernel looked up by module and name (unpickling)."""
    return BoundKernel(getattr(importlib.import_module(module), name), bound, example)


_ENTRIES: dict[tuple[str, str, int | None], Any] = {}


def cached_entry(kernel: Any, example: tuple[Any, ...], kind: int | None = None) -> Any:
    """`signature_entry` of `kernel` for the types of `example` (after the literal `kind`, its first
    argument, when given: `jit.literally`), looked up once per process, kernel and kind: every call
    must pass arguments of the same types."""
    key = (kernel.py_func.__module__, kernel.py_func.__qualname__, kind)
    if key not in _ENTRIES:
        head = () if kind is None else (types.literal(kind),)
        _ENTRIES[key] = signature_entry(kernel, (*head, *(typeof(a) for a in example)))
    return _ENTRIES[key]
