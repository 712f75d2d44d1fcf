"""The compiled OLD search (cmms_drake.old_kernels) against old.py's numpy functions."""

import numpy as np
import pytest

from cmms_drake import CmmsProblem, old, old_kernels, paper_scenario

RTOL = 1e-12


def assert_same(expected, actual):
    """Kernel results ``actual`` (found, *values) equal old.py's ``expected`` (tuple or None)."""
    assert actual[0] == (expected is not None), (expected, actual)
    if expected is not None:
        np.testing.assert_allclose(actual[1:], tuple(expected), rtol=RTOL, atol=0.0)


def check(rows, alpha_range, values=()):
    """OLD and alpha_interval (at the OLD extremes and ``values``) agree on ``rows``."""
    rows = old.LoadSplitRows(*(np.asarray(part, dtype=float) for part in rows))
    low, high = (float(v) for v in alpha_range)
    expected = old.optimal_load_distribution(rows, (low, high))
    assert_same(expected, old_kernels.optimal_load_distribution(*rows, low, high))
    if expected is not None:
        y_min, y_max = expected.sddot_min, expected.sddot_max
        values = (*values, y_min, y_max, 0.5 * (y_min + y_max), y_max + 1e-3 * max(1.0, abs(y_max)))
    for value in values:
        if np.isfinite(value):
            assert_same(old.alpha_interval(rows, value, (low, high)),
                        old_kernels.alpha_interval(*rows, float(value), low, high))
    return expected


def random_rows(rng, n):
    """n rows of eq. (23) with the special cases old.py handles: infinite limits, poles in
    [0, 1], rows free of u or of alpha, constant rows; often infeasible."""
    a0, a1 = rng.normal(size=n) * rng.choice([0.1, 1.0, 10.0], size=n), rng.normal(size=n)
    b0, b1 = rng.normal(size=n) * rng.choice([1.0, 10.0, 100.0]), rng.normal(size=n) * 10.0
    upper = rng.uniform(5.0, 100.0, size=n)
    lower = np.where(rng.random(n) < 0.8, -upper, upper - rng.uniform(1.0, 200.0, size=n))
    kind = rng.integers(0, 9, size=n)
    pole = kind == 1  # rho = a0 + a1 alpha vanishes at some alpha of [0, 1]
    a0[pole] = -a1[pole] * rng.choice([0.0, 0.25, 0.5, 1.0, rng.random()], size=pole.sum())
    a0[kind == 2], a1[kind == 2] = 0.0, 0.0  # no u term: the row bounds alpha alone
    b1[kind == 3] = 0.0
    a1[kind == 4], b1[kind == 4] = 0.0, 0.0  # free of alpha
    a0[kind == 5], a1[kind == 5], b1[kind == 5] = 0.0, 0.0, 0.0  # constant
    upper[kind == 6], lower[kind == 6] = np.inf, -np.inf
    lower[kind == 7] = -np.inf
    upper[kind == 8] = np.inf
    return old.LoadSplitRows(a0, a1, b0, b1, lower, upper)


#: OLD's range, a part of it, and fixed splits.
RANGES = ((0.0, 1.0), (0.0, 1.0), (0.2, 0.7), (0.0, 0.0), (1.0, 1.0), (0.5, 0.5), (0.3, 0.3), (0.71, 0.71))


def test_random_rows_agree():
    """Found-ness, extremes and alphas of OLD, and alpha_interval, on 2500 random row sets."""
    rng = np.random.default_rng(20240611)
    found = 0
    for _ in range(2500):
        rows = random_rows(rng, int(rng.integers(1, 21)))
        if np.all((rows.a0 == 0.0) & (rows.a1 == 0.0) & (rows.b1 == 0.0)):
            continue  # no rows left: see test_no_rows_left_raise_like_numpy
        alpha_range = RANGES[rng.integers(len(RANGES))]
        found += check(rows, alpha_range, values=rng.normal(size=2) * 50.0) is not None
    assert 300 < found < 2200  # both outcomes well represented


def test_alpha_free_rows_tie_at_half():
    """Rows free of alpha: every candidate ties; the kernel too settles on equal sharing."""
    rows = old.LoadSplitRows(np.array([1.0, -2.0]), np.zeros(2), np.array([3.0, 1.0]), np.zeros(2),
                             np.array([-10.0, -10.0]), np.array([10.0, 10.0]))
    expected = check(rows, (0.0, 1.0))
    assert expected.alpha_min == expected.alpha_max == 0.5


