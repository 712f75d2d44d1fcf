"""OLD over the simplex (K arms) against a brute-force simplex grid, the K = 2 closed form, LPP
and the equal split."""

import functools
import itertools

import numpy as np
import pytest

import cmms_drake
from cmms_drake import old, simplex
from cmms_drake.old import LoadSplitRows

TOLERANCE = 1e-9


@functools.lru_cache(maxsize=None)
def simplex_grid(K, N):
    """Every alpha with alpha_i = k_i / N summing to 1: shape (m, K)."""
    heads = np.array([c for c in itertools.product(range(N + 1), repeat=K - 1) if sum(c) <= N], dtype=float)
    return np.column_stack([heads, N - heads.sum(axis=1)]) / N


def brute_force(arm_rows, grid, y_bounds=(-np.inf, np.inf)):
    """(min, max) of y over the grid alphas admitting some y (None if none): a lower bound on
    the exact extent, as the grid only approaches the optimum from inside."""
    f, g = np.full(len(grid), y_bounds[1]), np.full(len(grid), y_bounds[0])
    for i, rows in enumerate(arm_rows):
        f_i, g_i = old.acceleration_curves(rows, grid[:, i])
        f, g = np.minimum(f, f_i), np.maximum(g, g_i)
    ok = g <= f
    return (g[ok].min(), f[ok].max()) if ok.any() else None


def assert_admissible(arm_rows, alphas, y, y_bounds=(-np.inf, np.inf)):
    """The shares lie in the simplex and admit y in every row, to TOLERANCE."""
    assert alphas.shape == (len(arm_rows),)
    assert np.all(alphas >= -TOLERANCE) and abs(alphas.sum() - 1.0) <= 1e-12
    assert y_bounds[0] - TOLERANCE <= y <= y_bounds[1] + TOLERANCE
    for alpha, rows in zip(alphas, arm_rows):
        tau = (rows.a0 + rows.a1 * alpha) * y + rows.b0 + rows.b1 * alpha
        slack = TOLERANCE * np.maximum(1.0, np.abs(np.where(np.isfinite(rows.upper), rows.upper, 0.0)))
        assert np.all(tau >= rows.lower - slack) and np.all(tau <= rows.upper + slack)


def assert_exact(arm_rows, grid, y_bounds=(-np.inf, np.inf)):
    """Both directions: never worse than the grid's best, and attained by admissible shares."""
    exact = simplex.simplex_load_distribution(arm_rows, y_bounds)
    brute = brute_force(arm_rows, grid, y_bounds)
    if brute is None:
        return exact
    assert exact is not None
    scale = max(1.0, *np.abs(brute))
    assert exact.y_max >= brute[1] - TOLERANCE * scale
    assert exact.y_min <= brute[0] + TOLERANCE * scale
    for alphas, y in ((exact.alpha_max, exact.y_max), (exact.alpha_min, exact.y_min)):
        if np.isfinite(y):
            assert_admissible(arm_rows, alphas, y, y_bounds)
    return exact


def random_arm(rng, n, pole_rows=1, infinite_rows=0):
    """Rows of one arm in (alpha_i, y): random like test_old, with poles inside (0, 1)
    (a0 + a1 alpha_i changes sign) and some rows without limits."""
    a0, a1, b0, b1 = rng.normal(size=(4, n))
    for r in rng.choice(n, pole_rows, replace=False):
        a1[r] = rng.choice([-1, 1]) * rng.uniform(0.5, 3)
        a0[r] = -a1[r] * rng.uniform(0.05, 0.95)
    limits = rng.uniform(1.0, 4.0, size=n)
    limits[rng.choice(n, infinite_rows, replace=False)] = np.inf
    return LoadSplitRows(a0, a1, b0, b1, -limits, limits)


@pytest.mark.parametrize("K, N", [(3, 60), (4, 60)])
def test_random_rows_equal_brute_force(K, N):
    rng = np.random.default_rng(10 + K)
    feasible = 0
    for _ in range(150):
        arm_rows = tuple(random_arm(rng, 3, infinite_rows=int(rng.integers(0, 2))) for _ in range(K))
        feasible += assert_exact(arm_rows, simplex_grid(K, N)) is not None
    assert feasible > 50


def random_stage(rng, n):
    """Random StageRows of one arm in (alpha_i, u, x)."""
    limits = rng.uniform(1.0, 4.0, size=n)
    return old.StageRows(*rng.normal(size=(6, n)), -limits, limits)


