"""Torques between gridpoints: the least-torque-ratio LP and plan()'s refinement, on a short
steep path with uneven torque limits where a coarse grid passes the limits between gridpoints."""

import numpy as np
import pytest

from cmms_drake import DiscretizationError, paper_scenario
from cmms_drake.planning import _peaks, plan
from cmms_drake.verification import check_plan
from conftest import problem_for

#: Found by the property test: arm 1 joint 2 and arm 2 joint 1 are weak (40, 100 Nm).
UNEVEN = dict(torque_limits=((200.0, 40.0, 50.0), (100.0, 160.0, 50.0)), object_mass=1.0,
              path_start=(0.5, 1.0), path_end=(0.875, 1.75))


def uneven_plan(**options):
    problem = problem_for("5.1", **UNEVEN)
    return plan(problem.scenario, num_gridpoints=40, problem=problem, **options)


@pytest.mark.parametrize("s, sdot", [(0.1, 0.0), (0.5, 3.0), (0.9, 4.5)])
def test_torque_ratio_is_one_exactly_at_the_lpp_bounds(problem_52, s, sdot):
    c = problem_52.dynamics.evaluate(s)
    bounds = problem_52.acceleration_bounds(s, sdot, "lpp")
    program = problem_52.torque_ratio_program()
    width = bounds.sddot_max - bounds.sddot_min
    limits = problem_52.torque_limits
    for u, inside in ((bounds.sddot_min, 0), (bounds.sddot_max, 0), (bounds.sddot_min + width / 2, -1),
                      (bounds.sddot_max + 0.05 * width, +1), (bounds.sddot_min - 0.05 * width, +1)):
        ratio, torques, wrenches = program.ratio(c, sdot ** 2, u)
        assert np.sign(round(ratio - 1.0, 6)) == inside, (u, ratio)
        # Its torques and wrenches satisfy the arms' equations (5) and give the ratio.
        np.testing.assert_allclose(torques, c.arm_torques(sdot, u, wrenches), atol=1e-6)
        assert np.abs(torques / limits).max() == pytest.approx(ratio, rel=1e-6)
        np.testing.assert_allclose(wrenches.sum(axis=0), c.required_wrench(sdot, u), atol=1e-6)


@pytest.mark.parametrize("method", ["lpp", "old"])
def test_refinement_halves_the_stages_that_pass_the_limits(method):
    coarse = uneven_plan(method=method, discretization="collocation", torque_tolerance=None)
    assert check_plan(coarse).torque_ratio > 1.2  # collocation at 40 gridpoints: far over
    refined = uneven_plan(method=method, discretization="collocation", torque_tolerance=0.05,
                          max_refinements=8)
    assert refined.refinements >= 1 and refined.torque_ratio <= 1.05
    assert set(np.linspace(0, 1, 40)) <= set(refined.gridpoints) and refined.gridpoints.size > 40
    # Inverse dynamics along the refined plan agrees (the check samples the middle and end).
    assert check_plan(refined).torque_ratio <= 1.05 + 0.02
    assert refined.traversal_time > coarse.traversal_time * 0.99


def test_a_plan_past_the_tolerance_is_an_error_naming_where():
    with pytest.raises(DiscretizationError, match=r"needs 1\.\d+ times the torque limit of arm \d joint \d "
                                                  r"at s = [\d.]+, between gridpoints") as info:
        uneven_plan(method="old", discretization="collocation", max_refinements=0)
    assert 0.0 <= info.value.s <= 1.0 and info.value.ratio > 1.01


def test_interpolation_needs_no_refinement_and_lpp_wrenches_stay_within_limits():
    # Interpolation holds both ends of a stage. Where the motion needs a little more than the
    # limits inside a stage, the plan's LPP wrenches are those passing them least: before they
    # were, this plan passed a limit by 2 % (least-internal wrenches of a clipped sddot).
    result = uneven_plan(method="lpp")
    assert result.refinements == 0 and 1.0 < result.torque_ratio <= 1.01
    assert check_plan(result).torque_ratio <= 1.005


