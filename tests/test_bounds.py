"""LPP (Sec. 3.3) against OLD and the fixed split (Sec. 4), and the public API's errors."""

import numpy as np
import pytest

import cmms_drake
from cmms_drake import CmmsError, CmmsProblem, InfeasibleError, acceleration_bounds, paper_scenario

RNG_POINTS = [(s, sdot) for s in np.linspace(0, 1, 6) for sdot in (0.0, 2.0, 4.5)]


@pytest.mark.parametrize("fixture", ["problem_51", "problem_53"])
def test_unbounded_lpp_contains_old(fixture, request):
    problem = request.getfixturevalue(fixture)
    for s, sdot in RNG_POINTS:
        lpp = problem.acceleration_bounds(s, sdot, "lpp")
        old = problem.acceleration_bounds(s, sdot, "old")
        fixed = problem.acceleration_bounds(s, sdot, "fixed", alpha=0.5)
        assert lpp.alpha_min is None and 0 <= old.alpha_max <= 1
        assert lpp.sddot_max >= old.sddot_max - 1e-7 * abs(old.sddot_max)
        assert lpp.sddot_min <= old.sddot_min + 1e-7 * abs(old.sddot_min)
        assert old.sddot_max >= fixed.sddot_max - 1e-9 and old.sddot_min <= fixed.sddot_min + 1e-9


@pytest.mark.parametrize("alpha", [0.0, 0.3, 0.5, 1.0])
def test_lpp_with_the_split_equals_fixed(problem_51, alpha):
    for s, sdot in RNG_POINTS:
        lpp = problem_51.acceleration_bounds(s, sdot, "lpp", alpha=alpha)
        fixed = problem_51.acceleration_bounds(s, sdot, "fixed", alpha=alpha)
        np.testing.assert_allclose([lpp.sddot_min, lpp.sddot_max], [fixed.sddot_min, fixed.sddot_max],
                                   rtol=1e-7)


def lemma_problem(tangential_sign):
    """Vertical path (gravity along it); LPP with f_n = f_b = 0, zero moments, sign(f_t) fixed."""
    scenario = paper_scenario("5.1", path_end=(0.35, 1.4))
    lower, upper = np.zeros(6), np.zeros(6)
    if tangential_sign > 0:
        upper[0] = np.inf
    else:
        lower[0] = -np.inf
    return CmmsProblem(scenario, internal_force_bounds=(lower, upper))


def test_lemma_4_1_old_equals_lpp_for_pure_translation():
    pushing, pulling = lemma_problem(+1), lemma_problem(-1)
    # Pure translation with eps = 0: each arm's wrench is alpha_i P, so both tangential forces
    # share the sign of P_t. LPP over "both f_t >= 0" or "both f_t <= 0" is that set.
    for s, sdot in RNG_POINTS:
        old = pushing.acceleration_bounds(s, sdot, "old")
        candidates = []
        for problem in (pushing, pulling):
            try:
                candidates.append(problem.acceleration_bounds(s, sdot, "lpp"))
            except InfeasibleError:
                pass
        high = max(b.sddot_max for b in candidates)
        low = min(b.sddot_min for b in candidates)
        np.testing.assert_allclose([low, high], [old.sddot_min, old.sddot_max], rtol=1e-6)


def test_internal_force_bounds_tighten_lpp(problem_51, problem_52):
    for s, sdot in RNG_POINTS:
        free = problem_51.acceleration_bounds(s, sdot, "lpp")
        bounded = problem_52.acceleration_bounds(s, sdot, "lpp")
        assert bounded.sddot_max <= free.sddot_max + 1e-9
        assert bounded.sddot_min >= free.sddot_min - 1e-9


def test_public_function_matches_problem(problem_51):
    scenario = problem_51.scenario
    direct = acceleration_bounds(scenario, 0.4, 3.0, "old")
    assert direct == problem_51.acceleration_bounds(0.4, 3.0, "old")
    assert direct._fields[:2] == ("sddot_min", "sddot_max")
    sddot_min, sddot_max, *_ = acceleration_bounds(scenario, 0.4, 3.0, "fixed", alpha=0.25)
    assert sddot_min < 0 < sddot_max