def test_uneven_arms_on_a_line_with_bounds():
    """Arms of 2, 3 and 4 rows in x on a line x + 2 delta u = k, x >= 0 (the planners' faces),
    and in u with a bound on u."""
    rng = np.random.default_rng(7)
    for _ in range(100):
        stage = tuple(random_stage(rng, n) for n in (2, 3, 4))
        assert_exact(simplex.on_line(stage, 0.05, rng.uniform(0, 2)), simplex_grid(3, 60), (0.0, np.inf))
        assert_exact(simplex.at_speed(stage, rng.uniform(0, 2)), simplex_grid(3, 60), (-0.5, 0.7))


def test_interpolation_rows_stack_the_sheared_next_gridpoint():
    rng = np.random.default_rng(8)
    here, after = (tuple(random_stage(rng, 3) for _ in range(3)) for _ in range(2))
    rows = simplex.stacked(here, simplex.sheared(after, 0.02))
    assert [r.a0.size for r in rows] == [6, 6, 6]
    for i in range(3):
        assert np.allclose(rows[i].a0, old.stacked(here[i], old.sheared(after[i], 0.02)).a0)
    assert_exact(simplex.at_speed(rows, 0.3), simplex_grid(3, 60))


@pytest.fixture(scope="module")
def three_arms():
    return cmms_drake.CmmsProblem(cmms_drake.three_planar_arms())


def real_points(problem, rng, count, max_sdot=8.0):
    """(s, sdot, coefficients, per-arm rows in u) at random phase-plane points."""
    s = rng.uniform(0.0, 1.0, count)
    for c in problem.dynamics.evaluate_many(s):
        sdot = rng.uniform(0.0, max_sdot)
        rows = simplex.simplex_rows(c, problem.internal_wrench, problem.torque_limits)
        yield c.s, sdot, c, simplex.at_speed(rows, sdot ** 2)


def test_three_planar_arms_brute_force_lpp_and_equal_split(three_arms):
    problem = three_arms
    rng = np.random.default_rng(11)
    for s, sdot, c, arm_rows in real_points(problem, rng, 25):
        exact = assert_exact(arm_rows, simplex_grid(3, 60))
        assert exact is not None and exact.y_min < exact.y_max
        lpp = problem.acceleration_bounds(s, sdot, "lpp", coefficients=c)  # internal forces free
        scale = max(1.0, abs(lpp.sddot_min), abs(lpp.sddot_max))
        assert lpp.sddot_min <= exact.y_min + 1e-6 * scale and exact.y_max <= lpp.sddot_max + 1e-6 * scale
        equal = old.load_split_rows(c, sdot, problem.internal_wrench, problem.torque_limits,
                                    old.fixed_shares(np.full(3, 1.0 / 3.0)))
        low, high = old.fixed_split_interval(equal, 0.0)
        assert exact.y_min <= low + TOLERANCE * scale and high <= exact.y_max + TOLERANCE * scale


def test_three_planar_arms_beyond_the_velocity_limit_curve(three_arms):
    """Fast enough, no shares admit any sddot: None, and the grid agrees."""
    rng = np.random.default_rng(12)
    outcomes = [assert_exact(rows, simplex_grid(3, 60)) is None
                for _, _, _, rows in real_points(three_arms, rng, 20, max_sdot=60.0)]
    assert any(outcomes) and not all(outcomes)