def test_dense_checks_find_the_peak_between_their_samples():
    """A ratio peaking between two samples: the samples miss its top, the parabola through the
    highest sample and its neighbours finds it (exactly, for a parabola)."""
    t = np.linspace(0.0, 1.0, 9)
    ratio = 1.0 - 3.0 * (t - 0.43) ** 2
    kinds = np.stack([ratio, np.zeros_like(t), np.full_like(t, np.inf)], axis=1)[None]  # (1 stage, 9, 3)
    peaks = _peaks(kinds)
    assert kinds[0, :, 0].max() < 1.0 - 1e-3
    np.testing.assert_allclose(peaks[0, :, 0].max(), 1.0, rtol=1e-12)
    np.testing.assert_array_equal(peaks[0, :, 1], 0.0)  # flat: no peak
    assert np.all(np.isinf(peaks[0, :, 2]))  # no wrenches at all stays so
    assert np.all(peaks >= kinds)


def test_a_peak_next_to_the_last_sample_is_found():
    """Three samples of a ratio peaking between the middle one and the last: the last is the
    highest, the parabola's top lies inside, and it is found (exactly, for a parabola)."""
    t = np.linspace(0.0, 1.0, 3)
    ratio = 1.0 - (t - 0.8) ** 2
    peaks = _peaks(np.stack([ratio, ratio, ratio], axis=1)[None])
    assert ratio.max() < 1.0 - 1e-3
    np.testing.assert_allclose(peaks[0, :, 0].max(), 1.0, rtol=1e-12)
    rising = 1.0 - (t - 1.5) ** 2  # its top beyond the stage's end: the end sample is the top
    np.testing.assert_array_equal(_peaks(np.stack([rising] * 3, axis=1)[None])[0, :, 0], rising)


def test_a_switching_stage_whose_ends_near_the_tolerance_is_checked_inside():
    # Found by the property test: the ratio of the last stage rises past 1.01 just before its
    # end, where the switching integrator's checks at both ends see 1.0099989.
    from test_fuzz import PolynomialPath
    path = PolynomialPath([[0.39415782544839834, 1.0], [0.02626761905554925, 0.32584393755025154],
                           [0.19330611348010268, 0.0], [-0.06373155798405022, 0.0]],
                          [0.2011307121401324, 0.27664076647001884])
    result = plan(paper_scenario("5.2"), "lpp", "switching", 13, path=path)
    _, ratios, _, _ = result.limit_ratios(np.linspace(0.0, 1.0, 201), along="path")
    assert ratios.max() <= 1.01
    assert result.torque_ratio >= ratios[:, 0].max() - 1e-6  # the plan reports the peak it has


def test_joint_speeds_are_checked_inside_every_stage():
    # Found by the property test: the profile follows arm 1 joint 1's speed limit (0.2 rad/s)
    # along its MVC, meets it at both ends of a switching stage and passes it between them by
    # 1.9%, where the ends' ratios (1.0) came nowhere near the tolerance.
    scenario = paper_scenario("5.3", velocity_limits=[[0.2, 15.1, 15.1], [15.1, 9.2569, 15.1]],
                              grasp_separation=0.6681009785340969, object_thickness=2.5)
    result = plan(scenario, "lpp", "switching", 22)
    _, ratios, _, _ = result.limit_ratios(np.linspace(0.0, 1.0, 201), along="path", torques=False)
    assert ratios[:, 1].max() <= 1.01
    assert result.velocity_ratio >= ratios[:, 1].max() - 1e-4  # the plan reports the peak it has


def test_a_small_tolerance_checks_inside_the_stages_near_it_too():
    # Found in review: at torque_tolerance 1e-3 a switching stage whose ends and middle are
    # 1.0002, 1.0015 and 0.9998 (its ratio rises 1.5e-3 above its ends) was never looked inside
    # while "near" was half the tolerance; the plan said 1.000999 and was 1.0017.
    from test_fuzz import PolynomialPath
    path = PolynomialPath([[0.3521777768933066, 1.0506060415404357], [0.22740663026368474, 0.4133193022834196]],
                          [0.1722581649328806, -0.18503024458791884, 0.18141849668071802])
    try:
        result = plan(paper_scenario("5.1"), "lpp", "switching", 13, path=path, torque_tolerance=1e-3,
                      max_refinements=6)
    except DiscretizationError as error:  # (the grid cannot meet it: said so, with where)
        assert error.ratio > 1.001 and 0.0 <= error.s <= 1.0
        return
    _, ratios, _, _ = result.limit_ratios(np.linspace(0.0, 1.0, 101), along="path")
    assert ratios.max() <= 1.001
