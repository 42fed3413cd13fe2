"""Compiled code: numba, contained. Every compiled kernel of the product is decorated here, so that
numba is imported in this room alone (`tests/test_architecture.py` checks it).

- `kernel`: a compiled function, cached on disk (`numba.njit(cache=True)`).
- `inplace`: a kernel that writes into arrays it is given and allocates nothing, compiled without
  numba's reference counting: the plant's step calls them about 60000 times per simulated minute,
  and the reference counting's out-of-line calls on every array view and tuple member were half of
  its time. Such a kernel may not allocate, copy slices or return an array.
- `inlined`: an `inplace` kernel that numba inlines into every compiled caller at the level of its
  own IR: numba does not inline compiled calls at LLVM level, and such a call copies every array of
  its tuple arguments onto the stack (about 7 words each). Called from Python it compiles on its
  own as usual.
- `literally`: inside a kernel, compile a call once per value of an integer argument (the closed
  loop's controller kind, `control.registry`).

The cache: numba invalidates a cached function only when its own file changes, not when a compiled
function it calls (and inlines) from another file does; a stale cache then runs old code. The
cache folder is therefore keyed by the digest of the packages' Python sources
(`smp_flightsim.CODE_DIGEST`): any edit of one recompiles everything once; their data (maneuvers,
scenarios, the regression baseline) feed no kernel and leave the cache as it is. `entry` holds the compiled entry points that skip numba's
per-call typing; `private` the only uses of numba's private API.
"""

from __future__ import annotations

import os
from pathlib import Path

from smp_flightsim import CODE_DIGEST


def cache_dir() -> str:
    """Where the compiled kernels are cached: NUMBA_CACHE_DIR if set, else
    `$XDG_CACHE_HOME/smp-flightsim/numba/<digest>` (default `~/.cache/...`)."""
    if "NUMBA_CACHE_DIR" in os.environ:
        return os.environ["NUMBA_CACHE_DIR"]
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "smp-flightsim" / "numba"
    return str(base / CODE_DIGEST)


os.environ["NUMBA_CACHE_DIR"] = cache_dir()  # before numba is imported, so that its config reads it (and child processes inherit it)

import numba  # noqa: E402

from smp_flightsim.jit.private import NO_REFCOUNT  # noqa: E402

numba.config.CACHE_DIR = os.environ["NUMBA_CACHE_DIR"]

kernel = numba.njit(cache=True)
inplace = numba.njit(cache=True, **NO_REFCOUNT)
inlined = numba.njit(cache=True, inline="always", **NO_REFCOUNT)
literally = numba.literally



def compiler() -> dict[str, str]:
    """What the compiled code depends on besides the source: the compiler's versions and the CPU
    it compiles for (a campaign's workers must match), and the cache folder."""
    import platform

    import llvmlite
    from llvmlite import binding

    return {"numba": numba.__version__, "llvmlite": llvmlite.__version__, "cpu": f"{platform.machine()} {binding.get_host_cpu_name()}",
            "cache": str(numba.config.CACHE_DIR)}  # fmt: skip


__all__ = ["cache_dir", "compiler", "inlined", "inplace", "kernel", "literally"]
