"""The built-in systems beyond the paper's pair: three planar arms under one bar."""

import functools

import numpy as np
import pytest

import cmms_drake
from cmms_drake.drake_toppra import DrakeToppraBaseline
from cmms_drake.planning import plan
from cmms_drake.verification import check_plan

GRID = np.linspace(0.0, 1.0, 101)
SINGLE_ARM_SPLITS = [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)]


@functools.lru_cache(maxsize=None)
def three_arms():
    return cmms_drake.CmmsProblem(cmms_drake.three_planar_arms())


@functools.lru_cache(maxsize=None)
def three_arm_plan(method, alpha=None):
    problem = three_arms()
    options = {} if alpha is None else {"alpha": alpha}
    return plan(problem.system, method, gridpoints=GRID, problem=problem, **options)


def test_three_arms_are_placed_as_specified():
    problem = three_arms()
    plant, model = problem.dynamics.plant, problem.dynamics.model
    assert plant.num_actuated_dofs() == 9 and len(model.arms) == 3
    context = plant.CreateDefaultContext()
    for arm, base in enumerate((0.0, 0.7, 1.4)):
        X = plant.GetFrameByName("base", model.arms[arm]).CalcPoseInWorld(context)
        np.testing.assert_allclose(X.translation(), [base, 0.0, 0.0])
    inertia = model.bar.default_rotational_inertia().CopyToFullMatrix3()
    assert inertia[1, 1] == pytest.approx(3.0 * 0.7 ** 2 / 12)
    np.testing.assert_array_equal(problem.torque_limits, [100.0, 80.0, 50.0] * 3)
    # Elbow signs (-1, +1, +1) along the whole path.
    q = problem.dynamics.joint_path.evaluate_many(np.linspace(0, 1, 11)).q
    assert np.all(q[:, 1] < 0) and np.all(q[:, 4] > 0) and np.all(q[:, 7] > 0)


def test_every_tip_holds_its_grasp():
    problem = three_arms()
    dynamics = problem.dynamics
    plant, model = dynamics.plant, dynamics.model
    context = plant.CreateDefaultContext()
    for s in (0.0, 0.4, 1.0):
        c = dynamics.evaluate(s)
        for arm, instance in enumerate(model.arms):
            plant.SetPositions(context, instance, c.q[c.slices[arm]])
        X_WO = dynamics.pose_path.pose(s)
        for arm, tip in enumerate(model.tips):
            held = tip.CalcPoseInWorld(context) @ problem.system.arms[arm].grasp
            np.testing.assert_allclose(held.GetAsMatrix4(), X_WO.GetAsMatrix4(), atol=1e-12)


def test_lpp_beats_equal_sharing_which_beats_every_single_arm():
    lpp = three_arm_plan("lpp").traversal_time
    equal = three_arm_plan("fixed", (1 / 3, 1 / 3, 1 / 3)).traversal_time
    singles = [three_arm_plan("fixed", split).traversal_time for split in SINGLE_ARM_SPLITS]
    assert lpp <= equal <= min(singles)
    assert lpp < 0.9 * equal  # the free split is worth something here


@pytest.mark.parametrize("split", SINGLE_ARM_SPLITS)
def test_single_arm_split_equals_drake_toppra(split):
    problem = three_arms()
    drake = DrakeToppraBaseline(problem.system, split, problem).solve(GRID)
    ours = plan(problem.system, "fixed", alpha=split, gridpoints=GRID, problem=problem, torque_tolerance=None)
    assert ours.traversal_time == pytest.approx(drake.traversal_time, rel=5e-3)


@pytest.mark.parametrize("method, alpha", [("lpp", None), ("fixed", (1 / 3, 1 / 3, 1 / 3))])
def test_three_arm_plans_hold_their_limits_by_inverse_dynamics(method, alpha):
    result = three_arm_plan(method, alpha)
    check = check_plan(result, 10)
    assert check.torque_ratio <= 1.0 + 1e-2
    assert check.wrench_error < 1e-8
    assert result.torques.rows() == 9 and result.wrenches.rows() == 18
    if alpha is not None:
        np.testing.assert_allclose(result.load_shares, np.full((100, 3), 1 / 3))
        assert result.alpha is None  # arm 1's share alone says nothing for three arms


@pytest.mark.parametrize("integrator", ["reachability", "switching"])
def test_old_over_the_simplex_lies_between_lpp_and_equal_sharing(integrator):
    problem = three_arms()
    old = plan(problem.system, "old", integrator, gridpoints=GRID, problem=problem)
    lpp = plan(problem.system, "lpp", integrator, gridpoints=GRID, problem=problem)
    equal = plan(problem.system, "fixed", integrator, gridpoints=GRID, problem=problem, alpha=(1 / 3,) * 3)
    assert lpp.traversal_time <= old.traversal_time <= equal.traversal_time
    # Each stage's shares are in the simplex, and the plan's torques keep the limits with them.
    assert old.load_shares.shape == (100, 3)
    np.testing.assert_allclose(old.load_shares.sum(axis=1), 1.0, atol=1e-9)
    assert np.all(old.load_shares >= -1e-12)
    assert check_plan(old, 10).torque_ratio <= 1.0 + 1e-2


def test_old_bounds_over_the_simplex_contain_the_equal_split():
    problem = three_arms()
    for s, sdot in ((0.2, 1.0), (0.5, 2.5), (0.9, 0.5)):
        best = problem.acceleration_bounds(s, sdot, "old")
        equal = problem.acceleration_bounds(s, sdot, "fixed", alpha=(1 / 3,) * 3)
        lpp = problem.acceleration_bounds(s, sdot, "lpp")
        assert lpp.sddot_min <= best.sddot_min + 1e-9 <= equal.sddot_min + 2e-9
        assert lpp.sddot_max >= best.sddot_max - 1e-9 >= equal.sddot_max - 2e-9
        assert sum(best.alpha_max) == pytest.approx(1.0)


@pytest.mark.parametrize("alpha, message", [
    (0.5, "3 load shares"), ((0.5, 0.5), "3 load shares"), ((0.5, 0.6, -0.1), "sum to 1"),
    ((True, 0.0, 0.0), "3 load shares"), (("a", 0.5, 0.5), "3 load shares")])
def test_bad_shares_are_refused(alpha, message):
    with pytest.raises(cmms_drake.CmmsError, match=message):
        plan(three_arms().system, "fixed", alpha=alpha, problem=three_arms())


def test_overrides_reach_the_system():
    system = cmms_drake.three_planar_arms(object_mass=4.5, effort_limits=(90.0, 70.0, 40.0))
    assert system.object.mass == 4.5
    assert system.object.inertia[1, 1] == pytest.approx(4.5 * 0.7 ** 2 / 12)
    assert all(arm.effort_limits == (90.0, 70.0, 40.0) for arm in system.arms)
    per_arm = cmms_drake.three_planar_arms(effort_limits=[(90, 70, 40), None, (1, 2, 3)])
    assert per_arm.arms[1].effort_limits is None and per_arm.arms[2].effort_limits == (1.0, 2.0, 3.0)
    with pytest.raises(cmms_drake.CmmsError, match="unknown override"):
        cmms_drake.three_planar_arms(payload=3)
