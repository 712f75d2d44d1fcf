"""The compiled least-internal wrench choice against the same QP through MathematicalProgram."""

import numpy as np
import pytest

from cmms_drake import CmmsProblem, paper_scenario, plan, three_planar_arms
from cmms_drake.least_internal import least_internal_wrenches

SYSTEMS = {
    "5.1": lambda: paper_scenario("5.1"),
    "5.2": lambda: paper_scenario("5.2"),  # internal-force rows too
    "three arms": three_planar_arms,
}


@pytest.fixture(scope="module", params=sorted(SYSTEMS))
def problem(request):
    return CmmsProblem(SYSTEMS[request.param]())


def _samples(problem, seed, count=150):
    """Motions near a plan's own (on and around its limits) and far off them: s, x, u (each (m,))."""
    result = plan(problem.system, "lpp", num_gridpoints=30, problem=problem, torque_tolerance=None)
    rng = np.random.default_rng(seed)
    k = rng.integers(0, result.gridpoints.size - 1, count)
    s = result.gridpoints[k]
    x = result.sdot[k] ** 2 * rng.choice([1.0, 0.999, 1.02, 1.5, 4.0], count)
    u = result.sddot[k] + rng.choice([0.0, 0.0, 0.5, -3.0, -20.0], count) * rng.random(count)
    return s, x, u


def _internal(F):
    """The first K - 1 arms' internal wrenches of F (K, 6)."""
    return (F - F.mean(axis=0))[:-1]


@pytest.mark.parametrize("ratio", [1.0, 1.05])
def test_the_compiled_choice_equals_the_qp(problem, ratio):
    s, x, u = _samples(problem, seed=int(ratio * 100))
    coefficients = problem.dynamics.evaluate_many(s)
    z, found = least_internal_wrenches(problem.lpp_wrench_rows(coefficients), x, u, np.full(s.size, ratio))
    program = problem.least_internal_program()
    answers = [program.wrenches(c, x[k], u[k], ratio) for k, c in enumerate(coefficients)]
    by_qp = np.array([F is not None for F in answers])
    ratios = np.array([problem.torque_ratio_program().ratio(c, x[k], u[k]) or (np.inf,)
                       for k, c in enumerate(coefficients)], dtype=object)[:, 0].astype(float)
    clear = np.abs(ratios - ratio) > 1e-6  # (at the boundary itself either verdict is within tolerance)
    assert 10 < found.sum() < s.size  # both verdicts occur
    np.testing.assert_array_equal(found[clear], by_qp[clear])
    for k in np.flatnonzero(found & by_qp):
        W = _internal(answers[k])
        np.testing.assert_allclose(z[k], W, atol=1e-5 * max(1.0, np.abs(W).max()))
        # Within the limits, by the torques those wrenches need:
        P = coefficients[k].required_wrench(np.sqrt(x[k]), u[k])
        F = np.vstack([z[k], -z[k].sum(axis=0)]) + P / (len(z[k]) + 1)
        tau = coefficients[k].arm_torques(np.sqrt(x[k]), u[k], F)
        assert np.all(np.abs(tau) <= ratio * problem.torque_limits * (1 + 1e-9) + 1e-9)


def test_without_active_limits_the_arms_share_the_wrench_equally():
    """Limits far above the motion's needs: the least internal wrench is zero, F_i = P / K."""
    problem = CmmsProblem(paper_scenario("5.1", torque_limits=np.full((2, 3), 1e6)))
    coefficients = problem.dynamics.evaluate_many(np.linspace(0.0, 1.0, 7))
    z, found = least_internal_wrenches(problem.lpp_wrench_rows(coefficients), np.full(7, 0.3), np.full(7, 0.2),
                                       np.ones(7))
    assert found.all()
    np.testing.assert_array_equal(z, 0.0)


def test_no_wrenches_when_the_limits_are_far_too_small():
    problem = CmmsProblem(paper_scenario("5.1", torque_limits=np.full((2, 3), 1e-3)))
    coefficients = problem.dynamics.evaluate_many(np.linspace(0.0, 1.0, 5))
    _, found = least_internal_wrenches(problem.lpp_wrench_rows(coefficients), np.zeros(5), np.zeros(5), np.ones(5))
    assert not found.any()


def test_each_constraint_holds_to_its_own_scale():
    """min |y|^2 / 2 with y >= (1, 1e-4, -1e8): a far-off bound must not loosen the others."""
    from cmms_drake.least_internal import _solve_all
    y, found = _solve_all(np.eye(3)[None], np.array([[1.0, 1e-4, -1e8]]))
    assert found[0]
    np.testing.assert_allclose(y[0], [1.0, 1e-4, 0.0], rtol=1e-12, atol=1e-300)


def test_non_finite_motions_have_no_wrenches():
    problem = CmmsProblem(paper_scenario("5.1"))
    coefficients = problem.dynamics.evaluate_many(np.linspace(0.0, 1.0, 3))
    _, found = least_internal_wrenches(problem.lpp_wrench_rows(coefficients), np.array([0.1, np.nan, 0.1]),
                                       np.array([0.0, 0.0, np.nan]), np.ones(3))
    np.testing.assert_array_equal(found, [True, False, False])