def test_rows_at_equal_shares_equal_the_fixed_split_rows(three_arms):
    c = three_arms.dynamics.evaluate(0.4)
    rows = simplex.simplex_rows(c, three_arms.internal_wrench, three_arms.torque_limits)
    fixed = old.stage_rows(c, three_arms.internal_wrench, three_arms.torque_limits,
                           old.fixed_shares(np.full(3, 1.0 / 3.0)))
    at_third = old.StageRows(*(np.concatenate(parts) for parts in zip(*(
        (r.a0 + r.a1 / 3, 0 * r.a1, r.p0 + r.p1 / 3, 0 * r.p1, r.q0 + r.q1 / 3, 0 * r.q1, r.lower, r.upper)
        for r in rows))))
    for mine, theirs in zip(at_third, fixed):
        np.testing.assert_allclose(mine, theirs, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("case", ["5.1", "5.3"])
def test_two_arms_equal_the_closed_form(case):
    problem = cmms_drake.CmmsProblem(cmms_drake.paper_scenario(case))
    rng = np.random.default_rng(13)
    for _, sdot, c, arm_rows in real_points(problem, rng, 40, max_sdot=6.0):
        closed = old.optimal_load_distribution(
            old.load_split_rows(c, sdot, problem.internal_wrench, problem.torque_limits))
        exact = simplex.simplex_load_distribution(arm_rows)
        for mine, theirs in ((exact.y_max, closed.sddot_max), (exact.y_min, closed.sddot_min)):
            assert mine == pytest.approx(theirs, rel=TOLERANCE, abs=TOLERANCE)
        for mine, theirs in ((exact.alpha_max, closed.alpha_max), (exact.alpha_min, closed.alpha_min)):
            np.testing.assert_allclose(mine, [theirs, 1.0 - theirs], atol=TOLERANCE)


def flat_arm(lower, upper, b0=0.0, b1=0.0, a0=1.0):
    """One row tau = a0 y + b0 + b1 alpha_i in [lower, upper] (no alpha_i y term)."""
    return LoadSplitRows(*(np.array([v], dtype=float) for v in (a0, 0.0, b0, b1, lower, upper)))


def test_ties_prefer_equal_sharing():
    exact = simplex.simplex_load_distribution((flat_arm(-1, 1),) * 3)
    assert (exact.y_min, exact.y_max) == pytest.approx((-1.0, 1.0))
    np.testing.assert_allclose(exact.alpha_max, np.full(3, 1 / 3))
    # Arm 1 must carry at least half (10 alpha_1 - 5 >= 0): the rest splits evenly.
    heavy = LoadSplitRows(*map(np.concatenate, zip(flat_arm(-1, 1), flat_arm(0, np.inf, -5, 10, a0=0.0))))
    arm_rows = (heavy, flat_arm(-1, 1), flat_arm(-1, 1))
    exact = simplex.simplex_load_distribution(arm_rows)
    np.testing.assert_allclose(exact.alpha_max, [0.5, 0.25, 0.25])
    np.testing.assert_allclose(simplex.simplex_alphas(arm_rows, 0.0, target=[0.0, 1.0, 0.0]), [0.5, 0.5, 0.0])


def test_unbounded_and_empty():
    # tau = y - alpha_i >= -1 only: y >= max_i alpha_i - 1, unbounded above, least at equal shares.
    arm_rows = (flat_arm(-1, np.inf, b1=-1.0),) * 3
    exact = simplex.simplex_load_distribution(arm_rows)
    assert exact.y_max == np.inf and exact.y_min == pytest.approx(-1.0 + 1.0 / 3.0)
    np.testing.assert_allclose(exact.alpha_min, np.full(3, 1 / 3))
    assert simplex.simplex_load_distribution(arm_rows, (-np.inf, 2.0)).y_max == 2.0
    # Each arm needs alpha_i >= 0.4 (10 alpha_i - 4 >= 0) at every y: the shares sum past 1.
    needy = (flat_arm(0, np.inf, -4, 10, a0=0.0),) * 3
    assert simplex.simplex_load_distribution(needy) is None
    assert simplex.simplex_alphas(needy, 0.0) is None
    assert simplex.simplex_load_distribution(arm_rows, (5.0, 3.0)) is None


def test_a_feasible_set_of_two_intervals():
    """alpha_i y is bilinear, so the admissible y need not be an interval: here arm 2 needs
    y <= 1 / (alpha_2 + 0.1) - 5 (convex in alpha_2) and y above its secant through
    alpha_2 = 0.2 and 0.8; the shares in between admit nothing, and y lies in
    [-125/27, -35/9] (alpha_2 in [0.8, 1]) or [-5/3, 5] (alpha_2 in [0, 0.2])."""
    arm2 = LoadSplitRows(a0=np.array([0.1, 1.0]), a1=np.array([1.0, 0.0]), b0=np.zeros(2),
                         b1=np.array([5.0, 100.0 / 27.0]), lower=np.array([-np.inf, -25.0 / 27.0]),
                         upper=np.array([0.5, np.inf]))
    arm_rows = (flat_arm(-10.0, 10.0), arm2)
    exact = assert_exact(arm_rows, simplex_grid(2, 2000))
    assert (exact.y_min, exact.y_max) == pytest.approx((-125.0 / 27.0, 5.0), rel=1e-12)
    np.testing.assert_allclose([exact.alpha_min, exact.alpha_max], [[0.0, 1.0], [1.0, 0.0]], atol=1e-12)
    for y, admissible in ((-4.0, True), (-3.8, False), (-3.0, False), (-1.7, False), (-1.6, True)):
        assert (simplex.simplex_alphas(arm_rows, y) is not None) == admissible
