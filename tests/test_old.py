"""OLD's closed form (Alg. 4.3/4.4, Theorem 4.2) against brute force over a dense alpha grid."""

import numpy as np
import pytest

from cmms_drake.old import (
    LoadSplitRows, acceleration_curves, candidate_alphas, load_split_rows, optimal_load_distribution)

GRID = np.linspace(0.0, 1.0, 50001)


def brute_force(rows):
    """max f and min g over the grid alphas where g <= f (None if none)."""
    f, g = acceleration_curves(rows, GRID)
    ok = g <= f
    if not ok.any():
        return None
    return g[ok].min(), f[ok].max()


def assert_matches_brute_force(rows):
    exact = optimal_load_distribution(rows)
    brute = brute_force(rows)
    if brute is None:
        assert exact is None or _interval_width(rows, exact) < 1e-6
        return exact
    assert exact is not None
    low, high = brute
    scale = max(1.0, abs(low), abs(high))
    # The grid only approaches the optimum from inside; the exact value is never worse.
    assert exact.sddot_max >= high - 1e-9 * scale
    assert exact.sddot_min <= low + 1e-9 * scale
    assert exact.sddot_max <= high + 1e-3 * scale
    assert exact.sddot_min >= low - 1e-3 * scale
    # The returned alphas admit the returned accelerations.
    for alpha, value in ((exact.alpha_max, exact.sddot_max), (exact.alpha_min, exact.sddot_min)):
        f, g = acceleration_curves(rows, [alpha])
        assert g[0] - 1e-7 * scale <= value <= f[0] + 1e-7 * scale
    return exact


def _interval_width(rows, exact):
    return exact.sddot_max - exact.sddot_min


def scenario_points(problem, rng, count):
    for _ in range(count):
        s, sdot = rng.uniform(0, 1), rng.uniform(0, 6)
        c = problem.dynamics.evaluate(s)
        yield s, sdot, load_split_rows(c, sdot, problem.internal_wrench, problem.scenario.torque_limits)


@pytest.mark.parametrize("fixture", ["problem_51", "problem_53"])
def test_old_equals_brute_force_on_the_scenario(fixture, request):
    problem = request.getfixturevalue(fixture)
    rng = np.random.default_rng(3)
    poles = 0
    for s, sdot, rows in scenario_points(problem, rng, 40):
        poles += np.any(np.sign(rows.a0) != np.sign(rows.a0 + rows.a1))
        exact = assert_matches_brute_force(rows)
        assert exact.sddot_min < 0 < exact.sddot_max  # both regions present at these speeds
    assert poles > 0, "the sample must include points with a pole inside [0, 1]"


def random_rows(rng, n=6, pole_rows=2):
    a0 = rng.normal(size=2 * n)
    a1 = rng.normal(size=2 * n)
    # Force poles inside (0, 1) on some rows: rho = a0 + a1 alpha changes sign.
    for r in rng.choice(2 * n, pole_rows, replace=False):
        root = rng.uniform(0.05, 0.95)
        a1[r] = rng.choice([-1, 1]) * rng.uniform(0.5, 3)
        a0[r] = -a1[r] * root
    b0, b1 = rng.normal(size=2 * n), rng.normal(size=2 * n)
    limits = rng.uniform(1.0, 4.0, size=2 * n)
    return LoadSplitRows(a0, a1, b0, b1, -limits, limits)


def test_old_equals_brute_force_with_poles_inside():
    rng = np.random.default_rng(4)
    feasible = 0
    for _ in range(200):
        rows = random_rows(rng)
        feasible += assert_matches_brute_force(rows) is not None
    assert feasible > 50


def test_k_zero_parallel_and_coincident_curves():
    # Row 0: a1 = 0, b1 = 0 (k = 0: f constant in alpha); row 1 coincides with row 0;
    # row 2 is row 0 shifted (parallel, never meets); row 3 increasing, row 4 decreasing.
    rows = LoadSplitRows(
        a0=np.array([1.0, 1.0, 1.0, 1.0, 2.0]), a1=np.array([0.0, 0.0, 0.0, 1.0, -1.0]),
        b0=np.array([0.0, 0.0, 0.5, 0.0, 0.0]), b1=np.array([0.0, 0.0, 0.0, 0.0, 0.0]),
        lower=-np.array([5.0, 5.0, 5.0, 3.0, 3.0]), upper=np.array([5.0, 5.0, 5.0, 3.0, 3.0]))
    exact = assert_matches_brute_force(rows)
    # f_3 = 3 / (1 + a) decreases, f_4 = 3 / (2 - a) increases: they meet at a = 0.5, u = 2.
    assert exact.sddot_max == pytest.approx(2.0)
    assert exact.alpha_max == pytest.approx(0.5)


def test_tie_prefers_equal_sharing():
    rows = LoadSplitRows(*(np.array([v]) for v in (1.0, 0.0, 0.0, 0.0)), np.array([-1.0]), np.array([1.0]))
    exact = optimal_load_distribution(rows)
    assert exact.sddot_max == pytest.approx(1.0) and exact.alpha_max == pytest.approx(0.5)


def test_no_alpha_admits_any_acceleration():
    # Row 0 needs alpha <= 0.2 at rest (its torque b0 + b1 alpha), row 1 needs alpha >= 0.8.
    rows = LoadSplitRows(a0=np.array([1.0, 1.0]), a1=np.zeros(2), b0=np.array([0.0, -10.0]),
                         b1=np.array([10.0, 10.0]), lower=-np.array([2.0, 2.0]), upper=np.array([2.0, 2.0]))
    f, g = acceleration_curves(rows, GRID)
    assert np.all(g > f)
    assert optimal_load_distribution(rows) is None


def test_candidates_include_the_ends_and_stay_in_range():
    rows = random_rows(np.random.default_rng(5))
    alphas = candidate_alphas(rows)
    assert alphas[0] == 0.0 and alphas[-1] == 1.0
    assert np.all(np.diff(alphas) > 0)