def test_internal_force_limits_too_small_are_infeasible():
    scenario = paper_scenario("5.1", internal_force_limits=(5.0, 10.0))
    with pytest.raises(InfeasibleError, match=r"s = 0\.5, sdot = 1 1/s \(LPP\).*internal-force limits") as info:
        acceleration_bounds(scenario, 0.5, 1.0, "lpp")
    assert info.value.s == 0.5 and info.value.sdot == 1.0
    # 11.8 N of the bar's weight is normal to the path; two arms of 6 N each can hold it.
    acceleration_bounds(paper_scenario("5.1", internal_force_limits=(6.0, 10.0)), 0.5, 1.0, "lpp")


def test_weak_torques_are_infeasible_and_name_the_joints():
    scenario = paper_scenario("5.1", torque_limits=((5, 5, 5), (5, 5, 5)))
    with pytest.raises(InfeasibleError, match=r"s = 0\.2, sdot = 0 1/s.*joint torque limits"):
        acceleration_bounds(scenario, 0.2, 0.0, "lpp")
    with pytest.raises(InfeasibleError, match=r"s = 0\.2, sdot = 0 1/s for any load split.*arm \d joint \d"):
        acceleration_bounds(scenario, 0.2, 0.0, "old")
    with pytest.raises(InfeasibleError, match=r"arm \d joint \d and arm \d joint \d torque limits"):
        acceleration_bounds(scenario, 0.2, 0.0, "fixed", alpha=0.5)


@pytest.mark.parametrize("args, options, message", [
    ((float("nan"), 1.0, "lpp"), {}, "s must lie in"),
    ((1.5, 1.0, "lpp"), {}, "s must lie in"),
    ((0.5, float("nan"), "old"), {}, "sdot must be finite"),
    ((0.5, -1.0, "old"), {}, "sdot must be finite and >= 0 at s = 0.5"),
    ((0.5, 1.0, "simplex"), {}, "unknown method"),
    ((0.5, 1.0, "fixed"), {}, "needs alpha"),
    ((0.5, 1.0, "fixed"), {"alpha": 1.5}, "alpha .* must lie in"),
    ((0.5, 1.0, "fixed"), {"alpha": float("nan")}, "alpha .* must lie in"),
    ((0.5, 1.0, "old"), {"beta": 1}, "unknown option"),
])
def test_bad_input_raises_package_error(problem_51, args, options, message):
    with pytest.raises(CmmsError, match=message):
        acceleration_bounds(problem_51.scenario, *args, **options)


def test_split_methods_need_rigid_contact():
    scenario = paper_scenario("5.1", contact="soft")
    bounds = acceleration_bounds(scenario, 0.5, 1.0, "lpp")
    assert bounds.sddot_min < 0 < bounds.sddot_max
    with pytest.raises(CmmsError, match="rigid contact"):
        acceleration_bounds(scenario, 0.5, 1.0, "old")


def test_bad_internal_force_bounds():
    with pytest.raises(CmmsError, match="lower 1.0 > upper 0.0"):
        CmmsProblem(paper_scenario("5.1"), internal_force_bounds=(np.ones(6), np.zeros(6)))


def test_api_is_exported():
    for name in ("acceleration_bounds", "paper_scenario", "CmmsProblem", "InfeasibleError"):
        assert hasattr(cmms_drake, name)


def test_specified_internal_forces_shift_the_split():
    """OLD with eps != 0 (eq. 29) equals the LP with F_1 = alpha P + eps_1 at the same alpha."""
    problem = CmmsProblem(paper_scenario("5.1", internal_forces=(3.0, -2.0, 1.5)))
    zero = CmmsProblem(paper_scenario("5.1"))
    for s, sdot in RNG_POINTS[::3]:
        fixed = problem.acceleration_bounds(s, sdot, "fixed", alpha=0.4)
        lpp = problem.acceleration_bounds(s, sdot, "lpp", alpha=0.4)
        np.testing.assert_allclose([lpp.sddot_min, lpp.sddot_max], [fixed.sddot_min, fixed.sddot_max], rtol=1e-7)
        assert fixed != zero.acceleration_bounds(s, sdot, "fixed", alpha=0.4)
