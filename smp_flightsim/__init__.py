"""smp-flightsim: motion cueing and robust tracking control for a spherical motion platform."""

import hashlib
from importlib.util import find_spec
from pathlib import Path

__version__ = "0.1.0"

PACKAGES = ("smp_flightsim", "aircraft", "cueing")  # what `pip install` installs, with the module `launch`


def installation_files() -> list[tuple[str, Path]]:
    """Every file this installation runs or reads (the three packages' sources and data, and
    `launch.py`), as (name relative to its package's parent, path), sorted."""
    files: list[tuple[str, Path]] = []
    for name in PACKAGES:
        spec = find_spec(name)
        root = Path(spec.origin).parent if spec and spec.origin else None
        if root is None:
            continue
        files += [(f"{name}/{p.relative_to(root).as_posix()}", p) for p in root.rglob("*")
                  if p.is_file() and "__pycache__" not in p.parts and p.suffix not in (".pyc", ".nbi", ".nbc")]  # fmt: skip
    launch = find_spec("launch")
    if launch and launch.origin:
        files.append(("launch.py", Path(launch.origin)))
    return sorted(files)


def digest(files: list[tuple[str, Path]]) -> str:
    """16 hex digits of the hash of the files' names and contents."""
    h = hashlib.sha256()
    for name, path in files:
        h.update(name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


_FILES = installation_files()  # as this process started (a later edit on disk changes neither digest)
SOURCE_DIGEST = digest(_FILES)  # which software a process runs: the campaign's workers must match it
CODE_DIGEST = digest([f for f in _FILES if f[0].endswith(".py") and f[0] != "launch.py"])  # the compiled kernels' sources: the numba cache's folder
