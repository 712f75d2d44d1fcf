"""LPP without an LP solver: the circuits' half-planes and polygons against the LP route."""

import dataclasses

import numpy as np
import pytest
from pydrake.solvers import ClpSolver, MathematicalProgram

from cmms_drake import CmmsProblem, paper_scenario, three_planar_arms
from cmms_drake import bounds, circuits, polygons
from cmms_drake.errors import CmmsError, InfeasibleError
from cmms_drake.planning import build_stages, plan
from cmms_drake.reachability import reachability
from cmms_drake.switching import switching_integration
from cmms_drake.stages import LppStage, PolygonStage
from paths import TurningArc

SYSTEMS = {
    "5.1": lambda: paper_scenario("5.1"),
    "5.2": lambda: paper_scenario("5.2"),
    "5.3": lambda: paper_scenario("5.3"),
    "5.1 joint limits": lambda: paper_scenario("5.1", velocity_limits=np.full((2, 3), 2.5),
                                               acceleration_limits=np.full((2, 3), 40.0)),
    "three arms": three_planar_arms,
}


@pytest.fixture(scope="module", params=sorted(SYSTEMS))
def problem(request):
    return CmmsProblem(SYSTEMS[request.param]())


def _lp_stages(problem, monkeypatch, *args):
    with monkeypatch.context() as patch:
        patch.setattr(problem, "lpp_half_planes", lambda coefficients: None)
        return build_stages(problem, "lpp", *args)


def _close(a, b, tolerance=1e-9):
    return abs(a - b) <= tolerance * max(1.0, abs(a), abs(b))


@pytest.mark.parametrize("discretization", ["interpolation", "collocation"])
def test_polygon_stages_answer_as_the_lp(problem, monkeypatch, discretization):
    rng = np.random.default_rng(7)
    grid = np.sort(np.concatenate([[0.0, 1.0], rng.uniform(0.0, 1.0, 28)]))
    fast = build_stages(problem, "lpp", grid, discretization)
    slow = _lp_stages(problem, monkeypatch, grid, discretization)
    assert all(isinstance(stage, PolygonStage) for stage in fast)
    assert all(isinstance(stage, LppStage) for stage in slow)
    compared = 0
    for i in rng.choice(len(grid), 12, replace=False):
        top_fast, top_slow = fast[i].max_x(), slow[i].max_x()
        assert _close(top_fast, top_slow), (i, top_fast, top_slow)
        for _ in range(3):
            band = tuple(np.sort(rng.uniform(0.0, 1.5 * top_slow, 2)))
            found_fast, found_slow = fast[i].x_range(band), slow[i].x_range(band)
            assert (found_fast is None) == (found_slow is None), (i, band, found_fast, found_slow)
            if found_slow is None:
                continue
            assert _close(found_fast[0], found_slow[0]) and _close(found_fast[1], found_slow[1])
            x = rng.uniform(*found_slow)
            step_fast, step_slow = fast[i].u_bounds(x, band), slow[i].u_bounds(x, band)
            assert _close(step_fast.u_min, step_slow.u_min) and _close(step_fast.u_max, step_slow.u_max)
            if discretization == "collocation":  # (with interpolation the polygon keeps x + 2 delta u >= 0)
                free_fast, free_slow = fast[i].u_bounds(x), slow[i].u_bounds(x)
                assert _close(free_fast.u_min, free_slow.u_min) and _close(free_fast.u_max, free_slow.u_max)
            compared += 1
        above = 1.01 * top_slow + 1e-6
        assert fast[i].u_bounds(above) is None and slow[i].u_bounds(above) is None
    assert compared >= 10


@pytest.mark.parametrize("discretization", ["interpolation", "collocation"])
def test_compiled_passes_equal_the_passes_over_each_stage(problem, discretization):
    """PolygonStages' backward and forward passes against reachability over the same stages one
    at a time (a plain list has no passes of its own): bit for bit, and the same failures."""
    grid = np.linspace(0.0, 1.0, 61)
    stages = build_stages(problem, "lpp", grid, discretization)
    for x_start, x_end in ((0.0, 0.0), (0.3, 0.0), (0.0, 1e6)):
        outcomes = []
        for staged in (stages, list(stages)):
            try:
                outcomes.append(reachability(staged, grid, x_start, x_end))
            except InfeasibleError as error:
                outcomes.append(str(error))
        fast, slow = outcomes
        if isinstance(slow, str):
            assert fast == slow
            continue
        for field in ("x", "u", "controllable"):
            np.testing.assert_array_equal(getattr(fast, field), getattr(slow, field))
        assert fast.alpha is None and slow.alpha is None


