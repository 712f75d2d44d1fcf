"""plan(): reachability against switching-point integration, plan checks, options and errors."""

import re

import numpy as np
import pytest
from pydrake.trajectories import PiecewisePolynomial

from cmms_drake import CmmsError, InfeasibleError, paper_scenario
from cmms_drake.errors import check_count
from cmms_drake.planning import _bent_stages, _peak_samples, build_stages, plan
from cmms_drake.trajectories import TORQUE_RESOLUTION
from cmms_drake.verification import check_plan
from conftest import plan_for, problem_for
from paths import Line

CASES = ["5.1", "5.2", "5.3"]
#: Recomputed torques may pass the limits by this much (relative): interpolation holds the
#: constraints at both ends of each stage, so only the inside of a stage can pass them.
INTERPOLATION_TOLERANCE = 1e-3
#: Collocation (and the switching integrator) hold them at gridpoints only: O(1/N) between.
COLLOCATION_TOLERANCE = 0.02


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("method", ["lpp", "old"])
def test_switching_agrees_with_reachability(case, method):
    reach = plan_for(case, method, "reachability", 201)
    switch = plan_for(case, method, "switching", 201)
    assert switch.traversal_time == pytest.approx(reach.traversal_time, rel=5e-3)
    assert len(switch.switching_points) == 1
    assert switch.switching_points[0] == pytest.approx(reach.switching_points[0], abs=0.02)
    assert switch.steps > 200  # forward and backward steps meet once, plus a few to cross


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("method, options", [("lpp", {}), ("old", {}), ("fixed", {"alpha": 0.5})])
def test_plans_hold_their_limits_by_inverse_dynamics(case, method, options):
    plan_ = plan_for(case, method, **options)
    check = check_plan(plan_)
    assert check.torque_ratio <= 1 + INTERPOLATION_TOLERANCE, check.worst_joint
    assert check.wrench_error < 1e-9
    switched = check_plan(plan_for(case, method, "switching", **options))
    assert switched.torque_ratio <= 1 + COLLOCATION_TOLERANCE
    # The plan uses the torques it may: some joint works at its limit.
    assert check.torque_ratio > 0.99


def test_internal_force_limits_hold_along_the_lpp_plan():
    plan_ = plan_for("5.2", "lpp")
    problem = plan_.problem
    normal, moment = plan_.scenario.internal_force_limits
    for t in np.linspace(0, plan_.traversal_time, 57):
        s = float(np.clip(plan_.s_trajectory.value(t)[0, 0], 0, 1))
        frame = problem.dynamics.evaluate(s).path_frame
        F = plan_.wrenches.value(t).reshape(2, 6)
        for arm in range(2):
            resolved = frame @ F[arm]
            assert abs(resolved[1]) <= normal * (1 + 1e-6) and abs(resolved[5]) <= moment * (1 + 1e-6)


@pytest.mark.parametrize("case", CASES)
def test_lpp_torques_are_continuous_within_each_stage(case):
    """The least internal wrench is unique and continuous where sddot is (an LP's vertex
    jumps between samples: in 5.2 joint 3 went between +-10 N m): neighbouring samples of a
    stage are at most TORQUE_RESOLUTION of a limit apart. The plan halves them up to 8 times
    where they are further apart, which resolves a steep turn but not a jump."""
    result = plan_for(case, "lpp")
    _, torques, stage = result.torque_samples
    inside = stage[1:] == stage[:-1]
    steps = np.abs(np.diff(torques / result.problem.torque_limits, axis=0))[inside]
    assert steps.max() <= TORQUE_RESOLUTION  # (J_i^T is one-to-one here: the wrenches too)


def test_a_scenario_is_prepared_once():
    """plan() reuses the problem it prepared for an equal scenario (immutable), not for a given path."""
    first = plan(paper_scenario("5.3", object_mass=1.9), "old", num_gridpoints=20)
    again = plan(paper_scenario("5.3", object_mass=1.9), "lpp", num_gridpoints=20)
    assert again.problem is first.problem
    other = plan(first.scenario, "lpp", num_gridpoints=20, path=Line([0.35, 1.0], [0.6, 1.2]))
    assert other.problem is not first.problem
    assert plan(paper_scenario("5.3", object_mass=2.1), "lpp", num_gridpoints=20).problem is not first.problem


