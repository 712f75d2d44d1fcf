"""Fixed load splits alpha = 0 and 1 against Drake's own Toppra on the welded plant."""

import numpy as np
import pytest

from cmms_drake import CmmsError
from cmms_drake.drake_toppra import DrakeToppraBaseline
from cmms_drake.planning import plan
from conftest import problem_for


@pytest.mark.parametrize("case", ["5.1", "5.3"])
@pytest.mark.parametrize("alpha", [0, 1])
@pytest.mark.parametrize("discretization", ["interpolation", "collocation"])
def test_fixed_split_matches_drake_toppra(case, alpha, discretization):
    problem = problem_for(case)
    grid = np.linspace(0.0, 1.0, 101)
    drake = DrakeToppraBaseline(problem.scenario, alpha, problem).solve(grid, discretization)
    ours = plan(problem.scenario, "fixed", alpha=alpha, gridpoints=grid, discretization=discretization,
                problem=problem)
    # The issue asks for 0.5%; the two agree far closer (same discretization, same gridpoints).
    assert ours.traversal_time == pytest.approx(drake.traversal_time, rel=1e-4)
    # And the speed profiles agree at the gridpoints.
    times = np.interp(grid, [drake.s_trajectory.value(t)[0, 0] for t in np.linspace(0, drake.traversal_time, 2001)],
                      np.linspace(0, drake.traversal_time, 2001))
    np.testing.assert_allclose(ours.times, times, atol=2e-3 * drake.traversal_time)


def test_baseline_needs_a_single_carrier():
    with pytest.raises(CmmsError, match="alpha = 0 or 1"):
        DrakeToppraBaseline(problem_for("5.1").scenario, 0.5)
