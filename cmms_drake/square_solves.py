"""Batched solves J x = b of many small square systems (the continuation IK's task Jacobians of
six-joint arms, :mod:`cmms_drake.continuation`), compiled.

``np.linalg.solve`` on m matrices of 6 x 6 calls LAPACK once a matrix (about 85 us for a plan's
199); these loops factor all of them in one pass (LU with partial pivoting: each column's
largest entry, the first of equals, as LAPACK's ``getrf`` picks it) and keep the factors, so that
the second right-hand side of the same matrices costs a substitution alone. A matrix is singular
to it where a pivot is exactly 0, as to LAPACK (which then raises ``LinAlgError``): the caller
takes another route there. NaN propagates, as through LAPACK. The values equal LAPACK's to
rounding (its blocked and recursive orders round differently).
"""

import numpy as np
from numba import njit

from cmms_drake.errors import CmmsError, plain, real_array


def factor(J):
    """The LU factors of J (m, n, n), real: (LU (m, n, n), the rows swapped at each step (m, n),
    whether each matrix is singular (m,): a pivot exactly 0), or the package's error."""
    J = _real(J, "J")
    if J.ndim != 3 or J.shape[1] != J.shape[2]:
        raise CmmsError(f"J must be m square matrices, shape (m, n, n), got {J.shape}")
    return _factor(J)


def solve(LU, swaps, b):
    """x (m, n) with J x = b (m, n, real) for the factors ``LU``, ``swaps`` of :func:`factor`
    (of non-singular J), or the package's error."""
    b = _real(b, "b")
    if not (isinstance(LU, np.ndarray) and isinstance(swaps, np.ndarray) and LU.dtype == float
            and swaps.dtype == np.int64 and LU.ndim == 3 and swaps.shape == LU.shape[:2]):
        raise CmmsError("LU and swaps must be factor()'s factors")
    if b.shape != LU.shape[:2]:
        raise CmmsError(f"b must have shape {LU.shape[:2]} for these factors, got {b.shape}")
    return _solve(np.ascontiguousarray(LU), np.ascontiguousarray(swaps), b)


def _real(values, name):
    """``values`` as a C-contiguous float64 array, or the package's error."""
    try:
        return np.ascontiguousarray(real_array(values))
    except (TypeError, ValueError):
        raise CmmsError(f"{name} must be real numbers, got {plain(values)}") from None


@njit(cache=True, error_model="numpy")
def _factor(J):
    """:func:`factor` of J (m, n, n), C-contiguous float64 (the continuation's own)."""
    m, n = J.shape[0], J.shape[1]
    LU, swaps, singular = J.copy(), np.empty((m, n), dtype=np.int64), np.zeros(m, dtype=np.bool_)
    for p in range(m):
        A = LU[p]
        for k in range(n):
            pivot, largest = k, abs(A[k, k])
            for i in range(k + 1, n):
                if abs(A[i, k]) > largest:
                    pivot, largest = i, abs(A[i, k])
            swaps[p, k] = pivot
            if pivot != k:
                for j in range(n):
                    A[k, j], A[pivot, j] = A[pivot, j], A[k, j]
            if A[k, k] == 0.0:
                singular[p] = True
                continue
            for i in range(k + 1, n):
                A[i, k] /= A[k, k]
                for j in range(k + 1, n):
                    A[i, j] -= A[i, k] * A[k, j]
    return LU, swaps, singular


@njit(cache=True, error_model="numpy")
def _solve(LU, swaps, b):
    """:func:`solve` for factors of :func:`_factor` and b (m, n), C-contiguous float64."""
    m, n = b.shape
    x = b.copy()
    for p in range(m):
        row = x[p]
        for k in range(n):
            if swaps[p, k] != k:
                row[k], row[swaps[p, k]] = row[swaps[p, k]], row[k]
        for i in range(n):
            for j in range(i):
                row[i] -= LU[p, i, j] * row[j]
        for i in range(n - 1, -1, -1):
            for j in range(i + 1, n):
                row[i] -= LU[p, i, j] * row[j]
            row[i] /= LU[p, i, i]
    return x