def test_plan_fields_and_trajectories():
    plan_ = plan_for("5.1", "old")
    N = plan_.gridpoints.size
    assert N == 100 and plan_.sdot.shape == (N,) and plan_.sddot.shape == (N - 1,)
    assert plan_.alpha.shape == (N - 1,) and np.all((plan_.alpha >= 0) & (plan_.alpha <= 1))
    assert plan_.sdot[0] == 0 and plan_.sdot[-1] == 0
    assert plan_.compute_time > 0 and plan_.steps == N - 1
    T = plan_.traversal_time
    for trajectory, rows in ((plan_.s_trajectory, 1), (plan_.positions, 6), (plan_.velocities, 6),
                             (plan_.torques, 6), (plan_.wrenches, 12)):
        assert isinstance(trajectory, PiecewisePolynomial)
        assert trajectory.rows() == rows
        assert trajectory.start_time() == 0 and trajectory.end_time() == pytest.approx(T)
    assert plan_.s_trajectory.value(T)[0, 0] == pytest.approx(1.0)
    # Positions follow the joint path of s(t); velocities are q'(s) sdot.
    joint_path = plan_.problem.dynamics.joint_path
    for t in np.linspace(0, T, 9):
        s = plan_.s_trajectory.value(t)[0, 0]
        sdot = plan_.s_trajectory.EvalDerivative(t, 1)[0, 0]
        point = joint_path.evaluate(np.clip(s, 0, 1))
        np.testing.assert_allclose(plan_.positions.value(t).ravel(), point.q.ravel(), atol=1e-6)
        np.testing.assert_allclose(plan_.velocities.value(t).ravel(), point.dq.ravel() * sdot, atol=1e-3)


def test_user_gridpoints_and_end_speeds():
    problem = problem_for("5.1")
    grid = np.concatenate([np.linspace(0, 0.5, 30), np.linspace(0.52, 1, 40)])
    plan_ = plan(problem.scenario, "old", gridpoints=grid, sdot_start=1.0, sdot_end=0.5, problem=problem)
    np.testing.assert_array_equal(plan_.gridpoints, grid)
    assert plan_.sdot[0] == pytest.approx(1.0) and plan_.sdot[-1] == pytest.approx(0.5)
    assert check_plan(plan_).torque_ratio <= 1 + INTERPOLATION_TOLERANCE
    faster = plan(problem.scenario, "old", gridpoints=grid, problem=problem)
    assert plan_.traversal_time < faster.traversal_time


def test_too_fast_start_is_infeasible():
    problem = problem_for("5.1")
    with pytest.raises(InfeasibleError, match=r"start speed .* at s = 0 is outside the controllable set"):
        plan(problem.scenario, "lpp", num_gridpoints=30, sdot_start=50.0, problem=problem)


def test_weak_arms_are_infeasible_at_the_first_such_s():
    # With joint 1 of both arms at 45 Nm, OLD (no internal forces) cannot hold the bar at rest
    # beyond some s; LPP can, by letting the arms push against each other.
    limits = ((45.0, 80.0, 50.0), (45.0, 80.0, 50.0))
    problem = problem_for("5.1", torque_limits=limits)
    grid = np.linspace(0, 1, 41)
    with pytest.raises(InfeasibleError, match=r"the path is infeasible at s = 0\.\d+") as info:
        plan(problem.scenario, "old", gridpoints=grid, problem=problem)
    held = []
    for s in grid:
        try:
            problem.acceleration_bounds(s, 0.0, "old")
            held.append(True)
        except InfeasibleError:
            held.append(False)
    first = grid[held.index(False)]
    assert 0.1 < first < 0.9 and all(held[:held.index(False)])
    assert info.value.s == pytest.approx(first)
    lpp = plan(problem.scenario, "lpp", num_gridpoints=41, problem=problem)
    assert check_plan(lpp).torque_ratio <= 1 + INTERPOLATION_TOLERANCE


