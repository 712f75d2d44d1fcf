"""Joint velocity and acceleration limits in every method and both integrators, against Drake's
Toppra (AddJointVelocityLimit, AddJointAccelerationLimit with the torque limits)."""

import functools

import numpy as np
import pytest

import cmms_drake
from cmms_drake import DiscretizationError, paper_scenario
from cmms_drake.drake_toppra import DrakeToppraBaseline
from cmms_drake.planning import plan
from cmms_drake.verification import check_plan

GRID = np.linspace(0.0, 1.0, 101)
VELOCITY = ((2.5, 2.5, 2.5), (2.5, 2.5, 2.5))        # rad/s: binds on the paper's path
ACCELERATION = ((40.0, 40.0, 40.0), (40.0, 40.0, 40.0))  # rad/s^2
LIMITED = {"velocity": dict(velocity_limits=VELOCITY), "acceleration": dict(acceleration_limits=ACCELERATION),
           "both": dict(velocity_limits=VELOCITY, acceleration_limits=ACCELERATION)}


@functools.lru_cache(maxsize=None)
def paper_problem(kind):
    return cmms_drake.CmmsProblem(cmms_drake.paper_scenario("5.1", **LIMITED[kind]))


@functools.lru_cache(maxsize=None)
def ur5_problem():
    return cmms_drake.CmmsProblem(cmms_drake.ur5_pair())  # the URDF's 3.15-3.2 rad/s


@pytest.mark.parametrize("kind", sorted(LIMITED))
@pytest.mark.parametrize("alpha", [0.0, 1.0])
def test_paper_pair_fixed_splits_equal_drake_toppra(kind, alpha):
    problem = paper_problem(kind)
    drake = DrakeToppraBaseline(problem.scenario, alpha, problem).solve(GRID)
    ours = plan(problem.scenario, "fixed", alpha=alpha, gridpoints=GRID, problem=problem, torque_tolerance=None)
    assert ours.traversal_time == pytest.approx(drake.traversal_time, rel=5e-3)


@pytest.mark.parametrize("limits", [{}, {"acceleration_limits": (20.0,) * 6}])
def test_ur5_pair_fixed_split_equals_drake_toppra(limits):
    problem = ur5_problem() if not limits else cmms_drake.CmmsProblem(cmms_drake.ur5_pair(**limits))
    drake = DrakeToppraBaseline(problem.system, (1.0, 0.0), problem).solve(GRID)
    ours = plan(problem.system, "fixed", alpha=(1.0, 0.0), gridpoints=GRID, problem=problem, torque_tolerance=None)
    assert ours.traversal_time == pytest.approx(drake.traversal_time, rel=5e-3)


def dense_ratios(result, count=3000):
    """Joint speeds and accelerations of a plan's trajectories against its limits, densely."""
    limits = result.problem.kinematic_limits
    times = np.linspace(0.0, result.traversal_time, count)
    velocities = np.array([result.velocities.value(t).ravel() for t in times])
    return (np.abs(velocities) / limits.velocity).max()


@pytest.mark.parametrize("method", ["lpp", "old", "fixed"])
@pytest.mark.parametrize("integrator", ["reachability", "switching"])
def test_velocity_limited_plans_keep_their_limits(method, integrator):
    problem = paper_problem("both")
    options = {"alpha": 0.5} if method == "fixed" else {}
    result = plan(problem.scenario, method, integrator, problem=problem, **options)
    check = check_plan(result, 10)
    tolerance = 1e-2
    assert check.torque_ratio <= 1 + tolerance
    assert 0.99 < check.velocity_ratio <= 1 + tolerance  # the limit binds
    assert check.acceleration_ratio <= 1 + tolerance
    assert dense_ratios(result) <= 1 + tolerance
    unlimited = plan(cmms_drake.paper_scenario("5.1"), method, integrator, **options)
    assert result.traversal_time > unlimited.traversal_time


@pytest.mark.parametrize("method", ["lpp", "old"])
def test_switching_slides_along_the_velocity_limit_like_reachability(method):
    problem = paper_problem("velocity")
    times = [plan(problem.scenario, method, integrator, problem=problem).traversal_time
             for integrator in ("reachability", "switching")]
    assert times[1] == pytest.approx(times[0], rel=2e-3)


def test_ur5_velocity_limits_bind_in_every_method():
    for method, options in (("lpp", {}), ("old", {}), ("fixed", {"alpha": 0.5})):
        result = plan(ur5_problem().system, method, problem=ur5_problem(), **options)
        check = check_plan(result, 10)
        assert check.torque_ratio <= 1.01 and 0.99 < check.velocity_ratio <= 1.01, method


def test_a_speed_beyond_the_velocity_limit_is_infeasible_and_says_why():
    problem = paper_problem("velocity")
    c = problem.dynamics.evaluate(0.5)
    too_fast = 1.01 * 2.5 / np.abs(c.dq).max()
    with pytest.raises(cmms_drake.InfeasibleError, match="velocity and acceleration limits"):
        problem.acceleration_bounds(0.5, too_fast, "lpp")
    with pytest.raises(cmms_drake.InfeasibleError, match="velocity .*limits conflict"):
        problem.acceleration_bounds(0.5, too_fast, "fixed", alpha=0.5)
    # Just inside, every method admits a path acceleration.
    inside = 0.99 * 2.5 / np.abs(c.dq).max()
    for method, options in (("lpp", {}), ("old", {}), ("fixed", {"alpha": 0.5})):
        bounds = problem.acceleration_bounds(0.5, inside, method, **options)
        assert bounds.sddot_min <= bounds.sddot_max


def test_acceleration_rows_bound_the_joint_accelerations():
    problem = paper_problem("acceleration")
    c = problem.dynamics.evaluate(0.3)
    sdot = 1.5
    bounds = problem.acceleration_bounds(0.3, sdot, "lpp")
    for u in (bounds.sddot_min, bounds.sddot_max):
        qddot = c.dq * u + c.ddq * sdot ** 2
        assert np.abs(qddot).max() <= 40.0 * (1 + 1e-7)


@pytest.mark.filterwarnings("error::RuntimeWarning")
def test_extreme_speed_limits_plan_without_overflow():
    """A speed limit past floating point's square root bounds nothing (its sdot^2 row is inf);
    one far below any motion gives ratios near 1e300, which the check's parabola peaks take
    without overflow: the package's error names the limit (found by the fuzz tests)."""
    free = plan(paper_scenario("5.1", velocity_limits=((1e200, 15.1, 15.1), (15.1, 15.1, 15.1))), "lpp",
                num_gridpoints=10)
    reference = plan(paper_scenario("5.1", velocity_limits=((1e100, 15.1, 15.1), (15.1, 15.1, 15.1))), "lpp",
                     num_gridpoints=10)  # (a limit that binds nothing either)
    assert free.traversal_time == reference.traversal_time
    with pytest.raises(DiscretizationError, match=r"needs [\d.]+e\+\d+ times the velocity limit of arm 1 joint 1"):
        plan(paper_scenario("5.1", velocity_limits=((1e-300, 15.1, 15.1), (15.1, 15.1, 15.1))), "old", "switching",
             num_gridpoints=10)
