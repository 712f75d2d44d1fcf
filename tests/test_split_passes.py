"""The compiled passes and switching curves over split stages (cmms_drake.split_passes,
cmms_drake.switching_kernels) against the same steps over each SplitStage: the compiled searches
start from the last search's curves (old_kernels.hinted), so they agree to rounding."""

import numpy as np
import pytest

from cmms_drake import CmmsProblem, old, old_kernels, paper_scenario, split_passes, three_planar_arms
from cmms_drake.kinematic_limits import kinematic_rows
from cmms_drake.old import TWO_ARMS, fixed_shares
from cmms_drake.errors import CmmsError, InfeasibleError
from cmms_drake.planning import build_stages
from cmms_drake.reachability import reachability
from cmms_drake.stages import SplitStage, SplitStages
from cmms_drake.switching import switching_integration

SYSTEMS = {
    "5.1": {},
    "5.3": dict(case="5.3"),
    "5.1 joint limits": dict(velocity_limits=np.full((2, 3), 2.5), acceleration_limits=np.full((2, 3), 40.0)),
}


@pytest.fixture(scope="module", params=sorted(SYSTEMS))
def problem(request):
    overrides = dict(SYSTEMS[request.param])
    return CmmsProblem(paper_scenario(overrides.pop("case", "5.1"), **overrides))


def assert_close(fast, slow, what):
    """The compiled passes' values equal the stage by stage ones to rounding (1e-12 of max(1, |v|))."""
    fast, slow = np.asarray(fast, dtype=float), np.asarray(slow, dtype=float)
    np.testing.assert_array_equal(np.isnan(fast), np.isnan(slow), err_msg=what)
    both = ~np.isnan(fast)
    np.testing.assert_allclose(fast[both], slow[both], rtol=0.0,
                               atol=1e-12 * max(1.0, np.abs(slow[both]).max(initial=0.0)), err_msg=what)


def _outcome(stages, grid, x_start, x_end):
    try:
        return reachability(stages, grid, x_start, x_end)
    except InfeasibleError as error:
        return str(error)


@pytest.mark.parametrize("method, alpha", [("old", None), ("fixed", 0.3)])
@pytest.mark.parametrize("discretization", ["interpolation", "collocation"])
def test_compiled_passes_equal_the_passes_over_each_stage(problem, method, alpha, discretization):
    grid = np.linspace(0.0, 1.0, 41)
    stages = build_stages(problem, method, grid, discretization, alpha)
    assert isinstance(stages, SplitStages) and all(isinstance(stage, SplitStage) for stage in stages)
    planned = 0
    for x_start, x_end in ((0.0, 0.0), (0.5, 0.0), (0.2, 0.3), (0.0, 1e6)):
        fast, slow = _outcome(stages, grid, x_start, x_end), _outcome(list(stages), grid, x_start, x_end)
        if isinstance(slow, str):
            assert fast == slow
            continue
        for field in ("x", "u", "controllable", "alpha"):
            assert_close(getattr(fast, field), getattr(slow, field), field)
        planned += 1
    assert planned >= 2


def _switched(stages, grid, x_start, x_end):
    try:
        profile, switches, steps = switching_integration(stages, grid, x_start, x_end)
    except CmmsError as error:
        return str(error)
    return profile.x, profile.u, profile.alpha, switches, steps


@pytest.mark.parametrize("method, alpha", [("old", None), ("fixed", 0.3)])
@pytest.mark.parametrize("N", [20, 61, 200])
def test_compiled_switching_curves_equal_the_steps_over_each_stage(problem, method, alpha, N):
    """The switching integrator's curves and splits in SplitStages' compiled code against its
    Python steps over the same stages one at a time: the same steps and failures, the profiles,
    splits and switching points to rounding."""
    grid = np.linspace(0.0, 1.0, N)
    stages = build_stages(problem, method, grid, "collocation", alpha)
    outcomes = [[_switched(staged, grid, x_start, x_end) for staged in (stages, list(stages))]
                for x_start, x_end in ((0.0, 0.0), (0.5, 0.0), (0.2, 0.3), (0.0, 50.0))]
    for fast, slow in outcomes:
        if isinstance(slow, str):
            assert fast == slow
            continue
        assert fast[-1] == slow[-1]
        for what, one, other in zip(("x", "u", "alpha", "switching points"), fast, slow):
            assert_close(one, other, what)
    assert sum(not isinstance(fast, str) for fast, _ in outcomes) >= 2


def test_stages_of_fewer_rows_are_padded_with_rows_that_hold_everywhere(problem):
    """The last gridpoint has half the rows of an interpolation stage: its padded rows change
    none of its answers."""
    grid = np.linspace(0.0, 1.0, 11)
    stages = build_stages(problem, "old", grid, "interpolation")
    last = stages[len(stages) - 1]
    assert len(last.rows.a0) < stages.rows.shape[2]
    padded = SplitStage(type(last.rows)(*stages.rows[-1]), 0.0, last.alpha_range)
    for x in np.linspace(0.0, 1.2 * last.max_x(), 7):
        assert padded.u_bounds(x) == last.u_bounds(x)
    assert padded.max_x() == last.max_x()