@pytest.mark.parametrize("kwargs, message", [
    ({"method": "simplex"}, "unknown method"),
    ({"integrator": "euler"}, "unknown integrator"),
    ({"num_gridpoints": 1}, "num_gridpoints must be an integer >= 2"),
    ({"num_gridpoints": 10.5}, "num_gridpoints must be an integer"),
    ({"gridpoints": [0, 0.5, 0.4, 1]}, r"increase strictly: s = 0.5 is followed by 0.4"),
    ({"gridpoints": [0.1, 1]}, "run from s = 0 to s = 1"),
    ({"gridpoints": [0, float("nan"), 1]}, "finite"),
    ({"method": "fixed"}, "needs alpha"),
    ({"method": "old", "alpha": 0.3}, "chooses alpha itself"),
    ({"integrator": "switching", "discretization": "interpolation"}, "for reachability"),
    ({"discretization": "zoh"}, "unknown discretization"),
    ({"sdot_start": -1.0}, "sdot must be finite and >= 0"),
    ({"speed": 1.0}, "unknown plan option"),
    ({"num_gridpoints": 2}, "use at least 3 gridpoints"),
    ({"torque_tolerance": -0.1}, "torque_tolerance must be a finite number >= 0"),
    ({"torque_tolerance": "1%"}, "torque_tolerance must be"),
    ({"max_refinements": 1.5}, "max_refinements must be a whole number >= 0"),
])
def test_bad_plan_input(kwargs, message):
    scenario = problem_for("5.1").scenario
    arguments = {"method": "old", **kwargs}
    with pytest.raises(CmmsError, match=message):
        plan(scenario, problem=problem_for("5.1"), **arguments)


def test_counts_are_whole_numbers_not_bools():
    assert check_count(np.int64(3), 2, "n") == 3 and isinstance(check_count(np.int64(3), 2, "n"), int)
    for bad in (True, 1, 2.0, "3", None):
        with pytest.raises(CmmsError, match=f"^n must be >= 2, got {re.escape(repr(bad))}$"):
            check_count(bad, 2, "n must be >= 2")


def test_check_plan_needs_a_sample_count():
    with pytest.raises(CmmsError, match="resolution must be"):
        check_plan(plan_for("5.1", "old"), resolution=0)


def test_path_parameter_follows_s_and_holds_the_ends():
    plan_ = plan_for("5.1", "old")
    T = plan_.traversal_time
    times = np.linspace(0, T, 7)
    np.testing.assert_allclose(plan_.path_parameter(times), [plan_.s_trajectory.value(t)[0, 0] for t in times],
                               atol=1e-12)
    np.testing.assert_allclose(plan_.path_parameter([-1.0, T + 1.0]), [0.0, 1.0], atol=1e-12)
    with pytest.raises(CmmsError, match="times must be finite"):
        plan_.path_parameter([0.1, float("nan")])


def test_limit_ratios_along_the_path_sample_the_middles_in_s():
    result = plan_for("5.1", "old")
    s, path_ratios, _, stage = result.limit_ratios([0.0, 0.5, 1.0], along="path")
    np.testing.assert_allclose(s.reshape(-1, 3)[:, 1], result.gridpoints[:-1] + 0.5 * np.diff(result.gridpoints),
                               rtol=0.0, atol=1e-15)
    _, time_ratios, _, _ = result.limit_ratios([0.0, 1.0])  # the stages' ends, either way
    np.testing.assert_allclose(path_ratios.reshape(-1, 3, 3)[:, [0, 2]].reshape(-1, 3), time_ratios, rtol=1e-12)
    with pytest.raises(CmmsError, match="along must be 'time' or 'path'"):
        result.limit_ratios([0.5], along="s")


