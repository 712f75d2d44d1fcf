import functools
import weakref

import pytest

import cmms_drake
import cmms_drake.planning

#: How far check_plan may find a returned plan past its limits where its torque_tolerance is
#: smaller: the plan's wrenches are linear between its samples, which passes the limits by up to
#: about 3e-4 on coarse grids (a tolerance of 0 cannot hold there).
WRENCH_INTERPOLATION = 1e-3


_PLANNER = cmms_drake.planning.plan
_CHECKED = weakref.WeakSet()


@functools.wraps(_PLANNER)  # to introspection (the API reference's test) it is plan() itself
def checked_plan(*args, **options):
    result = _PLANNER(*args, **options)
    # plan()'s promise, for every plan the tests get: its limits hold by inverse dynamics at ten
    # samples a stage (check_plan) within its torque_tolerance.
    tolerance = options.get("torque_tolerance", 1e-2)
    if tolerance is not None and result not in _CHECKED:
        check = cmms_drake.check_plan(result, 10)
        limit = 1.0 + max(tolerance, WRENCH_INTERPOLATION)
        assert check.torque_ratio <= limit, (check.torque_ratio, check.worst_joint, check.worst_s)
        assert check.velocity_ratio <= limit and check.acceleration_ratio <= limit, check
        _CHECKED.add(result)
    return result


@pytest.fixture(autouse=True)
def every_plan_keeps_its_limits(monkeypatch, request):
    """Every plan a test gets from plan() goes through :func:`checked_plan`."""
    monkeypatch.setattr(cmms_drake.planning, "plan", checked_plan)
    monkeypatch.setattr(cmms_drake, "plan", checked_plan)
    if getattr(request.module, "plan", None) is _PLANNER:
        monkeypatch.setattr(request.module, "plan", checked_plan)
    yield


@functools.lru_cache(maxsize=None)
def problem_for(case, **overrides):
    return cmms_drake.CmmsProblem(cmms_drake.paper_scenario(case, **overrides))


@pytest.fixture(scope="session")
def problem_51():
    return problem_for("5.1")


@pytest.fixture(scope="session")
def problem_52():
    return problem_for("5.2")


@pytest.fixture(scope="session")
def problem_53():
    return problem_for("5.3")


@functools.lru_cache(maxsize=None)
def plan_for(case, method, integrator="reachability", num_gridpoints=100, **options):
    problem = problem_for(case)
    return checked_plan(problem.scenario, method, integrator, num_gridpoints, problem=problem, **options)