def test_exact_tie_of_distance_goes_to_the_first_alpha():
    """f ties (within the tolerance) at alpha 0.25 and 0.75 only; alpha 0.5 is a pole outside
    the row's limits, so infeasible."""
    rows = old.LoadSplitRows(np.array([-50.0, 1.0]), np.array([100.0, 0.0]), np.array([10.0 + 2e-8, 0.0]),
                             np.zeros(2), np.array([-10.0, -10.0]), np.array([10.0, 0.0]))
    assert check(rows, (0.25, 0.75)).alpha_max == 0.25


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_row_of_alpha_alone_at_its_limit(sign):
    """The best alpha is where b0 + b1 alpha meets the upper (sign 1) or lower limit; rounded,
    it lies 2e-16 past it, within the pole test's tolerance."""
    lower, upper = (np.array([-10.0, -10.0]), np.array([10.0, 1.0])) if sign > 0 else \
        (np.array([-10.0, -1.0]), np.array([10.0, 10.0]))
    rows = old.LoadSplitRows(np.array([2.0, 0.0]), np.array([-1.0, 0.0]), sign * np.array([0.0, -0.94]),
                             sign * np.array([0.0, 6.2]), lower, upper)
    expected = check(rows, (0.0, 1.0))
    bias = rows.b0[1] + rows.b1[1] * expected.alpha_max
    assert bias > rows.upper[1] or bias < rows.lower[1]


def test_unbounded_extremes():
    """No upper limit on y at any alpha: y_max = inf, attained at every alpha, so at 0.5."""
    rows = old.LoadSplitRows(np.array([1.0, 2.0]), np.array([1.0, -1.0]), np.array([0.5, 1.0]),
                             np.array([2.0, 0.0]), np.array([-10.0, -5.0]), np.array([np.inf, np.inf]))
    expected = check(rows, (0.0, 1.0))
    assert expected.sddot_max == np.inf and expected.alpha_max == 0.5


@pytest.mark.filterwarnings("ignore:invalid value:RuntimeWarning")
def test_nan_propagates_like_numpy():
    """A NaN coefficient or limit (as from inf * 0) gives what np.min / np.max make of it."""
    rng = np.random.default_rng(7)
    for _ in range(200):
        rows = random_rows(rng, int(rng.integers(2, 8)))
        part = rng.integers(6)
        rows[part][rng.integers(rows.a0.size)] = np.nan
        if np.all((rows.a0 == 0.0) & (rows.a1 == 0.0) & (rows.b1 == 0.0)):
            continue
        check(rows, (0.0, 1.0), values=(1.0, -3.0))


def test_no_rows_left_raise_like_numpy():
    """Rows all constant (a0 = a1 = b1 = 0) and holding, or none: old.py's reductions over no
    rows raise ValueError, and so do the kernels."""
    held = old.LoadSplitRows(np.zeros(2), np.zeros(2), np.ones(2), np.zeros(2), np.full(2, -2.0),
                             np.full(2, 2.0))
    empty = old.LoadSplitRows(*(np.zeros(0) for _ in range(6)))
    for rows in (held, empty):
        with pytest.raises(ValueError):
            old.optimal_load_distribution(rows)
        with pytest.raises(ValueError):
            old_kernels.optimal_load_distribution(*rows, 0.0, 1.0)
    with pytest.raises(ValueError):
        old.alpha_interval(empty, 1.0)
    with pytest.raises(ValueError):
        old_kernels.alpha_interval(*empty, 1.0, 0.0, 1.0)
    check(held._replace(b0=np.array([1.0, 3.0])), (0.0, 1.0))  # violated: None


def _max_x(rows, alpha_range):
    """The largest sdot^2 (1/s^2) where OLD (numpy) finds an admissible sddot: bisection."""
    low, high = 0.0, 1.0
    while old.optimal_load_distribution(old.at_speed(rows, high), alpha_range) is not None:
        low, high = high, 4.0 * high
    for _ in range(50):
        middle = 0.5 * (low + high)
        if old.optimal_load_distribution(old.at_speed(rows, middle), alpha_range) is None:
            high = middle
        else:
            low = middle
    return low


@pytest.mark.parametrize("case, overrides", [
    ("5.1", {}), ("5.3", {}), ("5.1", {"velocity_limits": ((2.5,) * 3,) * 2}),
    ("5.3", {"velocity_limits": ((2.5, 2.0, 3.0),) * 2, "acceleration_limits": ((30.0,) * 3,) * 2})])
