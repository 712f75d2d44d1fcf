import functools

import pytest

import cmms_drake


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
    from cmms_drake.planning import plan
    problem = problem_for(case)
    return plan(problem.scenario, method, integrator, num_gridpoints, problem=problem, **options)
