"""Property-based: every plan returned holds its limits; every failure is the package's error."""

import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from cmms_drake import CmmsError, CmmsProblem, paper_scenario
from cmms_drake.path import ObjectPath, StraightLinePath
from cmms_drake.planning import plan
from cmms_drake.verification import check_plan

REFERENCE = np.array([[100.0, 80.0, 50.0], [100.0, 80.0, 50.0]])
#: plan()'s default torque_tolerance: how far the least torque ratio at the checked samples of
#: each stage may pass 1 before the stage is halved or the plan refused.
TOLERANCE = 1e-2

scales = st.lists(st.floats(0.3, 2.0), min_size=6, max_size=6)
points = lambda xs, ys: st.tuples(st.floats(*xs), st.floats(*ys))


# derandomize: the examples are the same on every run, so CI is reproducible. Sweeps of 60
# random examples per row (seeds of numpy, same ranges) measured the largest ratio by inverse
# dynamics at 1.0012 (lpp), 1.0003 (old), 1.0002 (fixed), 1.0098 (lpp, switching) and 1.0100
# (old, switching); failures were InfeasibleError, SwitchingError and DiscretizationError only.
@pytest.mark.parametrize("name, alpha, integrator", [
    ("lpp", None, "reachability"), ("old", None, "reachability"), ("fixed", 0.3, "reachability"),
    ("lpp", None, "switching"), ("old", None, "switching")])
@settings(max_examples=6, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(scale=scales, mass=st.floats(0.2, 6.0), start=points((0.2, 0.5), (0.7, 1.3)),
       end=points((0.4, 0.9), (1.0, 1.9)))
def test_plans_hold_limits_or_fail_cleanly(name, alpha, integrator, scale, mass, start, end):
    try:
        scenario = paper_scenario("5.1", torque_limits=REFERENCE * np.reshape(scale, (2, 3)),
                                  object_mass=mass, path_start=start, path_end=end)
        result = plan(scenario, name, integrator, num_gridpoints=40, problem=CmmsProblem(scenario),
                      **({} if alpha is None else {"alpha": alpha}))
    except CmmsError as error:
        assert str(error) and "nan" not in str(error).lower()
        return
    assert np.all(np.isfinite(result.sdot)) and np.isfinite(result.traversal_time)
    assert result.traversal_time > 0
    assert result.torque_ratio <= 1 + TOLERANCE
    check = check_plan(result, resolution=5)
    if integrator == "reachability":
        # Interpolation holds the limits at both ends of every stage (up to the LP's tolerance).
        _, torques, stage = result.torque_samples
        samples = np.abs(torques) / scenario.torque_limits_array.ravel()
        change = stage[1:] != stage[:-1]
        ends = np.r_[True, change] | np.r_[change, True]  # each stage's first and last sample
        assert samples[ends].max() <= 1 + 1e-6
    assert check.torque_ratio <= 1 + TOLERANCE  # between the samples plan() checked, too
    assert check.wrench_error < 1e-8


def test_complex_path_values_are_refused():
    """A custom path returning complex numbers is the package's error, not cut to its real part."""
    class ComplexPath(ObjectPath):
        def evaluate_many(self, s):
            point = StraightLinePath((0.35, 1.0), (0.65, 1.4)).evaluate_many(s)
            return point._replace(p=point.p + 1e-3j)

    with pytest.raises(CmmsError, match="p must be real numbers"):
        plan(paper_scenario("5.1"), path=ComplexPath())


def test_a_path_whose_dynamics_overflow_is_refused_naming_where():
    """p'(s) growing to 1e200 m near s = 1: eq. (5)-(6) square the joint rates past floating
    point. That is the package's error naming s, without numpy's warnings (the corner check's
    norms too), not an infeasible path or a corner."""
    class Steep(ObjectPath):
        def evaluate_many(self, s):
            s = np.asarray(s, dtype=float)
            point = StraightLinePath((0.35, 1.0), (0.65, 1.4)).evaluate_many(s)
            growth = 10.0 ** (400.0 * (s - 0.5))[:, None]
            return point._replace(dp=point.dp * (1.0 + growth), ddp=point.dp * growth * 400.0 * np.log(10.0))

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(CmmsError, match=r"overflow at s = 0\.91\d+: the joint path's rates there \(\|q'\| up to"):
            plan(paper_scenario("5.1"), path=Steep(), num_gridpoints=13)


@pytest.mark.parametrize("factor, message", [
    (1e10, r"the traversal would take 1\.\d+e\+09 s"),
    (1e30, r"rests on the whole stage \[0, 0\.0833333\] \(sdot = 0 at both its ends, or below what the planner"),
    (1e100, "rests on the whole stage"),  # (the polygons' lines had overflowed: "speeds of 1e4 1/s and more")
])
def test_a_path_too_long_to_traverse_says_so(factor, message):
    """p'(s) scaled by ``factor``: path speeds far below any the planner resolves are refused as
    too slow, not as too few gridpoints or as limits too loose."""
    class Long(ObjectPath):
        def evaluate_many(self, s):
            point = StraightLinePath((0.35, 1.0), (0.65, 1.4)).evaluate_many(s)
            return point._replace(dp=point.dp * factor)

    with pytest.raises(CmmsError, match=message):
        plan(paper_scenario("5.1"), path=Long(), num_gridpoints=13)


@pytest.mark.parametrize("limit", [5e-324, 1e-7, 3e-7])
def test_a_torque_limit_far_below_the_others_is_refused_naming_the_joint(limit):
    """A joint limited below MIN_TORQUE_SHARE of the largest limit was planned and passed by far
    between samples (5e-324 N m: infinitely; 1e-7: 26 times; 3e-7: by 0.4%)."""
    limits = ((100.0, 80.0, limit), (100.0, 80.0, 50.0))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(CmmsError, match=r"torque limit of arm 1 joint 3 is .* N m, less than 1e-05 of the "
                                             r"largest \(100 N m\).* at least 0\.001 N m"):
            plan(paper_scenario("5.2", torque_limits=limits), "lpp", num_gridpoints=20)


def test_a_torque_limit_at_the_least_share_is_kept():
    limits = ((100.0, 80.0, 1e-3), (100.0, 80.0, 50.0))
    result = plan(paper_scenario("5.1", torque_limits=limits), "lpp", num_gridpoints=10)
    assert check_plan(result, 10).torque_ratio <= 1.0 + 1e-2
