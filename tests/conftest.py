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
