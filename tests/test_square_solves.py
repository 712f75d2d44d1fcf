import numpy as np

from cmms_drake import square_solves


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