@pytest.mark.parametrize("N", [20, 61, 200])
def test_compiled_switching_curves_equal_the_steps_over_each_stage(problem, N):
    """The switching integrator's first curves in PolygonStages' compiled code against its
    Python steps over the same stages one at a time: bit for bit, the same steps and failures."""
    grid = np.linspace(0.0, 1.0, N)
    stages = build_stages(problem, "lpp", grid, "collocation")
    for x_start, x_end in ((0.0, 0.0), (0.5, 0.0), (0.2, 0.3), (0.0, 50.0)):
        outcomes = []
        for staged in (stages, list(stages)):
            try:
                profile, switches, steps = switching_integration(staged, grid, x_start, x_end)
                outcomes.append((profile.x.tobytes(), profile.u.tobytes(), switches.tobytes(), steps))
            except CmmsError as error:
                outcomes.append(str(error))
        assert outcomes[0] == outcomes[1]


@pytest.mark.parametrize("integrator", ["reachability", "switching"])
def test_plans_equal_the_lp_route(problem, monkeypatch, integrator):
    grid = np.linspace(0.0, 1.0, 40)
    fast = plan(problem.scenario, "lpp", integrator, gridpoints=grid, problem=problem)
    with monkeypatch.context() as patch:
        patch.setattr(problem, "lpp_half_planes", lambda coefficients: None)
        patch.setattr(problem, "lpp_rows", lambda coefficients: None)
        patch.setattr(problem, "wrenches_exist", lambda s, sdot, u: None)
        slow = plan(problem.scenario, "lpp", integrator, gridpoints=grid, problem=problem)
    assert fast.refinements == slow.refinements
    np.testing.assert_allclose(fast.sdot, slow.sdot, rtol=1e-9, atol=1e-9)
    assert _close(fast.traversal_time, slow.traversal_time)
    assert _close(fast.torque_ratio, slow.torque_ratio)


def test_torque_ratios_equal_the_lp(problem):
    """The closed form of the least torque ratio against TorqueRatioProgram, inside and outside
    the admissible set (and where no wrenches within the internal-force limits exist: inf)."""
    rng = np.random.default_rng(3)
    s = rng.uniform(0.0, 1.0, 40)
    coefficients = problem.dynamics.evaluate_many(s)
    x = rng.uniform(0.0, 60.0, s.size)
    u = rng.uniform(-150.0, 150.0, s.size)
    ratios, joints = circuits.torque_ratios(*problem.lpp_circuits(coefficients), x, u)
    program = problem.torque_ratio_program()
    for k in range(s.size):
        found = program.ratio(coefficients[k], x[k], u[k])
        if found is None:
            assert ratios[k] == np.inf
            continue
        assert _close(ratios[k], found[0], 1e-8), (k, ratios[k], found[0])
        # The joint named is at the ratio in the LP's optimum too (every row of the binding circuit is).
        excess = np.abs(found[1]) / problem.torque_limits
        assert _close(excess[joints[k]], ratios[k], 1e-6) or found[0] == 0.0


def test_torque_ratios_at_their_own_points_equal_those_of_the_circuits(problem):
    """torque_ratios_at (the checks' route: no Circuits kept) gives the ratios and joints of
    torque_ratios over the same points' circuits, bit for bit, at each point once and at
    samples that share points (read in place there); and refuses rank-deficient rows."""
    rng = np.random.default_rng(5)
    s = np.sort(rng.uniform(0.0, 1.0, 30))
    x, u = rng.uniform(0.0, 60.0, 45), rng.uniform(-150.0, 150.0, 45)
    for index in (np.arange(30), rng.integers(0, 30, 45)):
        fresh = problem.dynamics.evaluate_many(s)  # (a series whose circuits are not made yet)
        at = problem.lpp_torque_ratios(fresh, index, x[:index.size], u[:index.size])
        assert not fresh.made((problem, "lpp circuits"))
        ratios, joints = circuits.torque_ratios(*problem.lpp_circuits(fresh), x[:index.size], u[:index.size], index)
        np.testing.assert_array_equal(at[0], ratios)
        np.testing.assert_array_equal(at[1], joints)
        again = problem.lpp_torque_ratios(fresh, index, x[:index.size], u[:index.size])  # (now from the circuits)
        np.testing.assert_array_equal(again[0], ratios)
    assert np.isinf(ratios).any() or np.ptp(ratios) > 0.0  # (motions inside and outside the limits)
    rows = problem.lpp_rows(fresh)
    assert circuits.torque_ratios_at(rows._replace(G=np.zeros_like(rows.G)), x[:30], u[:30]) is None