def test_a_speed_refused_without_the_full_test_is_infeasible(problem):
    """_surely_infeasible (a warm-started search of sddot alone) refuses a speed only where the
    full feasibility test finds nothing: just above and below each controllable set, where the
    backward pass asks, and at speeds and next sets around them; and it answers most of the
    tests just above the sets (what it is for)."""
    grid = np.linspace(0.0, 1.0, 61)
    stages = build_stages(problem, "old", grid)
    K, _ = stages.backward_pass(0.0)
    rng = np.random.default_rng(5)
    work = old_kernels.workspace(stages.rows.shape[2] + 1)
    refused = above = 0
    for i in range(len(grid) - 2, -1, -1):
        rows, delta = stages.rows[i], stages.deltas[i]
        low, high = K[i]
        tests = [(high + 1e-9 * max(1.0, high), K[i + 1]), (max(0.0, low - 1e-9 * max(1.0, low)), K[i + 1])]
        tests += [(x, K[i + 1]) for x in high * rng.uniform(0.5, 1.5, 3)]
        tests += [(x, np.sort(K[i + 1] * rng.uniform(0.8, 1.2, 2))) for x in high * rng.uniform(0.9, 1.1, 2)]
        for k, (x, (low_next, high_next)) in enumerate(tests):
            feasible = split_passes._feasible(rows, delta, x, low_next, high_next, *stages.alpha_range, work)
            sure = split_passes._surely_infeasible(rows, delta, x, low_next, high_next, *stages.alpha_range, work,
                                                   split_passes._ABOVE if k == 0 else split_passes._BELOW)
            assert not (sure and feasible), (i, k, x)
            if k == 0 and not feasible:
                above, refused = above + 1, refused + sure
    assert above >= 30 and refused >= 0.8 * above, (refused, above)


@pytest.mark.parametrize("interpolation", [True, False])
@pytest.mark.parametrize("system", ["5.1 joint limits", "three arms"])
def test_stage_arrays_are_the_stage_rows_stacked_and_sheared(system, interpolation):
    """stage_arrays (one compiled pass) gives, bit for bit, old.stage_rows with the joints' rows
    stacked after them, each stage holding the next gridpoint's rows sheared (interpolation),
    the last padded with free rows: OLD's share line of two arms and a fixed split of three;
    shapes that do not fit the coefficients get the package's error."""
    if system == "three arms":
        problem = CmmsProblem(three_planar_arms())
        line = fixed_shares(problem.shares((0.2, 0.3, 0.5)))
    else:
        problem = CmmsProblem(paper_scenario("5.1", **SYSTEMS[system]))
        line = TWO_ARMS
    grid = np.linspace(0.0, 1.0, 12)
    deltas = np.append(np.diff(grid), 0.0)
    c = problem.dynamics.evaluate_many(grid)
    rows = problem.split_rows(c, line)  # (numpy: old.stage_rows, the joints' rows stacked)
    kinematic = kinematic_rows(c, problem.kinematic_limits) if problem.kinematic_limits.bounded else None
    stages, own = split_passes.stage_arrays(c, problem.internal_wrench, problem.torque_limits, line, deltas,
                                            interpolation, kinematic)
    np.testing.assert_array_equal(own, np.stack(rows, axis=1))
    staged = rows
    if interpolation:
        staged = old.stacked(old.StageRows(*(part[:-1] for part in rows)),
                             old.sheared(old.StageRows(*(part[1:] for part in rows)), deltas[:-1, None]))
    np.testing.assert_array_equal(stages[:-1], np.stack([part[:11] for part in staged], axis=1))
    width = own.shape[2]
    np.testing.assert_array_equal(stages[-1, :, :width], own[-1])
    free = stages[-1, :, width:]
    assert np.all(free[:6] == 0.0) and np.all(free[6] == -np.inf) and np.all(free[7] == np.inf)
    assert stages.shape[2] == (2 * width if interpolation else width)
    arguments = dict(internal_wrenches=problem.internal_wrench, torque_limits=problem.torque_limits, shares=line,
                     deltas=deltas, interpolation=interpolation, extra=kinematic)
    for name, bad, message in (("internal_wrenches", np.zeros((1, 6)), "internal_wrenches must have shape"),
                               ("torque_limits", problem.torque_limits[:-1], "torque_limits must have shape"),
                               ("deltas", deltas[:-1], r"deltas must have shape \(12,\)"),
                               ("shares", TWO_ARMS._replace(base=np.zeros(5)), "shares.base must have shape"),
                               ("extra", old.StageRows(*([np.zeros((11, 2))] * 8)), "extra must be a StageRows")):
        with pytest.raises(CmmsError, match=message):
            split_passes.stage_arrays(c, **{**arguments, name: bad})
