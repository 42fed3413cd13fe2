"""numba, contained (`smp_flightsim.jit`): the private API it uses works on the installed numba,
which is one of the versions it is known to work with, and pyproject.toml bounds numba below the
next one."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import numba
import numpy as np
from numba import typeof

from smp_flightsim.jit import inlined, inplace, kernel
from smp_flightsim.jit.entry import BoundKernel, compiled_entry
from smp_flightsim.jit.private import KNOWN_NUMBA, NO_REFCOUNT, entry_point, fingerprint

ROOT = Path(__file__).resolve().parents[1]


@inplace
def _scale_into(a: np.ndarray, k: float, out: np.ndarray) -> None:
    for i in range(len(a)):
        out[i] = k * a[i]


@inlined
def _twice(x: float) -> float:
    return 2.0 * x


@kernel
def _uses_inlined(x: float) -> float:
    return _twice(x) + 1.0


def _minor(version: str) -> str:
    return ".".join(version.split(".")[:2])


def test_the_installed_numba_is_one_the_private_api_is_known_on():
    assert _minor(numba.__version__) in KNOWN_NUMBA, f"numba {numba.__version__}: check smp_flightsim/jit/private.py, then add it to KNOWN_NUMBA"


def test_pyproject_bounds_numba_below_the_next_unknown_minor_release():
    deps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    [spec] = [d for d in deps if d.startswith("numba")]
    low, high = re.fullmatch(r"numba>=([\d.]+),<([\d.]+)", spec.replace(" ", "")).groups()
    major, minor = (int(v) for v in KNOWN_NUMBA[-1].split("."))
    assert _minor(low) == KNOWN_NUMBA[0] and high == f"{major}.{minor + 1}"


def test_the_refcount_free_decorator_option_is_taken():
    assert NO_REFCOUNT == {"_nrt": False}
    assert _scale_into.targetoptions.get("_nrt") is False
    out = np.empty(3)
    _scale_into(np.array([1.0, 2.0, 3.0]), 2.0, out)
    assert out.tolist() == [2.0, 4.0, 6.0] and _uses_inlined(3.0) == 7.0


def test_entry_points_and_the_fingerprint_call_the_same_compiled_code():
    a, out = np.array([1.0, -2.0]), np.empty(2)
    entry = entry_point(_scale_into, (typeof(a), typeof(3.0), typeof(out)))
    entry(a, 3.0, out)
    assert out.tolist() == [3.0, -6.0]
    compiled_entry(_scale_into, a, 0.5, out)(a, 0.5, out)
    assert out.tolist() == [0.5, -1.0]
    assert fingerprint is not None, "numba moved compute_fingerprint: BoundKernel takes the slow path on every call"
    assert fingerprint((a, 1.0, out)) == fingerprint((np.zeros(2), 2.0, np.zeros(2))) != fingerprint((a, 1, out))
    bound = BoundKernel(_scale_into, (a,), (2.0, out))
    bound((4.0, out))
    assert out.tolist() == [4.0, -8.0]


def test_the_cache_is_keyed_by_the_python_sources_alone(tmp_path):
    """A copy of the packages: editing a kernel's file moves the cache folder (and the installation
    digest); editing the regression baseline or a maneuver moves only the installation digest."""
    import shutil
    import subprocess
    import sys

    for name in ("smp_flightsim", "aircraft", "cueing"):
        shutil.copytree(ROOT / name, tmp_path / name, ignore=shutil.ignore_patterns("__pycache__"))

    def digests() -> tuple[str, str]:
        code = "import smp_flightsim as s; print(s.CODE_DIGEST, s.SOURCE_DIGEST)"
        out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, check=True, env={"PATH": ""})
        return tuple(out.stdout.split())  # type: ignore[return-value]

    first = digests()
    for data in ("smp_flightsim/paper/baselines/regress.json", "aircraft/maneuvers/loop.toml"):
        with (tmp_path / data).open("a") as f:
            f.write("\n")
        code, installed = digests()
        assert code == first[0] and installed != first[1]
        first = (code, installed)
    with (tmp_path / "cueing" / "washout.py").open("a") as f:
        f.write("\n")
    code, installed = digests()
    assert code != first[0] and installed != first[1]