def test_torque_ratios_refuse_samples_that_are_not_their_points(problem):
    """Bad samples get the package's error, not a read past the points in compiled code."""
    s = np.linspace(0.0, 1.0, 5)
    coefficients = problem.dynamics.evaluate_many(s)
    x, u = np.full(5, 1.0), np.zeros(5)
    for bad, match in ((np.array([0, 1, 5]), "index must be"), (np.array([-1, 0]), "index must be"),
                       (np.array([0.0, 1.0]), "index must be"), (np.zeros((2, 2), dtype=int), "index must be")):
        with pytest.raises(CmmsError, match=match):
            problem.lpp_torque_ratios(coefficients, bad, x[:bad.shape[0]], u[:bad.shape[0]])
    with pytest.raises(CmmsError, match="x must be 5 numbers"):
        problem.lpp_torque_ratios(coefficients, np.arange(5), x[:4], u)
    with pytest.raises(CmmsError, match="u must be 5 numbers"):
        circuits.torque_ratios_at(problem.lpp_rows(coefficients), x, "fast")
    with pytest.raises(CmmsError, match="x must be 5 numbers"):
        circuits.torque_ratios(*problem.lpp_circuits(coefficients), x[:3], u)
    for bad in (np.array([0, 5]), np.array([-1, 0]), np.array([0.5, 1.0])):
        with pytest.raises(CmmsError, match="points must be whole numbers in"):
            circuits.torque_ratios(*problem.lpp_circuits(coefficients), x[:2], u[:2], bad)
    with pytest.raises(CmmsError, match="x must be 3 numbers"):
        circuits.torque_ratios(*problem.lpp_circuits(coefficients), x[:2], u[:2], np.array([0, 4, 4]))


def _existence_as_the_lp_finds(problem, seed, x_max, u_max):
    """problem.wrenches_exist at 60 random motions against the LP's verdicts, which it returns."""
    rng = np.random.default_rng(seed)
    s = rng.uniform(0.0, 1.0, 60)
    coefficients = problem.dynamics.evaluate_many(s)
    sdot, u = np.sqrt(rng.uniform(0.0, x_max, s.size)), rng.uniform(-u_max, u_max, s.size)
    program = problem.torque_ratio_program()
    found = np.array([program.ratio(coefficients[k], sdot[k] ** 2, u[k]) is not None for k in range(s.size)])
    np.testing.assert_array_equal(problem.wrenches_exist(s, sdot, u), found)
    for bad in (dict(sdot=sdot[:3]), dict(u=np.full(s.size, np.nan))):
        with pytest.raises(CmmsError, match=next(iter(bad))):
            problem.wrenches_exist(s, **{"sdot": sdot, "u": u, **bad})
    return found


@pytest.mark.parametrize("turning", [True, False])
def test_wrenches_exist_as_the_lp_finds(turning):
    """On a turning path the internal-force limits of 5.2 (|f_n|, |m_b| <= 10 per arm) cannot
    always supply P: the closed form and the LP agree on where (and on the straight path of 5.2,
    where the wrench directions do not turn, that they always can)."""
    problem = CmmsProblem(paper_scenario("5.2"), path=TurningArc() if turning else None)
    found = _existence_as_the_lp_finds(problem, 5, 400.0, 800.0)
    assert 0 < found.sum() < found.size if turning else found.all()


def test_wrenches_exist_at_thousands_of_samples_as_in_one_pass():
    """More samples than a pass takes (bounds._CHUNK): the verdicts of the whole, in one pass."""
    problem = CmmsProblem(paper_scenario("5.2"), path=TurningArc())
    rng = np.random.default_rng(9)
    s = np.sort(rng.uniform(0.0, 1.0, 2 * bounds._CHUNK + 17))
    sdot, u = np.sqrt(rng.uniform(0.0, 400.0, s.size)), rng.uniform(-800.0, 800.0, s.size)
    whole = circuits.wrenches_exist(problem._internal_circuits, problem.dynamics.path_wrenches(s, sdot, u))
    found = problem.wrenches_exist(s, sdot, u)
    assert found.dtype == bool and 0 < whole.sum() < whole.size
    np.testing.assert_array_equal(found, whole)
    assert problem.wrenches_exist(s[:0], sdot[:0], u[:0]).shape == (0,)


