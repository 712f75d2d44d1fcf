import numpy as np
import pytest

from cmms_drake import UnreachableError, paper_scenario, CmmsProblem
from cmms_drake.kinematics import ArmGeometry, _grid_minima, inverse_kinematics
from cmms_drake.model import plane_to_world, tip_to_bar


def test_tips_hold_the_grasps_along_the_path(problem_51):
    dynamics = problem_51.dynamics
    plant, model = dynamics.plant, dynamics.model
    context = plant.CreateDefaultContext()
    scenario = problem_51.scenario
    for s in np.linspace(0, 1, 7):
        joints = dynamics.joint_path.evaluate(s)
        assert np.all(joints.q[[1, 4]] > 0), "both elbows bend counter-clockwise (q2 > 0)"
        for arm in range(2):
            plant.SetPositions(context, model.arms[arm], joints.q[dynamics.slices[arm]])
        point = dynamics.path.evaluate(s)
        X_WB = plane_to_world(point.p, point.theta)
        for arm, tip in enumerate(model.tips):
            X_WT = tip.CalcPoseInWorld(context)
            X_WB_held = X_WT @ tip_to_bar(scenario, arm)
            np.testing.assert_allclose(X_WB_held.GetAsMatrix4(), X_WB.GetAsMatrix4(), atol=1e-12)


def test_derivatives_match_finite_differences(problem_51):
    joint_path = problem_51.dynamics.joint_path
    h = 1e-5
    for s in (0.1, 0.5, 0.9):
        point = joint_path.evaluate(s)
        plus, minus = joint_path.evaluate(s + h), joint_path.evaluate(s - h)
        np.testing.assert_allclose(point.dq, (plus.q - minus.q) / (2 * h), atol=1e-8)
        np.testing.assert_allclose(point.ddq, (plus.dq - minus.dq) / (2 * h), atol=1e-7)


def test_ik_second_derivative_with_rotating_task():
    geometry = ArmGeometry(np.zeros(2), np.array([1.0, 1.0, 0.1]))
    q0 = np.array([0.3, 1.2, -0.7])
    dq0, ddq0 = np.array([0.4, -0.2, 0.9]), np.array([-1.0, 0.5, 0.3])

    def task(q):
        angles = np.cumsum(q)
        return np.array([geometry.lengths @ np.cos(angles), geometry.lengths @ np.sin(angles), angles[-1]])

    h = 1e-4
    x = lambda t: task(q0 + dq0 * t + 0.5 * ddq0 * t * t)
    dx = (x(h) - x(-h)) / (2 * h)
    ddx = (x(h) - 2 * x(0) + x(-h)) / h ** 2
    q, dq, ddq = inverse_kinematics(geometry, 1, x(0)[None], dx[None], ddx[None], s=[0.0], arm=1)
    np.testing.assert_allclose(q[0], q0, atol=1e-12)
    np.testing.assert_allclose(dq[0], dq0, atol=1e-7)
    np.testing.assert_allclose(ddq[0], ddq0, atol=1e-5)


def test_unreachable_path_end_names_s_and_arm():
    scenario = paper_scenario("5.1", path_end=(0.65, 2.3))
    with pytest.raises(UnreachableError, match=r"arm 1 cannot reach the grasp at s = 0\.\d+"):
        CmmsProblem(scenario)


def test_unreachable_error_is_value_error():
    with pytest.raises(ValueError, match="arm 2"):
        CmmsProblem(paper_scenario("5.1", base_positions=((0.0, 0.0), (3.0, 0.0))))


def test_grid_minima_find_each_intervals_least_value_ends_included():
    calls = []

    def f(x):
        calls.append(x.size)
        return (x - 0.3037) ** 2 * (1.0 + x)

    s, values = _grid_minima(f, [0.29, 0.31, 0.2], [0.31, 0.33, 0.25])
    np.testing.assert_allclose(s, [0.3037, 0.31, 0.25], atol=1e-10)  # inside; at a low end; at a high end
    np.testing.assert_allclose(values, f(s), rtol=0.0, atol=0.0)
    assert len(calls) <= 10  # rounds of one call each, not one call per golden-section step


def test_arm_paths_are_made_once_for_the_same_path_and_arm():
    """A payload changes no joint path: scenarios that differ in it share their arms' paths
    (the reach and singularity checks are most of a problem's cost); other path ends do not."""
    paths = lambda **overrides: CmmsProblem(paper_scenario("5.1", **overrides)).dynamics.joint_path.arm_paths
    light, heavy, moved = paths(object_mass=1.25), paths(object_mass=2.75), paths(path_start=(0.36, 1.0))
    assert all(a is b for a, b in zip(light, heavy))
    assert not any(a is b for a, b in zip(light, moved))
    assert light[0] is not light[1]