def test_limit_ratios_without_torques_give_the_same_joint_speeds_and_accelerations():
    limits = dict(velocity_limits=np.full((2, 3), 2.0), acceleration_limits=np.full((2, 3), 30.0))
    result = plan(paper_scenario("5.1", **limits), "lpp", num_gridpoints=30)
    _, both, _, _ = result.limit_ratios([0.0, 0.5, 1.0], along="path")
    s, kinematic, joints, _ = result.limit_ratios([0.0, 0.5, 1.0], along="path", torques=False)
    assert np.all(kinematic[:, 0] == 0.0) and both[:, 0].max() > 0.9
    np.testing.assert_array_equal(kinematic[:, 1:], both[:, 1:])
    assert kinematic[:, 1:].max() > 0.9  # (the limits bind somewhere)
    with pytest.raises(CmmsError, match="torques must be True or False"):
        result.limit_ratios([0.5], torques="no")


@pytest.mark.parametrize("fractions, stages, message", [
    ([1.5], None, r"fractions must be a 1-D array of numbers in \[0, 1\]"),
    ([float("nan")], None, "fractions must be finite"),
    ([[0.5]], None, "fractions must be a 1-D array"),
    ("a", None, "fractions must be numbers"),
    ([0.5], [-1], r"stages must be a 1-D array of stage indices in \[0, \d+\)"),
    ([0.5], [10 ** 6], "stages must be"),
    ([0.5], [True], "stages must be"),
    ([0.5], [0.5], "stages must be"),
])
def test_limit_ratios_refuse_bad_samples_with_the_package_error(fractions, stages, message):
    with pytest.raises(CmmsError, match=message):
        plan_for("5.1", "old").limit_ratios(fractions, stages)


def test_limit_ratios_of_no_samples_are_empty():
    result = plan_for("5.1", "old")
    for fractions, stages in (([0.5], []), ([], None)):
        s, ratios, joints, stage = result.limit_ratios(fractions, stages)
        assert s.shape == stage.shape == (0,) and ratios.shape == joints.shape == (0, 3)
    np.testing.assert_array_equal(result.limit_ratios(0.5)[1], result.limit_ratios([0.5])[1])


@pytest.mark.parametrize("case, method", [("5.2", "lpp"), ("5.1", "old")])
def test_samples_at_gridpoints_read_the_stages_coefficients(case, method):
    """Within plan() (the dynamics remembering the stages' gridpoint coefficients, LPP's
    circuits made there), the checked samples at gridpoints read those, the others their own
    points': the same ratios and joints, bit for bit, as a plan's samples read afterwards."""
    problem = problem_for(case)
    grid = np.linspace(0.0, 1.0, 25)
    result = plan(problem.scenario, method, "switching", gridpoints=grid, problem=problem)
    afterwards = result.limit_ratios([0.0, 0.5, 1.0], along="path")
    with problem.lock, problem.dynamics.remembered():
        assert problem.dynamics.remembered_series(grid) is None
        build_stages(problem, method, grid, "collocation")
        series = problem.dynamics.remembered_series(grid)
        assert series is not None and series.made((problem, "lpp circuits")) == (method == "lpp")
        within = result.limit_ratios([0.0, 0.5, 1.0], along="path")
    for a, b in zip(within, afterwards):
        np.testing.assert_array_equal(a, b)
    assert problem.dynamics.remembered_series(grid) is None
    with pytest.raises(CmmsError, match=r"path parameters s must lie in \[0, 1\]"):
        problem.dynamics.remembered_series([0.5, 2.0])


def test_a_switching_plan_is_checked_at_every_stage_middle():
    """The switching integrator's stages are checked at both ends and the middle, the middle
    raised to the parabola's top, all of them at once: its torque ratio is the largest of those
    (beside the denser samples of stages that bend)."""
    for num_gridpoints in (30, 100):
        result = plan_for("5.1", "old", "switching", num_gridpoints=num_gridpoints)
        with result.problem.lock, result.problem.dynamics.remembered():
            peaked = _peak_samples(result, np.arange(result.sddot.size), 2, "path")[1][:, 0].max()
            bent = _bent_stages(result).size
        _, middles, _, _ = result.limit_ratios([0.5], along="path")
        assert peaked >= middles[:, 0].max()
        assert result.torque_ratio >= peaked and (bent or result.torque_ratio == peaked)