@pytest.mark.parametrize("arms", [1, 3])
def test_wrenches_exist_as_the_lp_finds_for_other_arm_counts(arms):
    """One arm (no internal wrench: the limits bound the wrench P itself) and three arms (circuits
    of three rows), with the path frame turning: the closed form and the LP agree."""
    limits = np.full((arms, 6), np.inf)
    limits[:, 1], limits[:, 5] = 15.0, 4.0  # |f_n| and |m_b| of each arm
    three = three_planar_arms()
    system = dataclasses.replace(three, arms=three.arms[:arms], internal_force_limits=(-limits, limits),
                                 **({"internal_wrenches": None} if arms == 1 else {}))
    found = _existence_as_the_lp_finds(CmmsProblem(system, path=TurningArc()), 8, 100.0, 300.0)
    assert 0 < found.sum() < found.size


def test_polygons_equal_the_cuts_by_every_row():
    """polygons() cuts first by the rows that made the previous point's edges and passes over rows
    that cannot reach what is left: random rows (repeated ones, NaN, infinite coefficients, rows
    that empty the set) give the polygons of cutting by every row in turn."""
    rng = np.random.default_rng(11)
    planes = rng.normal(size=(40, 30, 3))
    planes[:, :, 2] = np.abs(planes[:, :, 2]) + 0.1  # most rows hold at the origin
    planes[5:, :10] = planes[:-5, :10]  # rows that made a neighbour's edges, again
    planes[7, 3], planes[9, 4, 0], planes[12, 2, 2] = np.nan, np.inf, -5.0
    planes[20, 6] = (0.0, 0.0, -1.0)  # an empty set
    lines, verts, counts = polygons.polygons(planes, 50.0)
    for i in range(planes.shape[0]):
        one = polygons.polygons(planes[i:i + 1], 50.0)  # a single point: every row in turn
        assert counts[i] == one[2][0]
        np.testing.assert_array_equal(np.sort(verts[i, :counts[i]], axis=0), np.sort(one[1][0, :counts[i]], axis=0))
    # u <= 0 makes point 0's edge; at point 1 a row with an infinite coefficient meets its
    # bounding box's u = 0 (inf * 0): it is not passed over, and empties the set as a cut does
    infinite = np.array([[[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0], [np.inf, 0.0, 1.0]]])
    np.testing.assert_array_equal(polygons.polygons(infinite, 1.0)[2], [4, 0])


def test_rows_surely_inside_a_polygon_do_not_touch_it():
    """polygons() passes over a row where the vertex that its direction picks (by the edges'
    normals, sorted) holds it by a margin: never a row that touches the polygon. Rows of every
    direction well inside (which the shortcut must tell), a hair inside (where only the test of
    every vertex can), through the polygon's support or cutting it, and non-finite ones."""
    rng = np.random.default_rng(12)
    planes = rng.normal(size=(30, 12, 3))
    planes[:, :, 2] = np.abs(planes[:, :, 2]) + 0.1
    lines, verts, counts = polygons.polygons(planes, 50.0)
    told = 0
    for i in np.flatnonzero(counts >= 3):
        n, vertices = counts[i], np.ascontiguousarray(verts[i, :counts[i]])
        angles = np.empty(n)
        first = polygons._normal_order(np.ascontiguousarray(lines[i, :n]), n, angles)
        assert first >= 0 and np.all(np.diff(angles[:n]) > 0)
        directions = rng.normal(size=(200, 2))
        support = (directions @ vertices.T).max(axis=1)
        scale = np.abs(directions) @ np.abs(vertices).max(axis=0) + np.abs(support)
        gaps = (1e-6, 4e-12, 1e-12, 0.0, -1e-13, -1e-3)
        rows = [np.column_stack([directions, support + gap * scale]) for gap in gaps]
        rows.append([[np.nan, 1.0, 1.0], [np.inf, 0.0, 1.0], [1.0, 0.0, np.inf], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0]])
        rows = np.ascontiguousarray(np.concatenate(rows))
        u_most, x_most = np.abs(vertices).max(axis=0)
        for j in range(rows.shape[0]):
            inside = polygons._surely_inside(rows, j, vertices, n, angles, first, u_most, x_most)
            assert not (inside and polygons._touches(rows, j, vertices, n)), (i, j, rows[j])
            told += inside
        assert all(polygons._surely_inside(rows, j, vertices, n, angles, first, u_most, x_most) for j in range(200))
    assert told > 0


def test_internal_bounds_all_infinite_bound_nothing():
    """Internal-force bounds given but all infinite: the problem holds nothing more (case 5.2's
    with them plans as 5.1, which has none) and every motion has wrenches."""
    unbounded = (np.full(6, -np.inf), np.full(6, np.inf))
    problem = CmmsProblem(paper_scenario("5.2"), internal_force_bounds=unbounded)
    assert problem.wrenches_exist(np.linspace(0.0, 1.0, 5), np.full(5, np.sqrt(1e3)), np.full(5, -1e3)).all()
    expected = plan(paper_scenario("5.1"), "lpp").traversal_time
    assert plan(problem.system, "lpp", problem=problem).traversal_time == expected


