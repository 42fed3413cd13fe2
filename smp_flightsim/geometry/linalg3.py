"""3x3 linear algebra as allocation-free compiled kernels (numba's own np.linalg calls LAPACK,
slow for 3x3 and slow to compile): used by the kinematics and the rotation stage."""

from __future__ import annotations

import numpy as np

from smp_flightsim.jit import inplace


@inplace
def inv3_into(a: np.ndarray, out: np.ndarray) -> None:
    """Inverse of a 3x3 matrix by cofactors into out (no LAPACK call)."""
    out[0, 0] = a[1, 1] * a[2, 2] - a[1, 2] * a[2, 1]
    out[0, 1] = a[0, 2] * a[2, 1] - a[0, 1] * a[2, 2]
    out[0, 2] = a[0, 1] * a[1, 2] - a[0, 2] * a[1, 1]
    out[1, 0] = a[1, 2] * a[2, 0] - a[1, 0] * a[2, 2]
    out[1, 1] = a[0, 0] * a[2, 2] - a[0, 2] * a[2, 0]
    out[1, 2] = a[0, 2] * a[1, 0] - a[0, 0] * a[1, 2]
    out[2, 0] = a[1, 0] * a[2, 1] - a[1, 1] * a[2, 0]
    out[2, 1] = a[0, 1] * a[2, 0] - a[0, 0] * a[2, 1]
    out[2, 2] = a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]
    det = a[0, 0] * out[0, 0] + a[0, 1] * out[1, 0] + a[0, 2] * out[2, 0]
    for i in range(3):
        for j in range(3):
            out[i, j] /= det


@inplace
def matmul3_into(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """out = a b for 3x3 matrices, written out (numba's @ calls BLAS, slow for 3x3)."""
    for i in range(3):
        for j in range(3):
            out[i, j] = a[i, 0] * b[0, j] + a[i, 1] * b[1, j] + a[i, 2] * b[2, j]


@inplace
def solve3_into(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """out = x with a x = b for a 3x3 a (Cramer's rule: no inverse); out may be b."""
    b0, b1, b2 = b[0], b[1], b[2]
    c00 = a[1, 1] * a[2, 2] - a[1, 2] * a[2, 1]
    c01 = a[0, 2] * a[2, 1] - a[0, 1] * a[2, 2]
    c02 = a[0, 1] * a[1, 2] - a[0, 2] * a[1, 1]
    c10 = a[1, 2] * a[2, 0] - a[1, 0] * a[2, 2]
    c11 = a[0, 0] * a[2, 2] - a[0, 2] * a[2, 0]
    c12 = a[0, 2] * a[1, 0] - a[0, 0] * a[1, 2]
    c20 = a[1, 0] * a[2, 1] - a[1, 1] * a[2, 0]
    c21 = a[0, 1] * a[2, 0] - a[0, 0] * a[2, 1]
    c22 = a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]
    det = a[0, 0] * c00 + a[0, 1] * c10 + a[0, 2] * c20
    out[0] = (c00 * b0 + c01 * b1 + c02 * b2) / det
    out[1] = (c10 * b0 + c11 * b1 + c12 * b2) / det
    out[2] = (c20 * b0 + c21 * b1 + c22 * b2) / det
