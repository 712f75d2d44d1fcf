"""The switching integrator on random-like problems the property test found hard: curves that
meet only after one of them reaches the MVC, and infeasibility it cannot prove alone."""

import numpy as np
import pytest

from cmms_drake import InfeasibleError, SwitchingError, switching
from cmms_drake.planning import build_stages, plan
from cmms_drake.switching import _Integrator, _check_junctions
from conftest import problem_for
from test_refinement import UNEVEN

#: The backward curve from the end reaches the MVC first; the forward curve crosses it earlier.
CROSSING = dict(torque_limits=((75.0, 65.0, 85.0), (45.0, 105.0, 77.0)), object_mass=1.3,
                path_start=(0.22, 0.86), path_end=(0.73, 1.5))
#: Arm 1 joint 1 too weak for the bar beyond s = 0.3.
WEAK = dict(torque_limits=((32.0, 130.0, 77.0), (184.0, 61.0, 76.0)), object_mass=1.6,
            path_start=(0.22, 1.15), path_end=(0.42, 1.63))


def both_integrators(overrides, method="old"):
    problem = problem_for("5.1", **overrides)
    return [plan(problem.scenario, method, integrator, num_gridpoints=40, problem=problem,
                 discretization="collocation", torque_tolerance=None)
            for integrator in ("switching", "reachability")]


@pytest.mark.parametrize("overrides", [UNEVEN, CROSSING], ids=["backward-on-mvc", "crossing"])
def test_switching_meets_reachability_when_one_curve_reaches_the_mvc_first(overrides):
    # Before, the first case joined the curves with a 200 1/s^2 jump (5x the torque limits) and
    # the second found no switching point.
    switch, reach = both_integrators(overrides)
    assert switch.traversal_time == pytest.approx(reach.traversal_time, rel=1e-2)
    assert np.all(np.abs(switch.sddot) < 2 * np.abs(reach.sddot).max())


def test_switching_reports_infeasibility_where_reachability_proves_it():
    problem = problem_for("5.1", **WEAK)
    with pytest.raises(InfeasibleError, match=r"at s = 0\.30769") as info:
        plan(problem.scenario, "old", "switching", num_gridpoints=40, problem=problem)
    assert info.value.s == pytest.approx(0.307692, abs=1e-5)


def test_a_junction_whose_acceleration_no_stage_admits_is_refused():
    reach = both_integrators(CROSSING)[1]
    grid = reach.gridpoints
    integrator = _Integrator(build_stages(reach.problem, "old", grid, "collocation"), grid)
    x = reach.sdot ** 2
    source = np.zeros(grid.size, dtype=int)
    source[20:] = 1  # a junction between gridpoints 19 and 20 ...
    _check_junctions(integrator, x, np.diff(x) / (2 * np.diff(grid)), source)  # ... that is admissible
    x[20] = 0.9 * integrator.mvc(20)  # ... and one that jumps up to near the MVC
    with pytest.raises(SwitchingError, match=r"curves do not meet between s = 0\.487"):
        _check_junctions(integrator, x, np.diff(x) / (2 * np.diff(grid)), source)


def test_the_lowest_curve_and_the_crossings():
    """_lowest takes each gridpoint's least x over the curves (the first of equal ones; -1 and inf
    where none reaches it, NaN never chosen); _crossings finds where the acceleration curve passes
    below-to-above the deceleration curve, linearly between gridpoints."""
    curves = [{0: 1.0, 1: 2.0, 2: 3.0}, {1: 2.0, 2: 1.5, 3: float("nan")}]
    profile, source = switching._lowest(curves, 4)
    np.testing.assert_array_equal(profile, [1.0, 2.0, 1.5, np.inf, np.inf])
    np.testing.assert_array_equal(source, [0, 0, 1, -1, -1])
    s = np.array([0.0, 0.5, 1.0])
    np.testing.assert_allclose(switching._crossings(np.array([1.0, 3.0, np.inf]), np.array([2.0, 2.0, 1.0]), s),
                               [0.25])
    assert switching._crossings(np.array([np.inf, 1.0, 1.0]), np.array([np.inf, 2.0, 2.0]), s).size == 0