def test_circuits_are_incomplete_where_a_point_has_less_rank():
    """Three arms' internal-force rows alone (no torque limits) on a turning path: as many rows as
    the rank of their span over all points, so no circuits, but each point's own rank is lower;
    the circuits must not claim to be complete there (the LP answers)."""
    limits = np.full((3, 6), np.inf)
    limits[:, 1], limits[:, 5] = 15.0, 4.0
    system = three_planar_arms(internal_force_limits=(-limits, limits), effort_limits=[[np.inf] * 3] * 3)
    problem = CmmsProblem(system, path=TurningArc())
    rows = problem.lpp_rows(problem.dynamics.evaluate_many(np.linspace(0.0, 1.0, 11)))
    found = circuits.circuits(rows)
    assert found.support.shape[0] == 0 and rows.G.shape[1] == rows.G.shape[2]
    assert not found.complete.any()


def _feasible_by_lp(rows, k, u, x):
    """Whether some z satisfies point k's slab rows at (u, x): an LP, for the Farkas cross-check."""
    prog = MathematicalProgram()
    z = prog.NewContinuousVariables(rows.G.shape[2])
    value = rows.offset[k] + rows.u_coef[k] * u + rows.x_coef[k] * x
    prog.AddLinearConstraint(rows.G[k], rows.lower - value, rows.upper - value, z)
    return ClpSolver().Solve(prog).is_success()


def test_half_planes_are_the_projection_of_random_slabs():
    """Farkas' lemma on random slab systems: a point satisfies every circuit's half-planes
    exactly where the LP finds wrench coordinates z (away from the boundary)."""
    rng = np.random.default_rng(11)
    m, count, rank = 4, 7, 3
    upper = rng.uniform(0.5, 2.0, count)
    lower = np.concatenate([-upper[:4], -rng.uniform(0.5, 2.0, 3)])  # torque rows are symmetric
    rows = circuits.SlabRows(rng.normal(size=(m, count)), rng.normal(size=(m, count)),
                             rng.normal(size=(m, count)), rng.normal(size=(m, count, rank)),
                             lower, upper, np.array([0, 1, 2, 3, -1, -1, -1]))
    found = circuits.circuits(rows)
    assert found.complete.all()
    G_S = rows.G[:, found.support]  # (m, C, r + 1, r)
    weights = found.weights(np.arange(m)[:, None], np.arange(found.support.shape[0]))
    np.testing.assert_allclose(np.einsum("mck,mckr->mcr", weights, G_S), 0.0, atol=1e-12)
    for name in ("offset", "u_coef", "x_coef"):  # the weights the sums were made with
        members = getattr(rows, name)[np.arange(m)[:, None, None], found.support]
        np.testing.assert_allclose(np.einsum("mck,mck->mc", weights, members), getattr(found, name), rtol=1e-12)
    planes = circuits.half_planes(rows, found)
    agreed = 0
    for k in range(m):
        for u, x in rng.uniform(-3.0, 3.0, (60, 2)):
            slack = planes[k, :, 2] - planes[k, :, 0] * u - planes[k, :, 1] * x
            if np.min(np.abs(slack)) < 1e-6:
                continue
            assert (slack.min() > 0) == _feasible_by_lp(rows, k, u, x), (k, u, x)
            agreed += 1
    assert agreed > 150


def test_a_rank_drop_marks_the_circuits_incomplete():
    G = np.zeros((2, 4, 2))
    G[0] = [[1.0, 0.0], [0.0, 1.0], [1.0, 1.0], [1.0, -1.0]]
    G[1] = [[1.0, 0.0], [2.0, 0.0], [3.0, 0.0], [-1.0, 0.0]]  # rank 1 at the second point
    rows = circuits.SlabRows(np.zeros((2, 4)), np.ones((2, 4)), np.ones((2, 4)), G, -np.ones(4), np.ones(4),
                             np.arange(4))
    np.testing.assert_array_equal(circuits.circuits(rows).complete, [True, False])


def test_an_empty_stage_has_no_speeds_to_reach_from():
    """A stage whose polygon is empty (count 0) answers "none", not numpy's error on no vertices."""
    lines, vertices = np.zeros((6, 3)), np.zeros((6, 2))
    assert not polygons.x_extent(lines, vertices, 0, 0.1, 0.0, 1.0)[0]
    assert not polygons.reaching_interval(lines, vertices, 0, 0.1, 0.5, 0.0, 1.0)[0]