def test_paper_rows_agree(case, overrides):
    """The rows planners pass: at a speed (up to and past the MVC), a stage with the next
    gridpoint's sheared rows and a bound on u, and on the lines x + 2 delta u = k."""
    problem = CmmsProblem(paper_scenario(case, **overrides))
    line, alpha_range = problem.share_line("old")
    delta = 0.02
    for s in (0.0, 0.3, 0.71):
        rows = problem.split_rows(problem.dynamics.evaluate(s), line)
        next_rows = problem.split_rows(problem.dynamics.evaluate(s + delta), line)
        stage = old.stacked(rows, old.sheared(next_rows, delta))  # a stage with interpolation
        top = _max_x(rows, alpha_range)
        for x in (0.0, 0.1 * top, 0.5 * top, 0.9 * top, 0.999 * top, top, top * (1 + 1e-9), 1.01 * top):
            at_speed = old.at_speed(rows, x)
            check(at_speed, alpha_range)
            check(at_speed, (0.5, 0.5))
            check(old.bounded(old.at_speed(stage, x), -5.0, 3.0), alpha_range)
        for k in (0.0, 0.3 * top, top, 2.0 * top):
            check(old.bounded(old.on_line(stage, delta, k), 0.0, np.inf), alpha_range)
            check(old.on_line(rows, delta, k), alpha_range)


def test_a_workspace_for_other_rows_is_refused():
    """A search's workspace holds its stage's rows and one more: another width would search rows
    of another stage (or garbage) too."""
    problem = CmmsProblem(paper_scenario("5.1"))
    line, alpha_range = problem.share_line("old")
    arrays = np.array(problem.split_rows(problem.dynamics.evaluate(0.5), line))
    for rows in (arrays.shape[1], arrays.shape[1] + 2):
        with pytest.raises(ValueError, match="workspace is not one for these rows"):
            old_kernels.extremes_at_speed(arrays, 1.0, -np.inf, np.inf, *alpha_range, old_kernels.workspace(rows))
    found = old_kernels.extremes_at_speed(arrays, 1.0, -np.inf, np.inf, *alpha_range,
                                          old_kernels.workspace(arrays.shape[1] + 1))
    assert_same(old.optimal_load_distribution(old.at_speed(old.StageRows(*arrays), 1.0), alpha_range), found)
    work = old_kernels.workspace(arrays.shape[1] + 1)
    for slot in (-1, old_kernels.HINTS):  # a warm start the workspace does not hold
        with pytest.raises(ValueError, match="hint slot is not one of the workspace's"):
            old_kernels.hinted(arrays, 0.0, 1.0, False, -np.inf, np.inf, *alpha_range, work, slot)
    assert_same(old.optimal_load_distribution(old.at_speed(old.StageRows(*arrays), 1.0), alpha_range),
                old_kernels.hinted(arrays, 0.0, 1.0, False, -np.inf, np.inf, *alpha_range, work, 0))


@pytest.mark.parametrize("case", ["5.1", "5.3"])
def test_stage_questions_agree(case):
    """The planners' compiled questions (at a speed, on a line, the alphas of a chosen sddot)
    on an interpolation stage's rows equal old.py's composition of at_speed / on_line /
    bounded / optimal_load_distribution / alpha_interval."""
    problem = CmmsProblem(paper_scenario(case, velocity_limits=((2.5,) * 3,) * 2))
    line, alpha_range = problem.share_line("old")
    rng = np.random.default_rng(2)
    for s in (0.1, 0.5, 0.9):
        delta = 0.01
        rows = old.stacked(problem.split_rows(problem.dynamics.evaluate(s), line),
                           old.sheared(problem.split_rows(problem.dynamics.evaluate(s + delta), line), delta))
        arrays = np.array(rows)
        work = old_kernels.workspace(arrays.shape[1] + 1)  # (one for all the searches, as a pass's)
        for x, k, low, high in zip(rng.uniform(0.0, 30.0, 8), rng.uniform(0.0, 30.0, 8),
                                   rng.uniform(-200.0, 0.0, 8), rng.uniform(0.0, 200.0, 8)):
            for bounds in ((-np.inf, np.inf), (low, high)):
                assert_same(old.optimal_load_distribution(old.bounded(old.at_speed(rows, x), *bounds), alpha_range),
                            old_kernels.extremes_at_speed(arrays, x, *bounds, *alpha_range, work))
                assert_same(old.optimal_load_distribution(old.bounded(old.on_line(rows, delta, k), *bounds),
                                                          alpha_range),
                            old_kernels.extremes_on_line(arrays, delta, k, *bounds, *alpha_range, work))
            for u in (low, 0.5 * (low + high), high):
                assert_same(old.alpha_interval(old.at_speed(rows, x), u, alpha_range),
                            old_kernels.alphas_at_speed(arrays, x, u, *alpha_range))


