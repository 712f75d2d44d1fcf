import functools
import weakref

import numpy as np
import pytest

import cmms_drake
import cmms_drake.planning

#: How far check_plan may find a returned plan past its limits where its torque_tolerance is
#: smaller: the plan's wrenches are linear between its samples, which passes the limits by up to
#: about 3e-4 on coarse grids (a tolerance of 0 cannot hold there).
WRENCH_INTERPOLATION = 1e-3


@pytest.fixture(autouse=True, scope="session")
def _compiled_functions_kept_in_the_session(tmp_path_factory):
    """The generated functions the tests compile are kept in a directory of the session's, not
    in the user's cache (:mod:`cmms_drake.generated_cache`)."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("CMMS_DRAKE_CACHE_DIR", str(tmp_path_factory.mktemp("generated")))
        yield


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
    if result not in _CONTINUOUS:
        assert_joint_path_continuous(result)
        _CONTINUOUS.add(result)
    return result


_CONTINUOUS = weakref.WeakSet()


def assert_joint_path_continuous(result, samples=2001):
    """The plan's joint path q(s) moves between neighbouring samples h apart by no more than
    its rates there allow (|dq| <= 1.5 h max|q'| + h^2 max|q''|): no branch flip or 2 pi jump."""
    s = np.linspace(0.0, 1.0, samples)
    q, dq, ddq = result.problem.dynamics.joint_motion(s)
    h = s[1] - s[0]
    step = np.abs(np.diff(q, axis=0))
    allowed = 1.5 * h * np.maximum(np.abs(dq[:-1]), np.abs(dq[1:])) + h ** 2 * np.abs(ddq).max(axis=0) + 1e-9
    k, j = np.unravel_index(np.argmax(step - allowed), step.shape)
    assert step[k, j] <= allowed[k, j], (f"joint {j} jumps by {step[k, j]:.3g} between s = {s[k]:.6g} and "
                                         f"{s[k + 1]:.6g}, its rates allow {allowed[k, j]:.3g}")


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
