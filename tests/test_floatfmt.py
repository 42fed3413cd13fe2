"""The compiled formatter writes exactly what repr writes."""

import numpy as np

from smp_flightsim.runlog.floatfmt import csv_rows

SPECIAL = [0.0, -0.0, 1.0, 0.1, 0.3, 1e16, 1e15, 9999999999999998.0, 1.5e16, 1e-4, 1e-5, 123456.0, 5e-324,
           2.2250738585072014e-308, 1.7976931348623157e308, np.nan, np.inf, -np.inf, 1e22, 1e23, 2.0**63, 1 / 3, 9.5,
           1.05, 100.001, 1.0000000000000002, 10.000000000000002, 1e-7, 12345678901234567890.0]  # fmt: skip


def _cells(values: np.ndarray) -> list[str]:
    return csv_rows(values[:, None], -1, np.zeros(1, dtype=bool)).tobytes().decode().splitlines()


def test_repr_of_special_and_random_doubles():
    rng = np.random.default_rng(0)
    bits = rng.integers(0, 2**64 - 1, size=200_000, dtype=np.uint64, endpoint=True)
    values = np.concatenate([SPECIAL, bits.view(np.float64), rng.standard_normal(50_000), np.arange(5000) * 0.02,
                             [10.0**k for k in range(-320, 309)], (rng.integers(1, 2**52, 5000, dtype=np.uint64)).view(np.float64)])  # fmt: skip
    assert _cells(values) == [repr(float(v)) for v in values]


def test_integer_column_and_blank_nan():
    rows = np.array([[1.5, 3.0, np.nan, np.nan], [-0.0, 0.0, 2.0, np.nan], [7.0, -120.0, 1.0, 0.5]])
    text = csv_rows(rows, 1, np.array([False, False, True, False])).tobytes().decode()
    assert text == "1.5,3,,nan\n-0.0,0,2.0,nan\n7.0,-120,1.0,0.5\n"