def _warm_accepted(arrays, x, bounds, alpha_range, work, slot):
    """Whether the warm search of hinted would answer at sdot^2 = x (a copy of its hint asked)."""
    rows = old.bounded(old.at_speed(old.StageRows(*arrays), x), *bounds)
    hint = work[6][slot].copy()
    if hint[0] == old_kernels._NOTHING:
        return False
    return old_kernels._warm(*(np.ascontiguousarray(part) for part in rows), *alpha_range, hint,
                             old_kernels.workspace(len(rows.a0)))[0]


def assert_close(exact, warm, bounds):
    """A warm-started search's answer equals the full search's: found, the extremes to 1e-12,
    their alphas to 1e-9, except the alpha of an extreme at the bound on y itself (a flat stretch,
    whose alpha the passes do not read)."""
    assert warm[0] == exact[0]
    if exact[0]:
        for side, (value, alpha) in enumerate(zip(exact[1:3], exact[3:5])):
            assert warm[1 + side] == value or abs(warm[1 + side] - value) <= 1e-12 * max(1.0, abs(value)), (exact, warm)
            if not abs(value - bounds[side]) <= 1e-9 * max(1.0, abs(bounds[side])):  # (a tie with the bound)
                assert abs(warm[3 + side] - alpha) <= 1e-9, (exact, warm)


@pytest.mark.parametrize("case, share", [("5.1", 0.9), ("5.3", 0.9), ("5.1 limits", 0.4)])
def test_warm_started_searches_equal_the_full_search(case, share):
    """hinted along a path, as a pass asks (each stage's rows in turn, a speed below its
    top, with and without a bound on sddot), answers as extremes_at_speed, and most of its
    searches (``share``) need no full search (with joint limits fewer: the acceleration limits'
    rows are free of alpha, and an optimum flat along one takes the full search)."""
    limits = dict(velocity_limits=((2.0,) * 3,) * 2, acceleration_limits=((30.0,) * 3,) * 2) if "limits" in case else {}
    problem = CmmsProblem(paper_scenario(case.split()[0], **limits))
    line, alpha_range = problem.share_line("old")
    grid = np.linspace(0.0, 1.0, 61)
    coefficients = problem.dynamics.evaluate_many(grid)
    rows = problem.split_rows(coefficients, line)
    staged = old.stacked(old.StageRows(*(part[:-1] for part in rows)),
                         old.sheared(old.StageRows(*(part[1:] for part in rows)), np.diff(grid)[:, None]))
    work = old_kernels.workspace(staged.a0.shape[1] + 1)
    accepted = asked = 0
    for i in range(grid.size - 1):
        arrays = np.ascontiguousarray(np.array([part[i] for part in staged]))
        exact_work = old_kernels.workspace(arrays.shape[1] + 1)
        x = old_kernels.extremes_on_line(arrays, grid[1], 0.0, 0.0, np.inf, *alpha_range, exact_work)[2]
        for slot, (fraction, bounds) in enumerate(((0.6, (-np.inf, np.inf)), (0.9, (-5.0, 2.0)))):
            speed = 0.0 if not np.isfinite(x) else fraction * x
            accepted += _warm_accepted(arrays, speed, bounds, alpha_range, work, slot)
            asked += 1
            assert_close(old_kernels.extremes_at_speed(arrays, speed, *bounds, *alpha_range, exact_work),
                         old_kernels.hinted(arrays, 0.0, speed, False, *bounds, *alpha_range, work, slot), bounds)
    assert accepted >= share * asked, (accepted, asked)


def test_warm_started_searches_of_random_rows_equal_the_full_search():
    """Rows that drift at random (hints that fit, then do not) and rows drawn anew each time
    (poles, infinite limits, constant rows, infeasible sets): always the full search's answer."""
    rng = np.random.default_rng(7)
    work = old_kernels.workspace(8)
    for trial in range(600):
        rows = random_rows(rng, 7) if trial % 3 == 0 else old.LoadSplitRows(*(
            part + (0.02 * rng.normal(size=7) * np.where(np.isfinite(part), np.abs(part) + 1.0, 0.0)
                    if name not in ("lower", "upper") else 0.0) for name, part in zip(old.LoadSplitRows._fields, rows)))
        arrays = old.StageRows(rows.a0, rows.a1, np.zeros(7), np.zeros(7), rows.b0, rows.b1, rows.lower, rows.upper)
        arrays = np.ascontiguousarray(np.array(arrays))
        bounds = (-np.inf, np.inf) if trial % 2 else (-3.0, 4.0)
        alpha_range = RANGES[trial % 3]
        assert_close(old_kernels.extremes_at_speed(arrays, 1.0, *bounds, *alpha_range, old_kernels.workspace(8)),
                     old_kernels.hinted(arrays, 0.0, 1.0, False, *bounds, *alpha_range, work, 0), bounds)
