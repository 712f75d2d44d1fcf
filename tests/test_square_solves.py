import numpy as np
import pytest

from cmms_drake import square_solves
from cmms_drake.errors import CmmsError


def solved(J, b):
    LU, swaps, singular = square_solves.factor(J)
    return square_solves.solve(LU, swaps, b), singular


def test_solves_equal_lapacks_to_rounding():
    """Random systems, ill-conditioned ones, ones that need row swaps (zeros on the diagonal, ties
    in a column) and a second right-hand side on the same factors: LAPACK's solutions to rounding."""
    rng = np.random.default_rng(11)
    J = rng.normal(size=(200, 6, 6))
    J[1] = np.eye(6)[[1, 0, 3, 2, 5, 4]]  # a permutation: every pivot a swap
    J[2, :, 0] = 1.0  # equal entries in the first column
    J[3] = rng.normal(size=(6, 6)) @ np.diag(10.0 ** -np.arange(6)) @ rng.normal(size=(6, 6))  # cond ~1e5
    given = J.copy()
    LU, swaps, singular = square_solves.factor(J)
    assert not singular.any()
    np.testing.assert_array_equal(J, given)  # (factored in a copy)
    for b in (rng.normal(size=(200, 6)), rng.normal(size=(200, 6)) * 1e3):
        x = square_solves.solve(LU, swaps, b)
        np.testing.assert_allclose(x, np.linalg.solve(J, b[..., None])[..., 0], rtol=1e-9, atol=1e-12)
        residual = np.abs(np.einsum("mij,mj->mi", J, x) - b).max(axis=1)  # backward stable, as LAPACK's
        assert np.all(residual <= 1e-13 * np.abs(J).max(axis=(1, 2)) * np.abs(x).max(axis=1))


def test_singular_matrices_are_told_and_nan_propagates():
    """A pivot exactly 0 (a zero column, two equal rows) marks the matrix singular, the others
    solve as alone; NaN in a matrix gives NaN, no error."""
    rng = np.random.default_rng(12)
    J, b = rng.normal(size=(4, 6, 6)), rng.normal(size=(4, 6))
    J[1, :, 3] = 0.0
    J[2, 4] = J[2, 1]
    J[3, 2, 2] = np.nan
    LU, swaps, singular = square_solves.factor(J)
    np.testing.assert_array_equal(singular, [False, True, True, False])
    x = square_solves.solve(LU[[0]], swaps[[0]], b[[0]])
    np.testing.assert_allclose(x, np.linalg.solve(J[:1], b[:1, :, None])[..., 0], rtol=1e-12)
    assert np.isnan(square_solves.solve(LU[[3]], swaps[[3]], b[[3]])).all()


def test_bad_input_gets_the_package_error():
    """Matrices that are not m square ones, non-numbers, and factors or right-hand sides that do
    not belong together are refused (the compiled loops check no bounds)."""
    J, b = np.eye(3)[None].repeat(2, axis=0), np.ones((2, 3))
    LU, swaps, _ = square_solves.factor(J)
    for bad, what in ((np.ones((2, 3, 4)), "square matrices"), (np.ones((3, 3)), "square matrices"),
                      ([["a"]], "real numbers"), (np.ones((1, 2, 2)) * 1j, "real numbers")):
        with pytest.raises(CmmsError, match=what):
            square_solves.factor(bad)
    for args, what in (((LU, swaps, np.ones((2, 4))), "b must have shape"), ((LU, swaps, "b"), "real numbers"),
                       ((LU, swaps[:1], b), "factor\\(\\)'s factors"), ((LU, swaps.astype(float), b), "factors"),
                       ((LU.tolist(), swaps, b), "factors")):
        with pytest.raises(CmmsError, match=what):
            square_solves.solve(*args)
    np.testing.assert_array_equal(square_solves.solve(LU, swaps, b.tolist()), b)
