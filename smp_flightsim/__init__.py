"""smp-flightsim: motion cueing and robust tracking control for a spherical motion platform."""

import hashlib
import os
from pathlib import Path

__version__ = "0.1.0"


def source_digest() -> str:
    """16 hex digits of the hash of this package's source (which installation a process runs)."""
    root = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for p in sorted(root.rglob("*.py")):
        digest.update(p.relative_to(root).as_posix().encode())
        digest.update(p.read_bytes())
    return digest.hexdigest()[:16]


SOURCE_DIGEST = source_digest()  # of the source this process imported (a later edit on disk does not change it)


def _numba_cache_dir() -> str:
    """A numba cache folder keyed by `source_digest`.

    numba invalidates a cached function only when its own file changes, not when a compiled
    function it calls (and inlines) from another file does; a stale cache then runs old code.
    Keying the folder on all of the package's source makes any edit recompile everything once.
    """
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "smp-flightsim" / "numba"
    return str(base / SOURCE_DIGEST)


if "NUMBA_CACHE_DIR" not in os.environ:
    os.environ["NUMBA_CACHE_DIR"] = _numba_cache_dir()
    import numba  # noqa: E402  (after the variable, so that numba's config reads it)

    numba.config.CACHE_DIR = os.environ["NUMBA_CACHE_DIR"]
